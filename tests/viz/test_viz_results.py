"""viz/results.py + viz/paper.py: the paper's numbers, row matching and order, the separate-row merge, the chart."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import pytest

from maeact.config import load_recipe
from tests.scripts import ROOT
from viz import paper
from viz import results as viz

PAPER_MD = Path("/work/shared/paper/mae-act.md")


def _stat(success: float, ret: float, std: float = 0.05) -> dict:
    return {"success": {"mean": success, "std": std, "per_seed": [success]},
            "return": {"mean": ret, "std": 10 * std, "per_seed": [ret]}}  # fmt: skip


def _report(name: str, tasks: list[str], success: float = 0.5, ret: float = 300.0) -> dict:
    summary = {t: {"te": _stat(success, ret), "no_te": _stat(success / 2, ret / 2)} for t in tasks}
    return {"name": name, "summary": summary, "recipe": {"data": {"tasks": tasks}},
            "protocol": {"episodes_per_seed": 10, "seeds": 2, "max_steps": 400}}  # fmt: skip


def _write(tmp_path: Path, report: dict) -> Path:
    path = tmp_path / report["name"].replace("/", "_") / "eval.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report))
    return path


BOTH = ["transfer_cube", "insertion"]


@pytest.mark.skipif(not PAPER_MD.is_file(), reason="the paper's text is not on this machine")
def test_paper_numbers_match_table3():
    """Every cell of viz/paper.py against Table 3 of the paper's text (same order, same labels)."""
    text = PAPER_MD.read_text()
    table = text[text.index("AE-ACT ( <i>Unified</i> )") - 400 : text.index("Table 3:")]
    rows = [line for line in table.splitlines() if line.startswith(("ACT", "AE-ACT", "MAE-ACT"))]
    assert len(rows) == len(paper.PAPER_ROWS) == 10
    for line, row in zip(rows, paper.PAPER_ROWS, strict=True):
        label = re.sub(r"<[^>]+>", "", line.split("\t")[0]).replace("( ", "(").replace(" )", ")").strip()
        assert label == row["label"]
        cells = [tuple(map(float, c.split("±"))) for c in re.findall(r"[\d.]+±[\d.]+", line)]
        ours = [(row["summary"][t][m][k]["mean"], row["summary"][t][m][k]["std"])
                for t in paper.TASKS for m in paper.MODES for k in ("success", "return")]  # fmt: skip
        assert cells == ours, row["name"]


def test_protocol_names_a_chunk_execution_that_is_not_acts():
    report = _report("mini/mae_act_ukh", BOTH) | {"recipe": {"data": {"tasks": BOTH}, "model": {"chunk_size": 100}}}
    assert viz._protocol(report) == "10 episodes x 2 seeds"  # a report from before the options: ACT's way
    report["protocol"] |= {"temporal_ensemble_k": 0.01, "execute_steps": 100}
    assert viz._protocol(report) == "10 episodes x 2 seeds"
    report["protocol"] |= {"temporal_ensemble_k": -0.2, "execute_steps": 25}
    assert viz._protocol(report) == (
        "10 episodes x 2 seeds, TE weight k = -0.2 (ACT's 0.01), w/o TE 25 of each 100-step chunk played"
    )


def test_row_key_matches_every_recipe():
    assert viz.row_key("mini/mae_act_ukh") == viz.row_key("mini_mae_act_ukh") == "mae_act_ukh"
    assert viz.row_key("mae_act_u") == "mae_act_u" and viz.row_key("ae_act_uk") == "ae_act_uk"
    assert viz.row_key("mini/act_separate_transfer_cube_images") == "act_separate"
    assert viz.row_key("tiny") is None and viz.row_key("mae_act_uhk") is None
    stems = [p.stem for p in (ROOT / "recipes").glob("*.yaml") if p.stem != "quickstart"] + [
        f"mini/{p.stem}" for p in (ROOT / "recipes" / "mini").glob("*.yaml")
    ]
    for name in stems:
        stem = name.rsplit("/", 1)[-1].removesuffix("_six")  # the six-task recipes are their row on six tasks
        key = viz.row_key(name)
        assert key is not None, name
        # a hypothesis variant (act_unified_proto_six) is its row plus a suffix and declares that row
        variant = stem.startswith(f"{key}_") and load_recipe(name).paper_row == key
        assert key == stem or key == "act_separate" or variant, name


def test_every_recipe_declares_its_paper_row():
    from maeact.config import load_recipe
    from maeact.recipe_list import list_recipes

    for name, _ in list_recipes():
        row = load_recipe(name).paper_row
        assert row in paper.PAPER, name
        report = {"name": "anything", "recipe": {"paper_row": row}}
        assert viz.report_row(report) == row  # the field, not the name, places a report


def test_table_order_merge_and_numbers():
    reports = [
        _report("mini/mae_act_ukh", BOTH, 0.61, 321.0),
        _report("mini/act_separate_insertion", ["insertion"], 0.3, 280.0),
        _report("mystery", ["insertion"], 0.2, 100.0),
        _report("mini/act_separate_transfer_cube", ["transfer_cube"], 0.9, 600.0),
    ]
    # a separate policy evaluated on the task it was NOT trained on does not enter the merged row
    reports[1]["summary"]["transfer_cube"] = {"te": _stat(0.0, 0.0)}
    lines = viz.results_markdown(reports).splitlines()
    assert lines[0].startswith("| Model | Peg Insertion w/ TE Success | Peg Insertion w/ TE Reward |")
    labels = [line.split(" | ")[0].removeprefix("| ") for line in lines[2:] if line.startswith("| ")]
    assert labels == [
        "paper: ACT (Separate)",
        "ours: mini/act_separate_insertion + mini/act_separate_transfer_cube",
        "paper: ACT (Unified)",
        "paper: AE-ACT (Unified)",
        "paper: AE-ACT (U+K)",
        "paper: AE-ACT (U+H)",
        "paper: AE-ACT (U+K+H)",
        "paper: MAE-ACT (Unified)",
        "paper: MAE-ACT (U+K)",
        "paper: MAE-ACT (U+H)",
        "paper: MAE-ACT (U+K+H)",
        "ours: mini/mae_act_ukh",
        "ours: mystery",
    ]
    rows = {line.split(" | ")[0].removeprefix("| "): line for line in lines}
    assert rows["paper: ACT (Separate)"].endswith(
        "| 0.54±0.11 | 387.30±10.38 | 0.54±0.11 | 365.23±18.46 | 0.97±0.03 | 652.28±20.36 | 0.92±0.04 | 581.87±27.23 |"
    )
    merged = rows["ours: mini/act_separate_insertion + mini/act_separate_transfer_cube"]
    assert merged.endswith("| 0.30±0.05 | 280.00±0.50 | 0.15±0.05 | 140.00±0.50 "
                           "| 0.90±0.05 | 600.00±0.50 | 0.45±0.05 | 300.00±0.50 |")  # fmt: skip
    assert rows["ours: mystery"].endswith("| 0.20±0.05 | 100.00±0.50 | 0.10±0.05 | 50.00±0.50 | - | - | - | - |")
    assert any(line.startswith("- ours: mini/mae_act_ukh: 10 episodes x 2 seeds") for line in lines)
    # Table 1's rows only, and only the rows we have a run of
    t1 = [r.label for r in viz.table_rows(reports, "table1")]
    assert t1 == [
        "paper: ACT (Separate)",
        "ours: mini/act_separate_insertion + mini/act_separate_transfer_cube",
        "paper: ACT (Unified)",
        "paper: MAE-ACT (U+K+H)",
        "ours: mini/mae_act_ukh",
        "ours: mystery",
    ]
    assert [r.label for r in viz.table_rows(reports, "matched")][2:] == [
        "paper: MAE-ACT (U+K+H)", "ours: mini/mae_act_ukh", "ours: mystery"
    ]  # fmt: skip
    assert all(r.ours for r in viz.table_rows(reports, "none"))


def test_duplicates():
    a, b = _report("mini/mae_act_u", BOTH), _report("mini/mae_act_u", BOTH)
    a["source"], b["source"] = "runs/x/eval/eval.json", "runs/y/eval/eval.json"
    labels = [r.label for r in viz.our_rows([a, b])]
    assert labels == ["ours: mini/mae_act_u [runs/x/eval/eval.json]", "ours: mini/mae_act_u [runs/y/eval/eval.json]"]
    one, two = _report("act_separate_insertion", ["insertion"]), _report("act_separate_insertion", ["insertion"])
    with pytest.raises(viz.EvalFileError, match="two ACT \\(Separate\\) reports for insertion of act_separate"):
        viz.our_rows([one, two])
    # different variants (mini vs reference) are different rows
    rows = viz.our_rows([one, _report("mini/act_separate_insertion", ["insertion"])])
    assert [r.short for r in rows] == ["act_separate", "mini/act_separate"]


def test_bar_charts(tmp_path):
    reports = [_report("mini/mae_act_ukh", BOTH, 0.6), _report("mini/act_separate_insertion", ["insertion"], 0.3)]
    out = viz.plot_success(reports, tmp_path / "f" / "success.png", dpi=60)
    assert out.stat().st_size > 20_000
    image = matplotlib.image.imread(out)
    width = max(6.0, 1.25 * 10 + 1.5)  # 10 paper groups
    assert image.shape[:2] == (8 * 60, round(width * 60)) and image.shape[2] in (3, 4)
    assert image[..., :3].std() > 0.05  # not a blank canvas
    matched = viz.plot_success(reports, tmp_path / "m.png", paper="matched", metric="return", dpi=60)
    assert matplotlib.image.imread(matched).shape[1] == round(6.0 * 60)
    with pytest.raises(ValueError, match="nothing to plot"):
        viz.plot_success([], tmp_path / "x.png", paper="none")
    with pytest.raises(ValueError, match="metric must be success or return"):
        viz.plot_success(reports, tmp_path / "x.png", metric="stage_4")


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"missing\.json does not exist; run `maeact eval"):
        viz.load_report(tmp_path / "missing.json")
    with pytest.raises(FileNotFoundError, match=r"holds no eval\.json"):
        viz.load_report(tmp_path)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(viz.EvalFileError, match=r"bad\.json is not valid JSON \(Expecting property name"):
        viz.load_report(tmp_path / "bad.json")
    (tmp_path / "other.json").write_text(json.dumps({"loss": 1.0}))
    with pytest.raises(viz.EvalFileError, match=r"other\.json is not a maeact eval\.json"):
        viz.load_report(tmp_path / "other.json")
    (tmp_path / "stack.json").write_text(json.dumps({"name": "x", "summary": {"stack": {}}}))
    with pytest.raises(viz.EvalFileError, match=r"no results for a registered task \(tasks found: stack\)"):
        viz.load_report(tmp_path / "stack.json")
    broken = _report("x", ["insertion"])
    broken["summary"]["insertion"]["te"]["success"] = 0.5
    with pytest.raises(viz.EvalFileError, match=r"summary\.insertion\.te\.success has no mean/std"):
        viz.load_report(_write(tmp_path, broken))
    # a run folder works as well as its eval.json
    good = _write(tmp_path / "run", _report("mini/act_unified", BOTH))
    assert viz.load_report(good.parent)["source"] == str(good)
    with pytest.raises(ValueError, match=r"paper must be one of all\|table1"):
        viz.table_rows([], "some")


@pytest.mark.simulation  # a fresh interpreter or processes
def test_script(tmp_path):
    """Run as the figure entry point (``python -m viz.results`` from the repository): files written, and a one-line
    error."""
    evals = [_write(tmp_path, _report("mini/mae_act_ukh", BOTH)), _write(tmp_path, _report("act_unified", BOTH))]
    cmd = [sys.executable, "-m", "viz.results", *map(str, evals), "--out", str(tmp_path / "fig"), "--paper", "matched"]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "| ours: mini/mae_act_ukh | 0.50±0.05 |" in done.stdout
    assert (tmp_path / "fig" / "results.md").read_text().count("\n| ") == 5  # separator, 2 paper + 2 ours rows
    assert (tmp_path / "fig" / "success.png").stat().st_size > 10_000 and (tmp_path / "fig" / "return.png").is_file()
    bad = subprocess.run([*cmd[:3], str(tmp_path / "nope.json")], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert bad.returncode == 1
    assert bad.stderr.strip().splitlines() == [f"error: {tmp_path / 'nope.json'} does not exist; "
                                               "run `maeact eval --ckpt <run>/best.pt` to write it"]  # fmt: skip


def test_row_key_accepts_a_checkpoint_label():
    from viz.results import row_key

    assert row_key("mini/mae_act_u@last") == "mae_act_u"
    assert row_key("mini/mae_act_ukh@last") == "mae_act_ukh"


def test_six_task_reports_get_a_column_per_task(tmp_path):
    """Tasks beyond the paper's: a column (and a bar colour) each, registry order and labels; the paper's rows
    read '-' there; a separate row merges one run per task, mirror tasks included."""
    from maeact.envs.tasks import TASKS

    six = list(TASKS)
    reports = [_report("mini/mae_act_ukh_six", six, 0.4, 200.0)]
    reports += [_report(f"mini/act_separate_{t}_six", [t], 0.7, 300.0) for t in reversed(six)]
    assert viz.report_tasks(reports) == six and viz.report_tasks(reports[:1], "none") == six
    lines = viz.results_markdown(reports, paper="matched").splitlines()
    assert lines[0].count("w/ TE Success") == 6 and "| Cube to Bin w/o TE Reward |" in lines[0]
    assert lines[0].index("Peg Insertion w/") < lines[0].index("Transfer Cube (mirror) w/")
    rows = {line.split(" | ")[0].removeprefix("| "): line for line in lines if line.startswith("| ")}
    assert rows["paper: MAE-ACT (U+K+H)"].endswith("| - | - | - | - |")  # no paper number for cube_to_bin
    merged = next(label for label in rows if label.startswith("ours: mini/act_separate_"))
    assert rows[merged].count("0.70±0.05") == 6  # one run per task, each in its own column
    assert rows[merged].count("|") == 2 + 4 * 6
    out = viz.plot_success(reports, tmp_path / "six.png", paper="matched", dpi=50)
    assert matplotlib.image.imread(out)[..., :3].std() > 0.05
    # without its recipe, a separate report's task comes from its name: the longest registered name in it
    bare = {"name": "mini/act_separate_transfer_cube_mirror_six", "summary": {}}
    assert viz._trained_tasks(bare) == ["transfer_cube_mirror"]
