"""viz/fit_vs_success.py: per-task validation L1 against success between a multi-task row's seeds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from maeact.analysis.ranks import ranks, spearman
from viz import fit_vs_success as fit

TASKS = ["insertion", "transfer_cube", "stack_cube"]


def _mode(success: float) -> dict:
    stat = {"mean": success, "std": 0.0, "per_seed": [success]}
    return {"episodes": 100, "seeds": 2, "success": stat, **{f"stage_{k}": stat for k in (1, 2, 3, 4)}}


def _run(folder: Path, row: str, seed: int, tasks: list[str], success: list[float], l1: list[float] | None) -> None:
    run = folder / row / f"seed{seed}"
    (run / "metrics" / "val").mkdir(parents=True)
    summary = {t: {"te": _mode(v), "no_te": _mode(v / 2)} for t, v in zip(tasks, success, strict=True)}
    report = {"summary": summary, "checkpoint_step": 500, "recipe": {"data": {"tasks": tasks}}}
    (run / "eval.json").write_text(json.dumps(report))
    for i, value in enumerate(l1 or []):  # the evaluated step's value, then a later one that must not be read
        (run / "metrics" / "val" / f"l1_task{i}.csv").write_text(f"250,0.9\n500,{value}\n750,0.01\n")


def test_ranks_share_ties_and_spearman_is_pearson_on_ranks():
    assert ranks(np.array([0.3, 0.1, 0.3, 0.2])).tolist() == [2.5, 0.0, 2.5, 1.0]
    x = np.array([1.0, 2.0, 3.0, 4.0])
    assert spearman(x, x**3) == pytest.approx(1.0) and spearman(x, -x) == pytest.approx(-1.0)


def test_the_better_fitting_seed_succeeding_more_is_a_negative_correlation(tmp_path):
    # Two rows x three tasks x two seeds; in every (row, task) the seed with the lower L1 succeeds more, by 5x the
    # L1 gap (gaps 0.01 ... 0.06), so the ranks of the deviations are exactly reversed. Under the null each of the
    # 6 groups swaps its two successes at random: |rho'| = 1 only for the 2 of 2^6 all-alike draws.
    _run(tmp_path, "mae_act_ukh_six", 0, TASKS, [0.8, 0.2, 0.6], [0.05, 0.09, 0.06])
    _run(tmp_path, "mae_act_ukh_six", 1, TASKS, [0.75, 0.3, 0.45], [0.06, 0.07, 0.09])
    _run(tmp_path, "act_unified_six", 0, TASKS, [0.8, 0.2, 0.6], [0.05, 0.10, 0.06])
    _run(tmp_path, "act_unified_six", 1, TASKS, [0.6, 0.45, 0.3], [0.09, 0.05, 0.12])
    for seed in (0, 1):  # a merged separate row (one run per task) is not one run's fit: left out
        for task in TASKS:
            _run(tmp_path, f"act_separate_{task}_six", seed, [task], [0.5 + 0.1 * seed], [0.05])
    result = fit.fit_vs_success(tmp_path)
    assert sorted({c["row"] for c in result["cells"]}) == ["act_unified_six", "mae_act_ukh_six"]
    cell = next(c for c in result["cells"] if c["row"] == "mae_act_ukh_six" and c["task"] == "insertion")
    assert cell["val_l1"] == [0.05, 0.06] and cell["success"] == [0.8, 0.75]  # at the evaluated step 500
    assert result["pairs"] == 12 and result["groups"] == 6
    assert result["spearman"] == pytest.approx(-1.0) and abs(result["p_two_sided"] - 2 / 64) < 0.006
    assert "| mae_act_ukh_six | Peg Insertion | 0, 1 | 0.0500 / 0.0600 | 0.80 / 0.75 |" in fit.markdown(result)


def test_a_seed_without_validation_curves_is_shown_and_left_out_of_the_test(tmp_path):
    _run(tmp_path, "mae_act_ukh_six", 0, TASKS, [0.8, 0.2, 0.6], [0.05, 0.09, 0.06])
    _run(tmp_path, "mae_act_ukh_six", 1, TASKS, [0.4, 0.7, 0.3], None)
    with pytest.raises(SystemExit, match="no multi-task row with >= 2 seeds and validation L1"):
        fit.fit_vs_success(tmp_path)
    _run(tmp_path, "act_unified_six", 0, TASKS, [0.1, 0.2, 0.3], [0.05, 0.05, 0.05])
    _run(tmp_path, "act_unified_six", 1, TASKS, [0.3, 0.2, 0.1], [0.04, 0.05, 0.06])
    result = fit.fit_vs_success(tmp_path, permutations=200)
    assert result["groups"] == 3 and "| 0.0500 / - |" in fit.markdown(result)
    out = tmp_path / "fit.json"
    assert fit.main([str(tmp_path), "--mode", "no_te", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["mode"] == "no_te"
    with pytest.raises(SystemExit, match="is not a study folder"):
        fit.main([str(tmp_path / "missing")])


def _gap_run(folder: Path, row: str, seed: int, tasks: list[str], success: list[float], l1: list[float]) -> None:
    """A run evaluated at step 500 whose validation L1 goes on to ``l1`` at its final step 3000."""
    _run(folder, row, seed, tasks, success, None)
    for i, value in enumerate(l1):
        (folder / row / f"seed{seed}" / "metrics" / "val" / f"l1_task{i}.csv").write_text(f"500,0.2\n3000,{value}\n")


def _gap_study(folder: Path) -> None:
    # Control: one separate run per task, L1 0.05, success 0.5. Three multi-task rows whose gaps, centred on each
    # row's mean over tasks, are distinct and whose success gaps fall as 5x their fit gaps rise (within rows
    # rho = -1), and whose mean gaps fall the same way between rows (B fits best and loses least, C worst).
    for task in TASKS:
        _gap_run(folder, f"act_separate_{task}_six", 0, [task], [0.5], [0.05])
    _gap_run(folder, "row_a", 0, TASKS, [0.7, 0.75, 0.55], [0.04, 0.06, 0.10])  # fit gaps 0, 0.01, 0.05
    _gap_run(folder, "row_a", 1, TASKS, [0.9, 0.75, 0.55], [0.06, 0.06, 0.10])
    _gap_run(folder, "row_b", 0, TASKS, [0.95, 0.75, 0.7], [0.03, 0.07, 0.08])
    _gap_run(folder, "row_c", 0, TASKS, [0.425, 0.28, 0.195], [0.055, 0.084, 0.101])


def test_a_row_loses_against_separate_where_it_fits_worse_than_separate(tmp_path):
    _gap_study(tmp_path)
    result = fit.gap_to_separate(tmp_path, permutations=4000)
    assert result["control"]["row"] == "act_separate_six" and result["control"]["val_l1"] == [0.05] * 3
    row_a = next(c for c in result["rows"] if c["row"] == "row_a")
    assert row_a["seeds"] == [2, 2, 2]  # means over the row's seeds, at the final step (0.2 at step 500 unread)
    assert row_a["fit_gap"] == pytest.approx([0.0, 0.01, 0.05]) and row_a["success_gap"] == pytest.approx(
        [0.3, 0.25, 0.05]
    )
    within, between = result["within_rows"], result["between_rows"]
    assert within["spearman"] == pytest.approx(-1.0) and within["orders"] == 6 and within["cells"] == 9
    assert within["p_two_sided"] == pytest.approx(1 / 6)  # only the identity of the 3 tasks' 6 orders
    assert between["spearman"] == pytest.approx(-1.0) and abs(between["p_two_sided"] - 2 / 6) < 0.03
    table = fit.gap_markdown(result)
    assert "| row_a | 2, 2, 2 | +0.0000 / +0.30 | +0.0100 / +0.25 | +0.0500 / +0.05 | +0.0200 / +0.20 |" in table
    at_evaluated = fit.gap_to_separate(tmp_path, at="evaluated", permutations=200)  # every run's L1 at 500: 0.2
    assert all(g == pytest.approx(0.0) for c in at_evaluated["rows"] for g in c["fit_gap"])
    assert at_evaluated["within_rows"]["spearman"] is None  # nothing to rank: said so, not NaN
    assert "undefined (a gap is the same everywhere)" in fit.gap_markdown(at_evaluated)


def test_the_fit_ratio_curve_says_whether_the_gap_closes_with_training(tmp_path):
    _gap_study(tmp_path)  # every run: L1 0.2 at step 500; at 3000 row A 0.05 / 0.06 / 0.10, the control 0.05
    result = fit.fit_ratio_curves(tmp_path)
    assert result["control"] == "act_separate_six" and sorted(result["ratios"]) == ["row_a", "row_b", "row_c"]
    assert result["ratios"]["row_a"]["stack_cube"] == pytest.approx({500: 1.0, 3000: 2.0})
    assert "| row_a | Transfer Cube | 1.00 | 1.20 |" in fit.ratio_markdown(result)


def test_the_training_batch_ratio_averages_its_noisy_points_over_a_window(tmp_path):
    # Training L1 logged every 50 steps, alternating: the control 0.4 / 0.2 (0.2 at multiples of 100), the rows'
    # transfer cube out of phase (0.2 / 0.4), their other tasks in phase. Single points would give ratios of 0.5
    # and 2.0 by turns; each point is the mean over the 250 steps up to it instead.
    _gap_study(tmp_path)
    for run in tmp_path.glob("*/seed*"):
        (run / "metrics" / "train").mkdir()
        multi = not run.parent.name.startswith("act_separate")
        for i in range(3 if multi else 1):
            high, low = (0.2, 0.4) if multi and i == 1 else (0.4, 0.2)
            lines = [f"{s},{high if s % 100 else low}" for s in range(50, 550, 50)]
            (run / "metrics" / "train" / f"l1_task{i}.csv").write_text("\n".join(lines) + "\n")
    result = fit.fit_ratio_curves(tmp_path, split="train")
    assert result["split"] == "train"
    cube = result["ratios"]["row_a"]["transfer_cube"]
    # step 500: (250, 500] holds 300 ... 500, control 0.2 0.4 0.2 0.4 0.2 (0.28), row 0.4 0.2 0.4 0.2 0.4 (0.32)
    assert cube[500] == pytest.approx(0.32 / 0.28) and cube[450] == pytest.approx(0.28 / 0.32)
    assert cube[50] == pytest.approx(0.5)  # the first point has only itself
    assert result["ratios"]["row_a"]["insertion"] == pytest.approx({s: 1.0 for s in range(50, 550, 50)})
    assert "Training-batch L1 (means over 250 steps)" in fit.ratio_markdown(result)


def test_an_unevaluated_probe_run_is_read_against_the_control(tmp_path):
    _gap_study(tmp_path)  # control: validation L1 0.2 at step 500 and 0.05 at 3000 for every task
    for run in tmp_path.glob("act_separate_*/seed0"):
        (run / "metrics" / "train").mkdir()
        (run / "metrics" / "train" / "l1_task0.csv").write_text("250,0.5\n500,0.2\n")
    probe = tmp_path / "runs" / "wide"  # a run folder as `maeact train` leaves it: metrics/scalars, config.yaml
    for split, values in (("train", ["250,0.5\n500,0.3\n"] * 3), ("val", ["500,0.2\n", "500,0.3\n", "500,0.1\n"])):
        (probe / "metrics" / "scalars" / split).mkdir(parents=True)
        for i, text in enumerate(values):
            (probe / "metrics" / "scalars" / split / f"l1_task{i}.csv").write_text(text)
    (probe / "config.yaml").write_text("data:\n  tasks: [" + ", ".join(TASKS) + "]\n")
    result = fit.probe_ratios(probe, tmp_path)
    assert result["control"] == "act_separate_six" and result["tasks"] == TASKS
    assert result["ratios"]["val"]["transfer_cube"] == pytest.approx({500: 1.5})  # 0.3 / 0.2 (3000 not logged)
    assert result["ratios"]["train"]["insertion"] == pytest.approx({250: 1.0, 500: 1.5})  # (250, 500]: 500 alone
    table = fit.probe_markdown(result)
    assert "| mean | 1.00 | 1.50 |" in table and "| mean | 1.00 |\n" in table + "\n"
    empty = tmp_path / "runs" / "fresh"  # started, nothing logged yet: said so, not an empty table
    (empty / "metrics" / "scalars").mkdir(parents=True)
    (empty / "config.yaml").write_text((probe / "config.yaml").read_text())
    nothing = fit.probe_markdown(fit.probe_ratios(empty, tmp_path))
    assert "no validation L1 at a multiple of 250 steps logged yet" in nothing
    with pytest.raises(SystemExit, match=r"holds no config\.yaml"):
        fit.probe_ratios(tmp_path / "runs", tmp_path)


def test_the_control_must_be_one_row_of_separate_runs(tmp_path):
    _gap_study(tmp_path)
    for task in TASKS:  # a second separate row (another capacity) makes the control ambiguous
        _gap_run(tmp_path, f"act_separate_{task}_wide", 0, [task], [0.6], [0.04])
    with pytest.raises(SystemExit, match=r"ambiguous \(act_separate_six, act_separate_wide\); name it with --control"):
        fit.gap_to_separate(tmp_path)
    wide = fit.gap_to_separate(tmp_path, control="act_separate_wide", permutations=200)
    assert wide["control"]["val_l1"] == [0.04] * 3
    assert [c["row"] for c in wide["rows"]] == ["row_a", "row_b", "row_c"]  # not the other separate row
    with pytest.raises(SystemExit, match="no row 'act_separate' in the study"):
        fit.gap_to_separate(tmp_path, control="act_separate")
    out = tmp_path / "fit.json"
    assert fit.main([str(tmp_path), "--control", "act_separate_six", "--out", str(out)]) == 0
    written = json.loads(out.read_text())
    assert (
        set(written["gap_to_separate"]) == {"final", "evaluated"} and "row_a" in written["fit_ratio_curves"]["ratios"]
    )
    assert written["gap_to_separate"]["final"]["within_rows"]["spearman"] == pytest.approx(-1.0)
