"""A study's tables over training seeds (Markdown): success and reward-stage shares per task and mode (mean ±
std, each seed's value, episodes per cell), prototype accuracy and confusion, the declared row differences with
the two-level bootstrap's interval, how much the selection curves swing, and whether a row's tasks trade off
between its seeds (a permutation test)."""

from __future__ import annotations

import itertools
import math
import statistics

import numpy as np

from maeact.analysis.bootstrap import Difference, Tasks, difference, mean_difference
from maeact.analysis.intervals import wilson_text
from maeact.analysis.runs import MODES, Row, Run, is_variant
from maeact.analysis.tables import markdown_table
from maeact.analysis.task_style import task_label
from maeact.analysis.tradeoff import tradeoff
from maeact.envs.tasks import TASKS


def seeds_text(n: int) -> str:
    """ "1 seed", "3 seeds"."""
    return f"{n} seed" + "s" * (n != 1)


def _stat(values: list[float]) -> str:
    if not values:
        return "-"
    mean = statistics.fmean(values)
    if len(values) == 1:  # one training seed has no spread to show (a screen)
        return f"{mean:.2f}"
    return f"{mean:.2f} ± {statistics.pstdev(values):.2f}"


def _task_mode_columns(tasks: list[str]) -> list[str]:
    return [f"{task_label(t)} {MODES[m]}" for t in tasks for m in MODES]


def cell_values(runs: list[Run], task: str, mode: str, key: str = "success") -> list[float]:
    """Each run's mean of ``key`` (runs without the mode or the metric, e.g. no prototype accuracy, skipped)."""
    return [r.summary[task][mode][key]["mean"] for r in runs if key in r.summary[task].get(mode, {})]


def study_table(rows: dict[str, Row], tasks: list[str]) -> str:
    """Success per task and mode: mean ± std over training seeds (per-seed values and episodes below)."""
    lines = []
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
        lines.append([name, seeds, *cells])
    return markdown_table(["row", "seeds (selected step)", *_task_mode_columns(tasks)], lines)


def task_mean_table(rows: dict[str, Row], tasks: list[str]) -> str:
    """Each row's success averaged over the tasks, per mode: for a multi-task row each training seed's mean over
    the tasks, then mean ± std over seeds (with each seed's value); for a row of one-task runs (the separate
    baseline) the mean of its tasks' means, which no single run has. Rows missing a task are left out."""
    if len(tasks) < 2:
        return ""
    lines = []
    for name, row in rows.items():
        if any(not row.runs.get(t) for t in tasks):
            continue
        cells, seeds = [], ""
        for mode in MODES:
            found = seed_by_task(row, tasks, mode)
            if found is not None and found[1]:
                per_seed = [float(v) for v in found[0].mean(axis=1)]
                seeds = seeds or seeds_text(len(per_seed))
                cells.append(f"**{_stat(per_seed)}** ({', '.join(f'{v:.2f}' for v in per_seed)})")
                continue
            means = [cell_values(row.runs[t], t, mode) for t in tasks]
            if all(means) and len({id(r) for t in tasks for r in row.runs[t]}) > len(row.runs[tasks[0]]):
                cells.append(f"**{statistics.fmean(statistics.fmean(v) for v in means):.2f}** (of the tasks' means)")
                seeds = seeds or "one run per task and seed"
            elif all(means) and all(len(v) == 1 for v in means):  # one multi-task seed (a screen)
                cells.append(f"**{statistics.fmean(v[0] for v in means):.2f}**")
                seeds = seeds or seeds_text(1)
            else:
                cells.append("-")
        lines.append([name, seeds, *cells])
    header = ["row", "seeds", *(f"mean over the {len(tasks)} tasks {MODES[m]}" for m in MODES)]
    return markdown_table(header, lines) if lines else ""


def _stages(task: str) -> range:
    """The task's reward stages 1..top (the registry's ``max_reward``; 4 for a task it does not know)."""
    spec = TASKS.get(task)
    return range(1, (spec.max_reward if spec is not None else 4) + 1)


def stage_table(rows: dict[str, Row], tasks: list[str], mode: str = "te") -> str:
    """Reward-stage shares (reached stage >= k), mean over training seeds."""
    lines = []
    for name, row in rows.items():
        cells = [name]
        for t in tasks:
            runs = row.runs.get(t, [])
            for k in _stages(t):
                values = cell_values(runs, t, mode, f"stage_{k}")
                cells.append(f"{statistics.fmean(values):.2f}" if values else "-")
        lines.append(cells)
    return markdown_table(["row", *(f"{task_label(t)} stage {k}" for t in tasks for k in _stages(t))], lines)


def accuracy_table(rows: dict[str, Row], tasks: list[str]) -> str:
    """Prototype accuracy per task and mode (share of control steps the prototype believed the true task), mean ±
    std over training seeds; only rows with a task prototype (empty string if none has one)."""
    lines = []
    for name, row in rows.items():
        cells = [_stat(cell_values(row.runs.get(t, []), t, m, "task_accuracy")) for t in tasks for m in MODES]
        if any(c != "-" for c in cells):
            lines.append([name, *cells])
    return markdown_table(["row", *_task_mode_columns(tasks)], lines) if lines else ""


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
        title = (
            f"{name} ({MODES[mode]}, mean over {len(same)} training seed(s)"
            + (f"; {len(runs) - len(same)} with another task layout left out" if len(same) < len(runs) else "")
            + "): rows the true task, columns the believed task"
        )
        lines = []
        for i, task in enumerate(true):
            cells = [task_label(task)]
            for j, other in enumerate(believed):
                values = [
                    r.confusion[mode]["share"][i][j] for r in same if r.confusion[mode]["share"][i][j] is not None
                ]
                text = f"{statistics.fmean(values):.2f}" if values else "-"
                cells.append(f"**{text}**" if other == task else text)
            lines.append(cells)
        blocks.append(f"{title}\n\n" + markdown_table(["true / believed", *map(task_label, believed)], lines))
    return "\n\n".join(blocks)


def _rates_and_episodes(runs: list[Run], task: str, mode: str) -> tuple[list[float], list[int]]:
    """Each run's success rate (:func:`cell_values`) and its episode count, for the runs that have the mode."""
    return cell_values(runs, task, mode), [r.summary[task][mode]["episodes"] for r in runs if mode in r.summary[task]]


def comparison_table(rows: dict[str, Row], pairs: list[tuple[str, str]], tasks: list[str]) -> str:
    """For each pair (a, b): b - a of the mean success per task and mode both rows have, with the two-level
    bootstrap's 95% interval over training seeds and episodes (``maeact.analysis.bootstrap``), P(b > a) and P(b < a)."""
    lines = []
    for a, b in pairs:
        for t in tasks:
            for m in MODES:
                sides = [_rates_and_episodes(rows[name].runs.get(t, []), t, m) for name in (a, b)]
                if not sides[0][0] or not sides[1][0]:
                    continue
                d = difference(*sides)
                means = [f"{statistics.fmean(r):.2f} ({seeds_text(len(r))})" for r, _ in sides]
                lines.append(_difference_line(a, b, task_label(t), MODES[m], means, d))
        for m in MODES:
            sides = [_task_mean_side(rows[name], tasks, m) for name in (a, b)]
            if sides[0] is None or sides[1] is None:
                continue
            d = mean_difference(*sides)
            means = [f"{statistics.fmean(statistics.fmean(r) for r, _ in side[0]):.2f}" for side in sides]
            lines.append(_difference_line(a, b, f"**mean over the {len(tasks)} tasks**", MODES[m], means, d))
    header = ["a", "b", "task", "mode", "a", "b", "b - a", "95% interval", "P(b > a) / P(b < a)"]
    return markdown_table(header, lines)


def _difference_line(a: str, b: str, task: str, mode: str, means: list[str], d: Difference) -> list[str]:
    return [a, b, task, mode, means[0], means[1], f"{d.estimate:+.2f}", f"[{d.low:+.2f}, {d.high:+.2f}]",
            f"{d.p_b_better:.3f} / {d.p_b_worse:.3f}"]  # fmt: skip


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
    lines = []
    for name, row in rows.items():
        for task in tasks:
            runs = [r for r in row.runs.get(task, []) if len(r.curves.get(task, [])) > 1]
            runs = [r for r in runs if all(s in r.curve_episodes.get(task, {}) for s, _ in r.curves[task])]
            if not runs:
                continue
            stats = [curve_swing(r.curves[task], r.curve_episodes[task]) for r in runs]
            swing, floor, drop = (_stat([s[k] for s in stats]) for k in range(3))
            lines.append([name, task_label(task), seeds_text(len(runs)), swing, floor, drop])
    header = ["row", "task", "seeds", "mean abs change between points", "independent-sampling floor", "peak - last"]
    return markdown_table(header, lines) if lines else ""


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
    moves between seeds against what independent tasks would give, and the permutation test of
    ``maeact.analysis.tradeoff``."""
    lines: list[list[str]] = []

    def line(name: str, mode: str, arrays: list[np.ndarray], runs: str) -> None:
        result = tradeoff(arrays)
        if result is None:
            return
        n = sum(len(a) for a in arrays)
        lines.append([name, MODES[mode], str(n) if len(arrays) == 1 else f"{n} in {len(arrays)} rows", runs,
                      f"{result.std_of_mean:.3f}", f"{result.std_if_independent:.3f}", f"{result.ratio:.2f}",
                      f"{result.p_below:.3f} / {result.p_above:.3f}"])  # fmt: skip

    for mode in MODES:
        joint_rows = []
        for name, row in rows.items():
            found = seed_by_task(row, tasks, mode)
            if found is None:
                continue
            success, joint = found
            line(name, mode, [success], "one per seed" if joint else "one per task and seed (the control)")
            joint_rows += [success] if joint and not is_variant(name) else []  # @last, @oracle: the same runs again
        if len(joint_rows) > 1:
            line("**every multi-task row, pooled** (not `@last` / `@oracle`)", mode, joint_rows, "one per seed")
    header = ["row", "mode", "seeds", "runs", "std of the mean over tasks between seeds",
              "if the tasks were independent", "R", "P(R' <= R) / P(R' >= R)"]  # fmt: skip
    return markdown_table(header, lines) if lines else ""


def wilson_table(rows: dict[str, Row], tasks: list[str]) -> str:
    """Every run's success per task and mode with its Wilson 95% interval over its own episodes."""
    lines = []
    for name, row in rows.items():
        seeds = sorted({r.seed for runs in row.runs.values() for r in runs})
        for seed in seeds:
            cells = []
            for t in tasks:
                run = next((r for r in row.runs.get(t, []) if r.seed == seed), None)
                for m in MODES:
                    stat = run.summary[t].get(m) if run is not None else None
                    cells.append(wilson_text(stat["success"]["mean"], int(stat["episodes"])) if stat else "-")
            lines.append([name, str(seed), *cells])
    return markdown_table(["row", "seed", *_task_mode_columns(tasks)], lines)


def study_markdown(rows: dict[str, Row], tasks: list[str], pairs: list[tuple[str, str]],
                   pending: list[tuple[str, str]] = ()) -> str:  # fmt: skip
    """Every table of a study, as sections of one Markdown document (``results.md``)."""
    sections = [
        "## Success rate (mean ± std over training seeds; per-seed values; episodes per seed)",
        study_table(rows, tasks),
    ]
    means = task_mean_table(rows, tasks)
    if means:
        sections += ["## Success averaged over the tasks (mean ± std over training seeds; each seed's value)", means]
    sections += [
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
            "seeds per task, maeact.analysis.tradeoff; a merged separate row, trained per task, is the control)",
            tradeoffs,
        ]
    if pairs:
        sections += [
            "## Differences between rows (b - a; 95% interval of a two-level bootstrap over training seeds and "
            "episodes, narrower than the truth with 2-3 seeds: maeact.analysis.bootstrap)",
            comparison_table(rows, pairs, tasks),
        ]
    if pending:
        sections += [
            "## Pending comparisons (a row without results yet)",
            "\n".join(f"- {a} vs {b}" for a, b in pending),
        ]
    sections += ["## Each run with its Wilson 95% interval (over its own episodes)", wilson_table(rows, tasks)]
    return "\n\n".join(sections)
