"""A multi-seed study: tables and figures over training seeds (results/cpu-study-2 layout).

Input: a study folder holding ``<row>/seed<k>/`` per training run, each with the ``eval.json`` of its selected
checkpoint (``maeact eval``) and ``metrics/`` (the run's CSV curves, incl. the selection rollouts
``eval/success_<task>.csv``). A one-task run whose row is named after its task (``act_separate_<task>[_suffix]``)
is that task's part of the separate baseline: the runs of every task are merged into one ``act_separate[_suffix]``
row, as in the paper. Tasks come from the reports (any number, in the task registry's order, labelled by it).

Outputs (into ``--out``): ``study.md`` (success and reward-stage shares per task and mode, mean ± std over
training seeds, with each seed's value and episode count), ``curves.png`` (selection-rollout success vs step,
mean over seeds with a min-max band, separate vs unified side by side per task, one line of panels per
schedule length) and ``success.png`` (bars with
the std over training seeds as error bars); study.md also tabulates how much each selection curve swings
between points, against an independent-sampling floor. ``--compare A B`` adds the difference of two rows per task
and mode with a bootstrap interval over training seeds and episodes; with ``--pending`` a pair naming a row that has
no results yet (a plan still running) is listed as pending instead of being an error.

    python viz/study.py results/cpu-study-2 --out results/cpu-study-2/figures
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import re
import statistics
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

from maeact.envs.tasks import TASKS

try:  # imported as the package viz (tests) or run as a script (viz/ on sys.path)
    from viz.bootstrap import Difference, Tasks, difference, mean_difference
    from viz.metrics import read_curve
    from viz.task_style import registry_order, task_label
    from viz.tradeoff import tradeoff
except ImportError:  # pragma: no cover - the script case
    from bootstrap import Difference, Tasks, difference, mean_difference  # type: ignore[no-redef]
    from metrics import read_curve  # type: ignore[no-redef]
    from task_style import registry_order, task_label  # type: ignore[no-redef]
    from tradeoff import tradeoff  # type: ignore[no-redef]

MODES = {"te": "w/ TE", "no_te": "w/o TE"}
PANELS_PER_LINE = 3
"""Figures draw one panel per task, this many side by side."""


@dataclass
class Run:
    """One training run (row x seed): its reported evaluation and its selection curves."""

    seed: int
    summary: dict  # task -> mode -> summary of eval.json
    curves: dict[str, list[tuple[int, float]]]  # task -> [(step, success)]
    step: int | None = None
    """Step of the evaluated (selected) checkpoint."""
    confusion: dict | None = None
    """The eval.json's prototype confusion matrix (policies with a task prototype)."""
    final_step: int | None = None
    """The run's last training step (its recipe's ``train.steps``; None in a report without the recipe)."""
    curve_episodes: dict[str, dict[int, float]] = field(default_factory=dict)
    """task -> {step: episodes behind that selection point} (``eval/episodes_<task>.csv``)."""
    path: Path | None = None
    """The run's folder (``<row>/seed<k>``: its metrics and eval.json)."""
    trained: list[str] = field(default_factory=list)
    """The tasks it was trained on, in its recipe's order (the ``<i>`` of its ``l1_task<i>`` curves)."""


@dataclass
class Row:
    name: str
    runs: dict[str, list[Run]] = field(default_factory=dict)
    """task -> runs (a merged separate row has different runs per task)."""


def trained_tasks(report: dict) -> list[str]:
    """The tasks a run was trained on: its recipe's ``data.tasks``, else the ones it was evaluated on."""
    return (report.get("recipe") or {}).get("data", {}).get("tasks") or list(report["summary"])


def _row_and_task(name: str, report: dict) -> tuple[str, list[str]]:
    """The row a run belongs to and the tasks it reports for it.

    A run trained on one task (its recipe's ``data.tasks``; else the one task it was evaluated on) whose name
    holds that task (``act_separate_stack_cube_six``) is that task's part of the row named without it
    (``act_separate_six``); any other run is its own row, for every task it was evaluated on.
    """
    evaluated = list(report["summary"])
    trained = trained_tasks(report)
    if len(trained) == 1 and trained[0] in evaluated:
        row = re.sub(rf"_{re.escape(trained[0])}(?=_|$)", "", name, count=1)
        if row != name:
            return row, [trained[0]]
    return name, evaluated


def load_study(folder: Path) -> dict[str, Row]:
    """Every ``<row>/seed<k>/eval.json`` (the selected checkpoint), and every ``<row>/seed<k>/last/eval.json``
    (the run's last.pt, `scripts/study_row.sh` with ALSO_LAST=1) as the row ``<row>@last`` (no curves: they
    are the selected row's)."""
    rows: dict[str, Row] = {}
    reports = sorted(folder.glob("*/seed*/eval.json")) + sorted(folder.glob("*/seed*/last/eval.json"))
    for report_path in reports:
        last = report_path.parent.name == "last"
        run_dir = report_path.parent.parent if last else report_path.parent
        report = json.loads(report_path.read_text())
        row_name, own = _row_and_task(run_dir.parent.name, report)
        row_name += "@last" if last else ""
        seed = int(run_dir.name.removeprefix("seed"))
        curves, episodes = {}, {}
        for task in own:
            path = run_dir / "metrics" / "eval" / f"success_{task}.csv"
            curves[task] = read_curve(path) if not last else []
            counts = run_dir / "metrics" / "eval" / f"episodes_{task}.csv"
            episodes[task] = dict(read_curve(counts)) if not last else {}
        summary = {t: report["summary"][t] for t in own}
        final = ((report.get("recipe") or {}).get("train") or {}).get("steps")
        run = Run(seed, summary, curves, report.get("checkpoint_step"), report.get("confusion"), final, episodes,
                  run_dir, trained_tasks(report))  # fmt: skip
        row = rows.setdefault(row_name, Row(row_name))
        for task in own:
            row.runs.setdefault(task, []).append(run)
    _selected_at_the_end_is_last(rows)
    return rows


def _selected_at_the_end_is_last(rows: dict[str, Row]) -> None:
    """A seed whose selection picked the final step has no ``last/`` evaluation (study_row.sh skips it): its
    selected evaluation IS its last one, so it joins ``<row>@last`` (TE, as the other last evaluations), and the
    @last row averages over every seed of the row, not only those that selected earlier. This holds for every
    task of the row, also one whose runs all selected their final step (the cube half of a separate row), so a
    run's final step is its recipe's ``train.steps``, else the step of the row's last evaluations."""
    for name, last_row in [(n, r) for n, r in rows.items() if n.endswith("@last")]:
        selected = rows.get(name.removesuffix("@last"))
        if selected is None:
            continue
        last_steps = [r.step for runs in last_row.runs.values() for r in runs if r.step is not None]
        fallback = max(last_steps, default=None)
        joined: dict[int, Run] = {}  # one @last run per training run, shared by its tasks (as loaded runs are)
        for task, runs in selected.runs.items():
            last_runs = last_row.runs.get(task, [])
            seeds = {r.seed for r in last_runs}
            for run in runs:
                final = run.final_step or fallback
                if final is not None and run.step == final and run.seed not in seeds:
                    if id(run) not in joined:
                        te = {t: {"te": modes["te"]} for t, modes in run.summary.items() if "te" in modes}
                        joined[id(run)] = Run(run.seed, te, {t: [] for t in run.curves}, run.step, run.confusion,
                                              final, path=run.path, trained=run.trained)  # fmt: skip
                    last_runs.append(joined[id(run)])
            if last_runs:
                last_row.runs[task] = sorted(last_runs, key=lambda r: r.seed)


def _seeds(n: int) -> str:
    return f"{n} seed" + "s" * (n != 1)


def _stat(values: list[float]) -> str:
    if not values:
        return "-"
    mean = statistics.fmean(values)
    if len(values) == 1:  # one training seed has no spread to show (a screen)
        return f"{mean:.2f}"
    return f"{mean:.2f} ± {statistics.pstdev(values):.2f}"


def cell_values(runs: list[Run], task: str, mode: str, key: str = "success") -> list[float]:
    """Each run's mean of ``key`` (runs without the mode or the metric, e.g. no prototype accuracy, skipped)."""
    return [r.summary[task][mode][key]["mean"] for r in runs if key in r.summary[task].get(mode, {})]


def study_table(rows: dict[str, Row], tasks: list[str]) -> str:
    """Success per task and mode: mean ± std over training seeds (per-seed values and episodes below)."""
    head = "| row | seeds (selected step) | " + " | ".join(f"{task_label(t)} {MODES[m]}" for t in tasks for m in MODES)
    lines = [head + " |", "| --- | --- |" + " --- |" * (len(tasks) * len(MODES))]
    for name, row in rows.items():
        per_task = {t: ", ".join(f"{r.seed} ({r.step})" for r in sorted(runs, key=lambda r: r.seed))
                    for t, runs in row.runs.items()}  # fmt: skip
        if len(set(per_task.values())) == 1:
            seeds = next(iter(per_task.values()))
        else:  # a merged separate row: each task has its own runs
            seeds = "; ".join(f"{task_label(t)}: {v}" for t, v in per_task.items())
        cells = []
        for t in tasks:
            for m in MODES:
                runs = row.runs.get(t, [])
                values = cell_values(runs, t, m)
                episodes = sorted({r.summary[t][m]["episodes"] for r in runs if m in r.summary[t]})
                per_seed = ", ".join(f"{v:.2f}" for v in values)
                cells.append(f"**{_stat(values)}** ({per_seed}; {'/'.join(map(str, episodes))} ep)" if values else "-")
        lines.append(f"| {name} | {seeds} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _stages(task: str) -> range:
    """The task's reward stages 1..top (the registry's ``max_reward``; 4 for a task it does not know)."""
    spec = TASKS.get(task)
    return range(1, (spec.max_reward if spec is not None else 4) + 1)


def stage_table(rows: dict[str, Row], tasks: list[str], mode: str = "te") -> str:
    """Reward-stage shares (reached stage >= k), mean over training seeds."""
    head = "| row | " + " | ".join(f"{task_label(t)} stage {k}" for t in tasks for k in _stages(t))
    lines = [head + " |", "| --- |" + " --- |" * sum(len(_stages(t)) for t in tasks)]
    for name, row in rows.items():
        cells = []
        for t in tasks:
            runs = row.runs.get(t, [])
            for k in _stages(t):
                values = cell_values(runs, t, mode, f"stage_{k}")
                cells.append(f"{statistics.fmean(values):.2f}" if values else "-")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def accuracy_table(rows: dict[str, Row], tasks: list[str]) -> str:
    """Prototype accuracy per task and mode (share of control steps the prototype believed the true task), mean ±
    std over training seeds; only rows with a task prototype (empty string if none has one)."""
    lines = []
    for name, row in rows.items():
        cells = [_stat(cell_values(row.runs.get(t, []), t, m, "task_accuracy")) for t in tasks for m in MODES]
        if any(c != "-" for c in cells):
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    if not lines:
        return ""
    head = "| row | " + " | ".join(f"{task_label(t)} {MODES[m]}" for t in tasks for m in MODES) + " |"
    return "\n".join([head, "| --- |" + " --- |" * (len(tasks) * len(MODES)), *lines])


def confusion_tables(rows: dict[str, Row], mode: str = "te") -> str:
    """Per row with a prototype: its confusion matrix (true x believed task, share of control steps), the mean
    over its training seeds' matrices (runs with another task layout are left out and counted)."""
    blocks = []
    for name, row in rows.items():
        runs = list(
            {id(r): r for runs in row.runs.values() for r in runs if r.confusion and mode in r.confusion}.values()
        )
        if not runs:
            continue
        first = runs[0].confusion
        layout = (first["believed"], first[mode]["true"])
        same = [r for r in runs if (r.confusion["believed"], r.confusion[mode]["true"]) == layout]
        believed, true = layout
        lines = [
            f"{name} ({MODES[mode]}, mean over {len(same)} training seed(s)"
            + (f"; {len(runs) - len(same)} with another task layout left out" if len(same) < len(runs) else "")
            + "): rows the true task, columns the believed task",
            "",
            "| true / believed | " + " | ".join(task_label(t) for t in believed) + " |",
            "|" + " --- |" * (len(believed) + 1),
        ]
        for i, task in enumerate(true):
            cells = []
            for j, other in enumerate(believed):
                values = [
                    r.confusion[mode]["share"][i][j] for r in same if r.confusion[mode]["share"][i][j] is not None
                ]
                text = f"{statistics.fmean(values):.2f}" if values else "-"
                cells.append(f"**{text}**" if other == task else text)
            lines.append(f"| {task_label(task)} | " + " | ".join(cells) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def _rates_and_episodes(runs: list[Run], task: str, mode: str) -> tuple[list[float], list[int]]:
    """Each run's success rate (:func:`cell_values`) and its episode count, for the runs that have the mode."""
    return cell_values(runs, task, mode), [r.summary[task][mode]["episodes"] for r in runs if mode in r.summary[task]]


def comparison_table(rows: dict[str, Row], pairs: list[tuple[str, str]], tasks: list[str]) -> str:
    """For each pair (a, b): b - a of the mean success per task and mode both rows have, with the two-level
    bootstrap's 95% interval over training seeds and episodes (``viz/bootstrap.py``), P(b > a) and P(b < a)."""
    lines = [
        "| a | b | task | mode | a | b | b - a | 95% interval | P(b > a) / P(b < a) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for a, b in pairs:
        for t in tasks:
            for m in MODES:
                sides = [_rates_and_episodes(rows[name].runs.get(t, []), t, m) for name in (a, b)]
                if not sides[0][0] or not sides[1][0]:
                    continue
                d = difference(*sides)
                means = [f"{statistics.fmean(r):.2f} ({_seeds(len(r))})" for r, _ in sides]
                lines.append(_difference_line(a, b, task_label(t), MODES[m], means, d))
        for m in MODES:
            sides = [_task_mean_side(rows[name], tasks, m) for name in (a, b)]
            if sides[0] is None or sides[1] is None:
                continue
            d = mean_difference(*sides)
            means = [f"{statistics.fmean(statistics.fmean(r) for r, _ in side[0]):.2f}" for side in sides]
            lines.append(_difference_line(a, b, f"**mean over the {len(tasks)} tasks**", MODES[m], means, d))
    return "\n".join(lines)


def _difference_line(a: str, b: str, task: str, mode: str, means: list[str], d: Difference) -> str:
    return (
        f"| {a} | {b} | {task} | {mode} | {means[0]} | {means[1]} | {d.estimate:+.2f} "
        f"| [{d.low:+.2f}, {d.high:+.2f}] | {d.p_b_better:.3f} / {d.p_b_worse:.3f} |"
    )


def _task_mean_side(row: Row, tasks: list[str], mode: str) -> tuple[Tasks, bool] | None:
    """A row's per-task (rates, episode counts) for the mean over ``tasks`` and whether its runs are joint (the
    same multi-task runs for every task); None unless the row has the mode for every one of 2+ tasks."""
    if len(tasks) < 2 or any(not row.runs.get(t) for t in tasks):
        return None
    per_task = [_rates_and_episodes(row.runs[t], t, mode) for t in tasks]
    if any(len(rates) != len(row.runs[t]) for (rates, _), t in zip(per_task, tasks, strict=True)):
        return None  # some run lacks the mode: the mean would mix different runs per task
    joint = all([id(r) for r in row.runs[t]] == [id(r) for r in row.runs[tasks[0]]] for t in tasks)
    return per_task, joint


def curve_swing(curve: list[tuple[int, float]], episodes: dict[int, float]) -> tuple[float, float, float]:
    """(mean |change| between consecutive selection points, the independent-sampling floor, peak - last) of one curve.

    The sampling floor is the expected |X - Y| of two points measured with the curve's episode counts if the true
    rate never moved from the curve's mean p: sqrt(2/pi) * sqrt(p(1-p)/n_i + p(1-p)/n_j) (normal approximation),
    averaged over the consecutive pairs. Every point replays the same selection episodes, so two nearby
    checkpoints' outcomes are correlated and a flat curve moves LESS than this: a swing above the floor is more
    than sampling noise, one below it says nothing either way; compare a row with its twin instead.
    """
    values = [v for _, v in curve]
    p = statistics.fmean(values)
    pairs = list(itertools.pairwise(curve))
    swing = statistics.fmean(abs(b - a) for (_, a), (_, b) in pairs)
    floor = statistics.fmean(
        math.sqrt(2 / math.pi) * math.sqrt(p * (1 - p) / episodes[i] + p * (1 - p) / episodes[j])
        for (i, _), (j, _) in pairs
    )
    return swing, floor, max(values) - values[-1]


def swing_table(rows: dict[str, Row], tasks: list[str]) -> str:
    """Per row and task, over training seeds: how much the selection curve moves between points, against what its
    episode counts alone would give, and how far its last point is below its peak (the issue's "swings")."""
    lines = ["| row | task | seeds | mean abs change between points | independent-sampling floor | peak - last |",
             "| --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for name, row in rows.items():
        for task in tasks:
            runs = [r for r in row.runs.get(task, []) if len(r.curves.get(task, [])) > 1]
            runs = [r for r in runs if all(s in r.curve_episodes.get(task, {}) for s, _ in r.curves[task])]
            if not runs:
                continue
            stats = [curve_swing(r.curves[task], r.curve_episodes[task]) for r in runs]
            swing, floor, drop = (_stat([s[k] for s in stats]) for k in range(3))
            lines.append(f"| {name} | {task_label(task)} | {_seeds(len(runs))} | {swing} | {floor} | {drop} |")
    return "\n".join(lines) if len(lines) > 2 else ""


def seed_by_task(row: Row, tasks: list[str], mode: str) -> tuple[np.ndarray, bool] | None:
    """A row's success as a seeds x tasks array over the seeds every task has, and whether one run covers all
    tasks of a seed (a multi-task row) or each task has its own (a merged separate row); None below 2 such seeds
    or 2 tasks."""
    by_seed = [{r.seed: r for r in row.runs.get(t, []) if mode in r.summary[t]} for t in tasks]
    seeds = sorted(set.intersection(*(set(runs) for runs in by_seed))) if len(tasks) >= 2 else []
    if len(seeds) < 2:
        return None
    success = np.array([[runs[s].summary[t][mode]["success"]["mean"] for t, runs in zip(tasks, by_seed, strict=True)]
                        for s in seeds])  # fmt: skip
    joint = all(len({id(runs[s]) for runs in by_seed}) == 1 for s in seeds)
    return success, joint


def tradeoff_table(rows: dict[str, Row], tasks: list[str]) -> str:
    """Per row with >= 2 seeds on every task, and pooled over the multi-task rows: how far the mean over tasks
    moves between seeds against what independent tasks would give, and the permutation test of viz/tradeoff.py."""
    lines = ["| row | mode | seeds | runs | std of the mean over tasks between seeds | if the tasks were independent "
             "| R | P(R' <= R) / P(R' >= R) |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip

    def line(name: str, mode: str, arrays: list[np.ndarray], runs: str) -> None:
        result = tradeoff(arrays)
        if result is None:
            return
        n = sum(len(a) for a in arrays)
        lines.append(f"| {name} | {MODES[mode]} | {n if len(arrays) == 1 else f'{n} in {len(arrays)} rows'} "
                     f"| {runs} | {result.std_of_mean:.3f} | {result.std_if_independent:.3f} | {result.ratio:.2f} "
                     f"| {result.p_below:.3f} / {result.p_above:.3f} |")  # fmt: skip

    for mode in MODES:
        joint_rows = []
        for name, row in rows.items():
            found = seed_by_task(row, tasks, mode)
            if found is None:
                continue
            success, joint = found
            line(name, mode, [success], "one per seed" if joint else "one per task and seed (the control)")
            joint_rows += [success] if joint and not name.endswith("@last") else []  # @last: the same runs again
        if len(joint_rows) > 1:
            line("**every multi-task row, pooled** (not `@last`)", mode, joint_rows, "one per seed")
    return "\n".join(lines) if len(lines) > 2 else ""


def _panel_grid(tasks: list[str]) -> tuple[int, int]:
    """(lines, columns) of the task panels: ``PANELS_PER_LINE`` to a line."""
    cols = min(len(tasks), PANELS_PER_LINE)
    return math.ceil(len(tasks) / cols), cols


def _task_panels(parent, tasks: list[str]) -> list:
    """One panel per task in ``parent`` (a figure or subfigure), the last line's unused panels hidden."""
    lines, cols = _panel_grid(tasks)
    axes = list(parent.subplots(lines, cols, squeeze=False).flat)
    for ax in axes[len(tasks) :]:
        ax.set_visible(False)
    return axes[: len(tasks)]


def _task_axes(tasks: list[str]) -> tuple[Figure, list]:
    """One 6x4-inch panel per task (:func:`_task_panels`)."""
    lines, cols = _panel_grid(tasks)
    fig = Figure(figsize=(6 * cols, 4 * lines), layout="constrained")
    return fig, _task_panels(fig, tasks)


def schedule_groups(rows: dict[str, Row]) -> dict[int, list[str]]:
    """Row names by the last step of their selection curves, shortest schedule first: a 3000-step row and a
    12000-step row get separate lines of panels, so neither schedule's curves hide the other's."""
    groups: dict[int, list[str]] = {}
    for name, row in rows.items():
        ends = [r.curves[t][-1][0] for runs in row.runs.values() for r in runs for t in r.curves if r.curves[t]]
        if ends:  # an @last row has no curves
            groups.setdefault(max(ends), []).append(name)
    return dict(sorted(groups.items()))


def curves_figure(rows: dict[str, Row], tasks: list[str]) -> Figure:
    """Selection-rollout success vs step: one line of task panels per schedule length, the legend beside the
    line's last panel (every row of a line its own colour, the same in each panel)."""
    groups = schedule_groups(rows) or {0: []}
    lines, cols = _panel_grid(tasks)
    fig = Figure(figsize=(6 * cols, 4 * lines * len(groups)), layout="constrained")
    palette = colormaps["tab20"].colors
    for sub, (end, names) in zip(fig.subfigures(len(groups), 1, squeeze=False).flat, groups.items(), strict=True):
        axes = _task_panels(sub, tasks)
        colors = {name: palette[i % len(palette)] for i, name in enumerate(names)}
        for ax, task in zip(axes, tasks, strict=True):
            for name in names:
                runs = [r for r in rows[name].runs.get(task, []) if r.curves.get(task)]
                if not runs:
                    continue
                steps = sorted(set.intersection(*[{s for s, _ in r.curves[task]} for r in runs]))
                table = [[dict(r.curves[task])[s] for r in runs] for s in steps]
                mean = [statistics.fmean(v) for v in table]
                ax.plot(steps, mean, marker="o", markersize=3, color=colors[name],
                        label=f"{name} ({_seeds(len(runs))})")  # fmt: skip
                ax.fill_between(steps, [min(v) for v in table], [max(v) for v in table], color=colors[name],
                                alpha=0.12)  # fmt: skip
            schedule = f", rows trained {end} steps" if len(groups) > 1 else ""
            ax.set_title(f"{task_label(task)}: selection rollouts (TE){schedule}", fontsize=10)
            ax.set_xlabel("training step")
            ax.set_ylabel("success (mean over seeds, band min-max)")
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
        handles = {}  # every row of the line, also one drawn in some panels only (a per-task separate row)
        for ax in axes:
            handles.update((label, h) for h, label in zip(*ax.get_legend_handles_labels(), strict=True))
        if handles:
            axes[cols - 1].legend(handles.values(), handles.keys(), fontsize=7, loc="upper left",
                                  bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)  # fmt: skip
    return fig


def success_figure(rows: dict[str, Row], tasks: list[str]) -> Figure:
    fig, axes = _task_axes(tasks)
    names = list(rows)
    width = 0.8 / len(MODES)
    for ax, task in zip(axes, tasks, strict=True):
        for j, mode in enumerate(MODES):
            means, stds, xs = [], [], []
            for i, name in enumerate(names):
                values = cell_values(rows[name].runs.get(task, []), task, mode)
                if values:
                    xs.append(i + (j - 0.5) * width)
                    means.append(statistics.fmean(values))
                    stds.append(statistics.pstdev(values) if len(values) > 1 else 0.0)
            ax.bar(xs, means, width, yerr=stds, capsize=3, label=MODES[mode])
        ax.set_xticks(range(len(names)), names, rotation=20, ha="right", fontsize=8)
        ax.set_title(f"{task_label(task)} (error bars: std over training seeds)")
        ax.set_ylabel("success rate")
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize=8)
    return fig


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="study folder (<row>/seed<k>/eval.json)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default <folder>/figures)")
    parser.add_argument(
        "--compare", nargs=2, action="append", default=[], metavar=("A", "B"),
        help="also tabulate B - A per task and mode with a bootstrap 95%% interval (repeatable; row names as in "
        "study.md, e.g. --compare act_separate_d256_long mae_act_ukh_d256_long)",
    )  # fmt: skip
    parser.add_argument(
        "--pending", action="store_true",
        help="a --compare pair naming a row with no results yet is listed as pending instead of an error",
    )  # fmt: skip
    args = parser.parse_args(argv)
    rows = load_study(args.folder)
    if not rows:
        raise SystemExit(f"error: no <row>/seed<k>/eval.json under {args.folder}; run scripts/study_row.sh first")
    pairs = [tuple(pair) for pair in args.compare]
    unknown = sorted({name for pair in pairs for name in pair} - set(rows))
    pending = [pair for pair in pairs if set(pair) & set(unknown)] if args.pending else []
    pairs = [pair for pair in pairs if pair not in pending]
    if unknown and not args.pending:
        raise SystemExit(f"error: --compare names no row of {args.folder}: {', '.join(unknown)}; "
                         f"the rows are {', '.join(rows)}")  # fmt: skip
    tasks = registry_order(t for row in rows.values() for t in row.runs)
    out = args.out or args.folder / "figures"
    out.mkdir(parents=True, exist_ok=True)
    sections = [
        "## Success rate (mean ± std over training seeds; per-seed values; episodes per seed)",
        study_table(rows, tasks),
        "## Reward-stage shares with TE (episodes reaching stage >= k, mean over training seeds)",
        stage_table(rows, tasks),
    ]
    accuracy = accuracy_table(rows, tasks)
    if accuracy:
        sections += ["## Prototype accuracy (share of control steps, mean ± std over training seeds)", accuracy]
        sections += ["## Prototype confusion with TE (share of the true task's control steps)", confusion_tables(rows)]
    swings = swing_table(rows, tasks)
    if swings:
        sections += [
            "## Selection-curve swings (mean ± std over training seeds): the mean |change| between consecutive "
            "selection points, what independent samples of a flat curve would give (an upper bound of the noise: "
            "every point replays the same selection episodes), and how far the last point is below the peak",
            swings,
        ]
    tradeoffs = tradeoff_table(rows, tasks)
    if tradeoffs:
        sections += [
            "## Do a row's tasks trade off between its training seeds? (R < 1: a seed that keeps one task loses "
            "another; R = 1 independent tasks; R > 1 a good seed is good at everything. P: a permutation of the "
            "seeds per task, viz/tradeoff.py; a merged separate row, trained per task, is the control)",
            tradeoffs,
        ]
    if pairs:
        sections += [
            "## Differences between rows (b - a; 95% interval of a two-level bootstrap over training seeds and "
            "episodes, narrower than the truth with 2-3 seeds: viz/bootstrap.py)",
            comparison_table(rows, pairs, tasks),
        ]
    if pending:
        sections += [
            "## Pending comparisons (a row without results yet)",
            "\n".join(f"- {a} vs {b}" for a, b in pending),
        ]
    text = "\n\n".join(sections)
    (out / "study.md").write_text(text + "\n")
    curves_figure(rows, tasks).savefig(out / "curves.png", dpi=120)
    success_figure(rows, tasks).savefig(out / "success.png", dpi=120)
    print(text)
    print(f"figures: {out / 'curves.png'}, {out / 'success.png'}")


if __name__ == "__main__":
    main()
