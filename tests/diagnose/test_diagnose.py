"""`maeact diagnose`: the list, bad input, and every diagnostic's output on a tiny checkpoint equal to what its old
script wrote.

``tests/fixtures/diagnose/`` holds what the seven scripts these diagnostics were (``scripts/closest_approach.py``
and the others as of commit d43256c, removed since) wrote on this module's tiny checkpoint, run from its work
folder with the arguments of :data:`CASES` (grad_cosine.py printed its JSON to stdout and its table to stderr;
prototype_probe.py printed only JSON). Each case runs the same arguments through ``maeact diagnose`` and compares
the JSON (its text, or, on a CPU whose float rounding differs, its numbers to 1e-5) and the table (text).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import pytest
import torch

from maeact.checkpoint import save_checkpoint
from maeact.cli import main
from maeact.config import load_recipe
from maeact.data.dataset import TaskDatasets
from maeact.diagnose import DIAGNOSTICS, load_diagnostic
from maeact.diagnose.harness import INPUT_FLAGS, play_probed
from maeact.evaluation import SELECTION_SEED_BASE, EvalProtocol, evaluate
from maeact.modules import build_policy
from tests.conftest import TINY_MAE_ACT
from tests.scripts import ROOT, fresh_python

FIXTURES = ROOT / "tests" / "fixtures" / "diagnose"
CKPT = "tiny_row/seed0/best_success.pt"
CASES: dict[str, list[str]] = {
    stem: line.replace("CKPT", CKPT).split()
    for stem, line in {
        "closest_approach": "closest_approach --ckpt CKPT --tasks transfer_cube --episodes 1 --group 1",
        "closest_approach_no_te": "closest_approach --ckpt CKPT --tasks transfer_cube --episodes 1 --no-te --group 1",
        "insertion_endpoint": "insertion_endpoint --ckpt CKPT --episodes 1 --group 1",
        "phase_error": "phase_error --ckpt CKPT --data-root data --joints 6,13 --qpos-noise 0.5 --phases 4 "
        "--horizons 5",
        "phase_error_heldout": "phase_error --ckpt CKPT --heldout-root data",
        "grad_cosine": "grad_cosine --ckpt CKPT --batches 2",
        "prototype_demos": "prototype_demos --ckpt CKPT --batches 2",
        "prototype_beliefs": "prototype_beliefs --recording eval/rollouts.rrd",
        "te_weight": "te_weight --ckpt CKPT --ks 0.01,-1 --tasks transfer_cube --episodes 1 --root te_probe",
        "start_ambiguity": "start_ambiguity --eval-json eval/eval.json --also transfer_cube_mirror,insertion_mirror "
        "--samples 2000",
    }.items()
}
"""fixture stem -> the arguments (the old script's, in `maeact diagnose` form; the scripts played each episode alone,
at batch 1: ``--group 1``)."""


@pytest.fixture(scope="module")
def work(tiny_dataset_root, tmp_path_factory) -> Path:
    """The fixtures' work folder: a real (untrained) state-only MAE-ACT checkpoint at :data:`CKPT` with statistics
    from the tiny episodes, ``data`` linked to them, and ``eval/`` a 9-step evaluation with a recording."""
    work = tmp_path_factory.mktemp("diagnose")
    recipe = load_recipe(None, ["name=tiny", f"data.root={tiny_dataset_root}",
                                f"data.cache_dir={work / 'cache'}", *TINY_MAE_ACT])  # fmt: skip
    ds = TaskDatasets.build(recipe.data, chunk_size=10, observation="state", progress=False)
    torch.manual_seed(0)
    path = work / CKPT
    path.parent.mkdir(parents=True)
    save_checkpoint(path, recipe=recipe, policy=build_policy(recipe.model), processor=ds.processor, step=0)
    (work / "data").symlink_to(tiny_dataset_root)
    evaluate(path, tasks=["transfer_cube", "insertion"], episodes=2, seeds=1, max_steps=9, record=2,
             temporal_ensemble="on", out=work / "eval", progress=False)  # fmt: skip
    return work


def assert_same(new, old, where: str = "") -> None:
    """Equal JSON values: keys in the same order, strings and integers exact, floats to 1e-5 (float32 sums
    rounded by another CPU's kernels: a std over a few cosines near 0.74 moved 2e-6 between AVX-512 and AVX2)."""
    if isinstance(old, dict):
        assert isinstance(new, dict) and list(new) == list(old), f"{where}: keys {list(new)} != {list(old)}"
        for key in old:
            assert_same(new[key], old[key], f"{where}/{key}")
    elif isinstance(old, list):
        assert isinstance(new, list) and len(new) == len(old), f"{where}: {new} != {old}"
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            assert_same(a, b, f"{where}/{i}")
    elif isinstance(old, float):
        assert new == pytest.approx(old, rel=1e-5, abs=1e-7), f"{where}: {new} != {old}"
    else:
        assert new == old and type(new) is type(old), f"{where}: {new!r} != {old!r}"


@pytest.mark.parametrize("stem", CASES)
def test_each_diagnostic_writes_what_its_old_script_wrote(work, stem, monkeypatch, capsys):
    monkeypatch.chdir(work)
    out = Path("new") / f"{stem}.json"
    assert main(["diagnose", *CASES[stem], "--out", str(out)]) == 0
    table = out.with_suffix(".md").read_text()
    assert capsys.readouterr().out == table  # the table on stdout, the same as beside the JSON
    text, expected = out.read_text(), (FIXTURES / f"{stem}.json").read_text()
    if text != expected:  # only a float's last digits may differ (another CPU's rounding)
        assert_same(json.loads(text), json.loads(expected))
    if (FIXTURES / f"{stem}.md").is_file():  # prototype_probe.py printed no table
        assert table == (FIXTURES / f"{stem}.md").read_text()
    else:
        assert len(table.splitlines()) >= 3 and table.startswith("| ")


class QposDigest:
    """A step probe that digests each step's next qpos, as `maeact eval` digests an episode's trajectory."""

    def __init__(self, task: str) -> None:
        self.digest, self.steps, self.envs = hashlib.sha1(), 0, set()

    def step(self, env, td) -> None:
        self.digest.update(td["next", "observation", "qpos"].numpy().tobytes())
        self.steps, self.envs = self.steps + 1, self.envs | {id(env)}

    def record(self) -> dict:
        return {"digest": self.digest.hexdigest(), "steps": self.steps, "env": self.envs.pop()}


def test_the_closed_loop_measures_the_episodes_an_evaluation_of_its_group_plays(work):
    """Three episodes in lockstep groups of 2 (the second padded): each probe sees every step of its own episode in
    its own env of the group, the very trajectory `maeact eval` reports at that G (its digest), in report order."""
    protocol = EvalProtocol(tasks=("transfer_cube",), episodes=3, seeds=1, temporal_ensemble="on", max_steps=30,
                            group=2)  # fmt: skip
    probed = play_probed(work / CKPT, protocol, QposDigest)
    report = evaluate(work / CKPT, protocol, out=work / "eval_g2", progress=False)
    assert [e["episode"] for e in probed] == [0, 1, 2] and {e["steps"] for e in probed} == {30}
    assert [(e["digest"], e["stage"]) for e in probed] == [(e["digest"], e["max_reward"]) for e in report["episodes"]]
    first, second, third = (e["env"] for e in probed)
    assert first != second and third == first  # two envs stepped side by side; the next group reuses the first
    alone = play_probed(work / CKPT, dataclasses.replace(protocol, group=1), QposDigest)
    assert len({e["env"] for e in alone}) == 1  # at G = 1 each episode is played alone, in one env


@pytest.mark.parametrize("stem", ["closest_approach", "insertion_endpoint", "phase_error", "phase_error_heldout",
                                  "grad_cosine", "te_weight", "start_ambiguity"])  # fmt: skip
def test_report_reprints_a_saved_table_without_measuring(stem, capsys):
    name = CASES[stem][0]
    options = ["--heldout-root", "data"] if stem == "phase_error_heldout" else []
    assert main(["diagnose", name, "--report", str(FIXTURES / f"{stem}.json"), *options]) == 0
    assert capsys.readouterr().out == (FIXTURES / f"{stem}.md").read_text()


def test_te_weight_reuses_a_finished_evaluation_and_runs_another_k(work, tmp_path, capsys):
    args = ["diagnose", "te_weight", "--ckpt", str(work / CKPT), "--tasks", "transfer_cube", "--episodes", "1",
            "--root", str(tmp_path)]  # fmt: skip
    assert main([*args, "--ks", "-0.5"]) == 0
    saved = tmp_path / "tiny_row" / "seed0" / "k-0.5" / "eval.json"
    report, written = json.loads(saved.read_text()), saved.stat().st_mtime_ns
    assert report["protocol"]["seeds"] == [SELECTION_SEED_BASE] and report["protocol"]["temporal_ensemble_k"] == -0.5
    assert {e["temporal_ensemble"] for e in report["episodes"]} == {True}
    first = capsys.readouterr().out.splitlines()
    assert main([*args, "--ks=-0.5,0.2"]) == 0  # k -0.5: the same checkpoint and protocol, read, not rerun
    assert saved.stat().st_mtime_ns == written
    assert (tmp_path / "tiny_row" / "seed0" / "k0.2" / "eval.json").is_file()  # another k: another evaluation
    rows = capsys.readouterr().out.splitlines()
    assert rows[:3] == first and rows[3].startswith(f"| {work / CKPT} | 0.2 | ")


def test_list_names_every_diagnostic_with_its_question(capsys):
    assert main(["diagnose", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(DIAGNOSTICS)
    for line, (name, question) in zip(lines, DIAGNOSTICS.items(), strict=True):
        assert line.endswith(question)
        diagnostic = load_diagnostic(name)
        assert diagnostic.name == name and diagnostic.reads in INPUT_FLAGS and diagnostic.help


def test_the_list_and_the_parser_load_neither_torch_nor_mujoco():
    fresh_python(
        "import sys",
        "from maeact.cli import main",
        "assert main(['diagnose', '--list']) == 0",
        "assert 'torch' not in sys.modules and 'mujoco' not in sys.modules, 'diagnose --list imported them'",
    )


def _error(capsys, *argv: str) -> str:
    """The one line a bad command prints (argparse's own errors exit from the parser, the others return 2)."""
    try:
        code = main(list(argv))
    except SystemExit as e:
        code = e.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err
    return err


def test_bad_input_is_one_error_line(work, tmp_path, capsys):
    ckpt = str(work / CKPT)
    assert "did you mean 'closest_approach'" in _error(capsys, "diagnose", "closest_aproach", "--ckpt", ckpt)
    assert "unknown diagnostic 'nope'" in _error(capsys, "diagnose", "nope")
    assert "name a diagnostic" in _error(capsys, "diagnose")
    missing = str(tmp_path / "missing.pt")
    assert f"checkpoint {missing} does not exist" in _error(capsys, "diagnose", "closest_approach", "--ckpt", missing)
    assert "needs --ckpt" in _error(capsys, "diagnose", "insertion_endpoint")
    assert "reads one checkpoint, got 2" in _error(capsys, "diagnose", "grad_cosine", "--ckpt", ckpt, ckpt)
    assert "was not trained on stack_cube" in _error(capsys, "diagnose", "closest_approach", "--ckpt", ckpt,
                                                     "--tasks", "stack_cube")  # fmt: skip
    assert "--out names the JSON file" in _error(capsys, "diagnose", "closest_approach", "--ckpt", ckpt, "--out",
                                                 str(tmp_path / "x.md"))  # fmt: skip
    assert "is not a maeact eval report" in _error(capsys, "diagnose", "start_ambiguity", "--eval-json",
                                                   str(FIXTURES / "te_weight.json"))  # fmt: skip
    assert "unrecognized arguments: --bogus" in _error(capsys, "diagnose", "grad_cosine", "--ckpt", ckpt, "--bogus")
    assert "is not a saved te_weight result" in _error(capsys, "diagnose", "te_weight", "--report",
                                                       str(FIXTURES / "grad_cosine.json"))  # fmt: skip
    assert "is a folder, not a file" in _error(capsys, "diagnose", "grad_cosine", "--ckpt", str(tmp_path))
    assert "needs --eval-json" in _error(capsys, "diagnose", "start_ambiguity")
    assert "not a readable JSON" in _error(capsys, "diagnose", "grad_cosine", "--report",
                                           str(FIXTURES / "grad_cosine.md"))  # fmt: skip
