"""maeact.analysis (viz/study.py: its entry for a folder without a manifest): rows over training seeds, the
separate-row merge, mean ± std, curves, bars, row differences and the
tasks' trade-off between seeds (maeact.analysis.tradeoff)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from maeact.analysis import study_figures, study_tables
from maeact.analysis.bootstrap import difference, mean_difference
from maeact.analysis.runs import load_study
from maeact.analysis.tradeoff import tradeoff
from viz import study


def _mode(success: float, episodes: int = 100) -> dict:
    stat = {"mean": success, "std": 0.0, "per_seed": [success]}
    return {"episodes": episodes, "seeds": 2, "success": stat, **{f"stage_{k}": stat for k in (1, 2, 3, 4)}}


def _run(folder: Path, row: str, seed: int, success: dict[str, float], curve: dict[str, list[float]]) -> None:
    run = folder / row / f"seed{seed}"
    (run / "metrics" / "eval").mkdir(parents=True)
    summary = {t: {"te": _mode(v), "no_te": _mode(v / 2)} for t, v in success.items()}
    (run / "eval.json").write_text(json.dumps({"summary": summary, "checkpoint_step": 500 * (seed + 1)}))
    for task, values in curve.items():
        rows = "".join(f"{500 * (i + 1)},{v}\n" for i, v in enumerate(values))
        (run / "metrics" / "eval" / f"success_{task}.csv").write_text(rows)


def test_study_rows_merge_the_separate_halves_and_average_over_seeds(tmp_path):
    for seed, (ins, cube) in enumerate([(0.4, 0.9), (0.6, 1.0)]):
        _run(tmp_path, "act_separate_insertion_d256", seed, {"insertion": ins}, {"insertion": [0.1, ins]})
        _run(tmp_path, "act_separate_transfer_cube_d256", seed, {"transfer_cube": cube}, {"transfer_cube": [cube]})
        _run(tmp_path, "act_unified_d256", seed, {"insertion": ins / 2, "transfer_cube": cube},
             {"insertion": [0.0, ins / 2], "transfer_cube": [0.5, cube]})  # fmt: skip
    rows = load_study(tmp_path)
    assert sorted(rows) == ["act_separate_d256", "act_unified_d256"]
    assert sorted(rows["act_separate_d256"].runs) == ["insertion", "transfer_cube"]
    table = study_tables.study_table(rows, ["insertion", "transfer_cube"])
    separate = next(line for line in table.splitlines() if line.startswith("| act_separate_d256"))
    assert "**0.50 ± 0.10** (0.40, 0.60; 100 ep)" in separate  # insertion w/ TE over the two seeds
    assert "**0.95 ± 0.05**" in separate and "| 0 (500), 1 (1000) |" in separate
    study.main([str(tmp_path), "--out", str(tmp_path / "fig")])
    for name in ("curves.png", "success.png"):
        assert matplotlib.image.imread(tmp_path / "fig" / name).shape[0] > 100
    assert "stage 4" in (tmp_path / "fig" / "study.md").read_text()


def test_six_task_study_merges_one_run_per_task_and_draws_a_panel_per_task(tmp_path):
    from maeact.envs.tasks import TASKS

    six = list(TASKS)
    for seed in (0, 1):
        for task in six:  # the recipe says which task a separate run was trained on (mirror names hold others)
            _run(tmp_path, f"act_separate_{task}_six", seed, {task: 0.8}, {task: [0.5, 0.8]})
            report = tmp_path / f"act_separate_{task}_six" / f"seed{seed}" / "eval.json"
            data = json.loads(report.read_text())
            report.write_text(json.dumps({**data, "recipe": {"data": {"tasks": [task]}}}))
        _run(tmp_path, "mae_act_ukh_six", seed, dict.fromkeys(six, 0.3), {t: [0.1, 0.3] for t in six})
        report = tmp_path / "mae_act_ukh_six" / f"seed{seed}" / "eval.json"
        data = json.loads(report.read_text())
        hit = 0.5 + 0.25 * seed  # seed 0 believes the true task half the time, seed 1 three quarters
        for modes in data["summary"].values():
            modes["te"]["task_accuracy"] = {"mean": hit, "std": 0.0, "per_seed": [hit]}
        share = [[hit if j == i else (1 - hit if j == (i + 1) % 6 else 0.0) for j in range(6)] for i in range(6)]
        data["confusion"] = {"unit": "control steps", "believed": six, "te": {"true": six, "share": share}}
        report.write_text(json.dumps(data))
    rows = load_study(tmp_path)
    assert sorted(rows) == ["act_separate_six", "mae_act_ukh_six"]
    assert sorted(rows["act_separate_six"].runs) == sorted(six)
    assert all(len(runs) == 2 for runs in rows["act_separate_six"].runs.values())
    table = study_tables.study_table(rows, six)
    assert table.splitlines()[0].count("w/ TE") == 6 and "Transfer Cube (mirror) w/o TE" in table
    assert table.count("**0.80 ± 0.00**") == 6 and table.count("**0.30 ± 0.00**") == 6
    assert study_tables.stage_table(rows, six).splitlines()[0].count("stage") == 4 * 6
    study.main([str(tmp_path), "--out", str(tmp_path / "fig")])
    curves = matplotlib.image.imread(tmp_path / "fig" / "curves.png")
    assert curves.shape[0] == 2 * 4 * 120 and curves.shape[1] == 3 * 6 * 120  # 2 lines of 3 panels, 120 dpi
    text = (tmp_path / "fig" / "study.md").read_text()
    assert "Cube to Bin" in text and "## Prototype accuracy" in text
    accuracy = next(line for line in text.splitlines() if line.startswith("| mae_act_ukh_six | 0.62"))
    assert accuracy.count("0.62 ± 0.12") == 6 and accuracy.count("| - ") == 6  # TE only in these reports
    assert "mean over 2 training seed(s)" in text
    assert "| Cube to Bin | 0.38 | 0.00 | 0.00 | 0.00 | 0.00 | **0.62** |" in text  # row i: (i + 1) % 6 confused


def test_curves_put_each_schedule_length_on_its_own_line_of_panels(tmp_path):
    """Rows trained 1000 and 2000 steps (selection curves ending there) get separate lines of task panels."""
    both = ("insertion", "transfer_cube")
    _run(tmp_path, "act_unified_d256", 0, dict.fromkeys(both, 0.5), {t: [0.1, 0.5] for t in both})
    _run(tmp_path, "act_unified_d256_long", 0, dict.fromkeys(both, 0.5), {t: [0.1, 0.3, 0.4, 0.5] for t in both})
    _run(tmp_path, "act_separate_insertion_d256_long", 0, {"insertion": 0.6}, {"insertion": [0.2, 0.4, 0.5, 0.6]})
    rows = load_study(tmp_path)
    assert study_figures.schedule_groups(rows) == {1000: ["act_unified_d256"],
                                           2000: ["act_separate_d256_long", "act_unified_d256_long"]}  # fmt: skip
    study.main([str(tmp_path), "--out", str(tmp_path / "fig")])
    curves = matplotlib.image.imread(tmp_path / "fig" / "curves.png")
    assert curves.shape[:2] == (2 * 4 * 120, 2 * 6 * 120)  # two lines (schedules) of two task panels, 120 dpi


def test_last_checkpoint_evaluations_are_their_own_rows(tmp_path):
    """seed<k>/last/eval.json (ALSO_LAST=1) is the row <row>@last: its own cells, no curves, w/ TE only."""
    _run(tmp_path, "act_unified_d256_long", 0, {"insertion": 0.3, "transfer_cube": 0.9},
         {"insertion": [0.1, 0.3], "transfer_cube": [0.9, 0.9]})  # fmt: skip
    last = tmp_path / "act_unified_d256_long" / "seed0" / "last"
    last.mkdir()
    summary = {t: {"te": _mode(v)} for t, v in {"insertion": 0.0, "transfer_cube": 1.0}.items()}
    (last / "eval.json").write_text(json.dumps({"summary": summary, "checkpoint_step": 12000}))
    rows = load_study(tmp_path)
    assert sorted(rows) == ["act_unified_d256_long", "act_unified_d256_long@last"]
    assert all(not run.curves["insertion"] for run in rows["act_unified_d256_long@last"].runs["insertion"])
    table = study_tables.study_table(rows, ["insertion", "transfer_cube"])
    line = next(x for x in table.splitlines() if x.startswith("| act_unified_d256_long@last"))
    assert "| 0 (12000) |" in line and "**0.00** (0.00; 100 ep)" in line and "| - |" in line  # TE only, 1 seed
    study_figures.curves_figure(rows, ["insertion", "transfer_cube"])  # the @last row draws nothing, and does not fail


def test_a_seed_that_selected_its_final_step_counts_in_the_last_row(tmp_path):
    """No last/ for a seed whose selection picked the final step: its selected evaluation joins <row>@last."""
    for seed in (0, 1):
        _run(tmp_path, "mae_act_ukh_d256_long", seed, {"insertion": 0.4, "transfer_cube": 1.0},
             {"insertion": [0.2, 0.4], "transfer_cube": [1.0, 1.0]})  # fmt: skip
    last = tmp_path / "mae_act_ukh_d256_long" / "seed0" / "last"
    last.mkdir()
    summary = {t: {"te": _mode(v)} for t, v in {"insertion": 0.2, "transfer_cube": 1.0}.items()}
    (last / "eval.json").write_text(json.dumps({"summary": summary, "checkpoint_step": 1000}))  # seed 1 selected 1000
    rows = load_study(tmp_path)
    runs = rows["mae_act_ukh_d256_long@last"].runs["insertion"]
    assert [(r.seed, r.step) for r in runs] == [(0, 1000), (1, 1000)]
    assert set(runs[1].summary["insertion"]) == {"te"} and not runs[1].curves["insertion"]
    line = next(x for x in study_tables.study_table(rows, ["insertion", "transfer_cube"]).splitlines()
                if x.startswith("| mae_act_ukh_d256_long@last"))  # fmt: skip
    assert "**0.30 ± 0.10** (0.20, 0.40" in line  # mean of 0.2 (seed 0's last) and 0.4 (seed 1's selected = last)


def test_a_separate_half_that_selected_its_final_step_fills_the_last_row(tmp_path):
    """Separate row: insertion selected step 500 (last/ evaluated at 1000), cube selected its final step 1000 (no
    last/): the @last row holds both tasks, the cube's from its selected evaluation (final = train.steps)."""
    _run(tmp_path, "act_separate_insertion_d256_long", 0, {"insertion": 0.46}, {"insertion": [0.4, 0.1]})
    _run(tmp_path, "act_separate_transfer_cube_d256_long", 1, {"transfer_cube": 1.0}, {"transfer_cube": [1.0]})
    cube = tmp_path / "act_separate_transfer_cube_d256_long" / "seed1" / "eval.json"
    report = json.loads(cube.read_text()) | {"recipe": {"train": {"steps": 1000}, "data": {"tasks": ["transfer_cube"]}}}
    cube.write_text(json.dumps(report))  # _run gives seed 1 checkpoint_step 1000: its final step
    last = tmp_path / "act_separate_insertion_d256_long" / "seed0" / "last"
    last.mkdir()
    summary = {"insertion": {"te": _mode(0.35)}}
    (last / "eval.json").write_text(json.dumps({"summary": summary, "checkpoint_step": 1000}))
    rows = load_study(tmp_path)
    assert sorted(rows["act_separate_d256_long@last"].runs) == ["insertion", "transfer_cube"]
    line = next(x for x in study_tables.study_table(rows, ["insertion", "transfer_cube"]).splitlines()
                if x.startswith("| act_separate_d256_long@last"))  # fmt: skip
    assert "**0.35** (0.35; 100 ep)" in line and "**1.00** (1.00; 100 ep)" in line


def test_bootstrap_difference_covers_both_levels_of_uncertainty():
    # One run per row, 100 episodes at 0.5: only the episodes vary; the binomial sd of the difference is
    # sqrt(2 * 0.25 / 100) = 0.071, so the 95% interval is about +-0.14.
    same = difference(([0.5], [100]), ([0.5], [100]))
    assert same.estimate == 0.0 and -0.16 < same.low < -0.12 and 0.12 < same.high < 0.16
    assert abs(same.p_b_better - same.p_b_worse) < 0.02
    assert difference(([0.5], [100]), ([0.5], [100])) == same  # deterministic in its seed
    # Training runs that disagree widen it even with many episodes each: the run level is resampled too.
    spread = difference(([0.2, 0.8], [10000, 10000]), ([0.5, 0.5], [10000, 10000]))
    assert spread.low < -0.25 and spread.high > 0.25
    clear = difference(([0.1, 0.12, 0.08], [100] * 3), ([0.6, 0.55, 0.65], [100] * 3))
    assert abs(clear.estimate - 0.5) < 1e-9 and clear.low > 0.35 and clear.p_b_better == 1.0
    tie = difference(([1.0], [100]), ([1.0, 1.0], [100, 100]))
    assert (tie.low, tie.high, tie.p_b_better, tie.p_b_worse) == (0.0, 0.0, 0.0, 0.0)


def test_mean_over_tasks_keeps_what_one_multi_task_seed_does_across_its_tasks():
    # Two seeds of one multi-task policy that swap which task they keep (0.9 / 0.1, then 0.1 / 0.9): every seed's
    # mean over the tasks is 0.5, so resampled jointly the runs' means never move from 0.5 but by episodes.
    swap = ([([0.9, 0.1], [10000] * 2), ([0.1, 0.9], [10000] * 2)], True)
    flat = ([([0.5, 0.5], [10000] * 2), ([0.5, 0.5], [10000] * 2)], True)
    joint = mean_difference(flat, swap)
    assert abs(joint.estimate) < 1e-9 and joint.high - joint.low < 0.03
    # The same rates read as independent runs per task (a merged separate row) spread over seeds.
    apart = mean_difference(flat, (swap[0], False))
    assert apart.low < -0.15 and apart.high > 0.15 and mean_difference(flat, swap) == joint
    with pytest.raises(ValueError, match="same runs for every task"):
        mean_difference(flat, ([([0.5], [100]), ([0.5, 0.5], [100, 100])], True))
    with pytest.raises(ValueError, match="different task counts"):
        mean_difference(flat, ([([0.5], [100])], True))


def test_study_compare_adds_the_mean_over_tasks_of_a_multi_task_row(tmp_path):
    for seed, (ins, cube) in enumerate([(0.6, 0.2), (0.2, 0.6)]):  # each seed keeps one task
        _run(tmp_path, "mae_act_ukh_d256", seed, {"insertion": ins, "transfer_cube": cube}, {})
        _run(tmp_path, "act_separate_insertion_d256", seed, {"insertion": 0.5}, {})
        _run(tmp_path, "act_separate_transfer_cube_d256", seed, {"transfer_cube": 0.9}, {})
    rows = load_study(tmp_path)
    text = study_tables.comparison_table(
        rows, [("act_separate_d256", "mae_act_ukh_d256")], ["insertion", "transfer_cube"]
    )
    te = next(x for x in text.splitlines() if "mean over the 2 tasks" in x and "w/ TE" in x)
    assert "| 0.70 | 0.40 | -0.30 |" in te and te.endswith("| 0.000 / 1.000 |")
    assert sum("mean over the 2 tasks" in x for x in text.splitlines()) == 2  # w/ and w/o TE


def test_study_compare_tabulates_row_differences_names_unknown_rows_and_lists_pending_ones(tmp_path):
    for seed, ins in enumerate([0.2, 0.3, 0.25]):
        _run(tmp_path, "act_unified_d256", seed, {"insertion": ins}, {"insertion": [ins]})
        _run(tmp_path, "mae_act_ukh_d256", seed, {"insertion": ins + 0.4}, {"insertion": [ins]})
    study.main([str(tmp_path), "--out", str(tmp_path / "fig"), "--compare", "act_unified_d256", "mae_act_ukh_d256"])
    text = (tmp_path / "fig" / "study.md").read_text()
    line = next(
        x for x in text.splitlines() if x.startswith("| act_unified_d256 | mae_act_ukh_d256 | Peg Insertion | w/ TE")
    )
    assert "| 0.25 (3 seeds) | 0.65 (3 seeds) | +0.40 |" in line and line.endswith("| 1.000 / 0.000 |")
    with pytest.raises(SystemExit, match=r"--compare names no row .*: act_unified; the rows are act_unified_d256"):
        study.main([str(tmp_path), "--compare", "act_unified", "mae_act_ukh_d256"])
    study.main([str(tmp_path), "--out", str(tmp_path / "fig"), "--pending", "--compare", "act_unified_d256",
                "mae_act_ukh_d256", "--compare", "mae_act_ukh_d256", "mae_act_ukh_d256_queued"])  # fmt: skip
    text = (tmp_path / "fig" / "study.md").read_text()
    assert "| act_unified_d256 | mae_act_ukh_d256 | Peg Insertion | w/ TE" in text
    assert "## Pending comparisons" in text and "- mae_act_ukh_d256 vs mae_act_ukh_d256_queued" in text


def _episodes(folder: Path, row: str, seed: int, task: str, counts: list[int]) -> None:
    rows = "".join(f"{500 * (i + 1)},{n}\n" for i, n in enumerate(counts))
    (folder / row / f"seed{seed}" / "metrics" / "eval" / f"episodes_{task}.csv").write_text(rows)


def test_curve_swing_against_the_independent_sampling_floor():
    swing, floor, drop = study_tables.curve_swing([(500, 0.2), (1000, 0.6), (1500, 0.4)], {500: 10, 1000: 10, 1500: 10})
    assert swing == pytest.approx(0.3)  # (0.4 + 0.2) / 2
    assert floor == pytest.approx((2 / 3.141592653589793) ** 0.5 * (2 * 0.4 * 0.6 / 10) ** 0.5)  # p = mean 0.4
    assert drop == pytest.approx(0.2)  # peak 0.6, last 0.4
    assert study_tables.curve_swing([(1, 1.0), (2, 1.0)], {1: 10, 2: 10}) == (0.0, 0.0, 0.0)  # a flat, saturated curve


def test_swing_table_over_seeds_needs_the_episode_counts(tmp_path):
    for seed, curve in enumerate([[0.0, 0.4, 0.0], [0.2, 0.2, 0.2]]):
        _run(tmp_path, "act_unified_d256_unstable", seed, {"insertion": 0.1}, {"insertion": curve})
        _episodes(tmp_path, "act_unified_d256_unstable", seed, "insertion", [10, 10, 10])
    _run(tmp_path, "act_unified_d256", 0, {"insertion": 0.1}, {"insertion": [0.0, 0.4]})  # no counts: no row
    rows = load_study(tmp_path)
    table = study_tables.swing_table(rows, ["insertion"])
    lines = [line for line in table.splitlines() if line.startswith("| act_unified")]
    assert len(lines) == 1  # the run without episode counts has no floor to show
    assert lines[0].startswith("| act_unified_d256_unstable | Peg Insertion | 2 seeds | 0.20 ± 0.20 |")
    assert lines[0].endswith("| 0.20 ± 0.20 |")  # peak - last: 0.4 for seed 0, 0 for seed 1
    study.main([str(tmp_path), "--out", str(tmp_path / "fig")])
    assert "## Selection-curve swings" in (tmp_path / "fig" / "study.md").read_text()


def test_a_seed_joined_into_the_last_row_is_one_run_for_all_its_tasks(tmp_path):
    """The confusion mean over @last seeds counts a seed that selected its final step once, not once per task."""
    tasks = ["insertion", "transfer_cube"]
    for seed, (ins, step) in enumerate([(0.4, 1000), (0.2, 500)]):
        _run(tmp_path, "mae_act_u_d256_long", seed, {"insertion": ins, "transfer_cube": 1.0},
             {"insertion": [0.2, ins], "transfer_cube": [1.0, 1.0]})  # fmt: skip
        path = tmp_path / "mae_act_u_d256_long" / f"seed{seed}" / "eval.json"
        share = [[1.0, 0.0], [0.0, 1.0]] if seed == 0 else [[0.5, 0.5], [0.0, 1.0]]
        confusion = {"unit": "control steps", "believed": tasks, "te": {"true": tasks, "share": share}}
        path.write_text(json.dumps(json.loads(path.read_text()) | {"checkpoint_step": step, "confusion": confusion}))
    last = tmp_path / "mae_act_u_d256_long" / "seed1" / "last"  # seed 1 selected 500; its last.pt is step 1000
    last.mkdir()
    summary = {t: {"te": _mode(v)} for t, v in {"insertion": 0.0, "transfer_cube": 1.0}.items()}
    confusion = {"unit": "control steps", "believed": tasks, "te": {"true": tasks, "share": [[0.0, 1.0], [0.0, 1.0]]}}
    (last / "eval.json").write_text(json.dumps({"summary": summary, "checkpoint_step": 1000, "confusion": confusion}))
    rows = load_study(tmp_path)
    runs = rows["mae_act_u_d256_long@last"].runs
    assert runs["insertion"][0] is runs["transfer_cube"][0]  # seed 0 joined once, shared by both tasks
    block = study_tables.confusion_tables(rows).split("mae_act_u_d256_long@last (")[1]  # the @last row's block
    assert block.startswith("w/ TE, mean over 2 training seed(s)")
    assert "| Peg Insertion | **0.50** | 0.50 |" in block  # (1.0 + 0.0) / 2, seed 0 not counted twice


def test_tradeoff_ratio_and_its_permutation_p_values():
    # Two seeds that swap every task (1/0, then 0/1): each seed's mean over tasks is the same, R = 0. Under the
    # null a row's six signed differences sum to 0 in C(6,3)/2^6 = 20/64 of the sign draws, so for four such rows
    # P(R' <= 0) = (20/64)^4 ~ 0.0095.
    swap = np.array([[1.0, 0.0] * 3, [0.0, 1.0] * 3])
    result = tradeoff([swap] * 4)
    assert result.ratio == 0.0 and abs(result.p_below - (20 / 64) ** 4) < 0.004 and result.p_above == 1.0
    # A seed better at every task by the same amount: R = the number of tasks; only the two all-equal sign draws
    # of 64 reach it.
    together = np.array([[0.2] * 6, [0.8] * 6])
    result = tradeoff([together])
    assert abs(result.ratio - 6.0) < 1e-9 and abs(result.p_above - 2 / 64) < 0.006 and result.p_below == 1.0
    assert tradeoff([together]) == result  # deterministic in its seed
    # Independent tasks: R near 1 and neither tail small.
    rng = np.random.default_rng(7)
    independent = tradeoff([rng.binomial(100, 0.4, size=(3, 6)) / 100 for _ in range(40)])
    assert 0.7 < independent.ratio < 1.3 and min(independent.p_below, independent.p_above) > 0.05
    assert tradeoff([np.full((2, 6), 0.5)]) is None  # no row moves between seeds: R undefined
    with pytest.raises(ValueError, match=">= 2 seeds"):
        tradeoff([np.zeros((1, 6))])


def test_tradeoff_table_tests_multi_task_rows_against_the_separate_control(tmp_path):
    tasks = ["insertion", "transfer_cube", "stack_cube"]
    for seed, values in enumerate([(0.8, 0.1, 0.6), (0.1, 0.8, 0.6)]):  # the seeds swap two tasks
        _run(tmp_path, "mae_act_ukh_six", seed, dict(zip(tasks, values, strict=True)), {})
        for task, value in zip(tasks, (0.5, 0.5 + 0.2 * seed, 0.2 * seed), strict=True):
            _run(tmp_path, f"act_separate_{task}_six", seed, {task: value}, {})
            report = tmp_path / f"act_separate_{task}_six" / f"seed{seed}" / "eval.json"
            report.write_text(json.dumps(json.loads(report.read_text()) | {"recipe": {"data": {"tasks": [task]}}}))
    _run(tmp_path, "mae_act_u_six", 0, dict.fromkeys(tasks, 0.2), {})  # one seed: nothing to test
    for seed, values in enumerate([(0.7, 0.2, 0.5), (0.3, 0.6, 0.4)]):  # the same runs' last.pt: not pooled again
        last = tmp_path / "mae_act_ukh_six" / f"seed{seed}" / "last"
        last.mkdir()
        summary = {t: {"te": _mode(v)} for t, v in zip(tasks, values, strict=True)}
        (last / "eval.json").write_text(json.dumps({"summary": summary, "checkpoint_step": 3000}))
    rows = load_study(tmp_path)
    success, joint = study_tables.seed_by_task(rows["mae_act_ukh_six"], tasks, "te")
    assert joint and success.tolist() == [[0.8, 0.1, 0.6], [0.1, 0.8, 0.6]]
    assert not study_tables.seed_by_task(rows["act_separate_six"], tasks, "te")[1]
    assert study_tables.seed_by_task(rows["mae_act_u_six"], tasks, "te") is None
    lines = study_tables.tradeoff_table(rows, tasks).splitlines()
    multi = next(line for line in lines if line.startswith("| mae_act_ukh_six | w/ TE |"))
    assert "| one per seed | 0.000 | 0.165 | 0.00 |" in multi  # sqrt((0.35^2 * 2 * 2) / 2) / 3 = 0.165
    control = next(line for line in lines if line.startswith("| act_separate_six | w/ TE |"))
    assert "(the control)" in control and "| 2.00 |" in control  # both varying tasks rise with the seed
    assert any(line.startswith("| mae_act_ukh_six@last | w/ TE |") for line in lines)
    assert not any("pooled" in line for line in lines)  # one multi-task row's runs (and their @last): no pool
    study.main([str(tmp_path), "--out", str(tmp_path / "fig")])
    assert "## Do a row's tasks trade off" in (tmp_path / "fig" / "study.md").read_text()
