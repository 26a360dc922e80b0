"""Is success a question of fit? Per-task validation L1 against success, between seeds and against separate.

    python -m viz.fit_vs_success studies/six-tasks [--mode te] [--control ROW] [--out fit.json]
    python -m viz.fit_vs_success studies/six-tasks --probe runs/probe/<run>   # an unevaluated run

The seeds of one multi-task recipe keep different tasks (viz/tradeoff.py). If which tasks a run keeps were a
question of fit, the seed that fits a task's held-out demonstrations better (lower validation L1 at the
evaluated checkpoint's step, ``metrics/val/l1_task<i>.csv``; the split is the same for every training seed,
``data.seed``) would succeed at it more often. Each (row, task, seed) gives one pair of deviations from the
task's mean over the row's seeds, (L1 - mean L1, success - mean success); the pairs' rank correlation is
negative if fit drives success. Its p-value permutes which L1 goes with which success within each (row, task),
so it asks about seeds, not about tasks that are easy to fit and to do.

The second question is about recipes: does a multi-task row lose, against the separate policies (the control
row, one run per task), the tasks it fits worse than they do? Each (row, task) gives a fit gap (the row's
validation L1 minus the control's, means over seeds) and a success gap. Two statistics: over the rows' mean
gaps, whether rows that fit worse lose more (rows permuted); and within rows (each row's gaps centred on its mean
over tasks), whether a row loses most where it fits worst, its p-value from permuting the tasks' success gaps
with ONE permutation for every row (exactly, over all orders), as rows share their tasks and their control. The
fit gap is taken at each run's final step (the fit its recipe reached, whichever checkpoint the selection
picked) and at the evaluated step. Last, per row and task, the ratio of its validation L1 curve to the
control's, step by step: a gap that closes as training goes on falls towards 1, one that holds stays; and the
same ratio on the training batches (``metrics/train/l1_task<i>.csv``, averaged over 250 steps), which says
whether a shared network fits even its own data worse than the per-task ones (capacity) or only held-out data.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np

from maeact.analysis.metrics import curve as read_metric
from maeact.analysis.ranks import spearman
from maeact.analysis.runs import MODES, Row, Run, is_variant, load_study
from maeact.analysis.study_tables import seed_by_task
from maeact.analysis.task_style import registry_order, task_label

PERMUTATIONS = 20000


def val_l1_at(run: Path, task_index: int, step: int | None) -> float | None:
    """The run's validation L1 of one task at the last logged step <= ``step`` (the evaluated checkpoint's;
    its last logged point when the step is unknown); None when the run never logged it."""
    curve = read_metric(run, f"val/l1_task{task_index}")
    points = [(s, v) for s, v in curve if step is None or s <= step]
    return points[-1][1] if points else None


def fit_vs_success(folder: Path, mode: str = "te", permutations: int = PERMUTATIONS, seed: int = 0,
                   rows: dict[str, Row] | None = None) -> dict:  # fmt: skip
    """Per multi-task row with >= 2 seeds: per task and seed, validation L1 and success; over all of them the
    rank correlation of their deviations from the (row, task) mean and its permutation p-value (two-sided)."""
    rows = load_study(folder) if rows is None else rows
    tasks = study_tasks(rows)
    table, groups = [], []  # groups: one (L1 deviations, success deviations) per (row, task)
    for name, row in rows.items():
        found = seed_by_task(row, tasks, mode)
        if found is None or not found[1]:
            continue  # one seed, or a merged separate row (its tasks are not one run's)
        success, _ = found
        runs = {r.seed: r for r in row.runs[tasks[0]] if mode in r.summary[tasks[0]]}
        assert len(runs) == len(success), "a multi-task row's runs are the same for every task"
        seeds = sorted(runs)
        l1 = [[val_l1_at(runs[s].path, runs[s].trained.index(task), runs[s].step) for task in tasks] for s in seeds]
        for t, task in enumerate(tasks):
            l1s, successes = [row_l1[t] for row_l1 in l1], [float(v) for v in success[:, t]]
            table.append({"row": name, "task": task, "seeds": seeds, "val_l1": l1s, "success": successes})
            if all(v is not None for v in l1s):
                groups.append((np.array(l1s) - np.mean(l1s), np.array(successes) - np.mean(successes)))
    if not groups:
        raise SystemExit(f"error: no multi-task row with >= 2 seeds and validation L1 under {folder}")
    x = np.concatenate([g[0] for g in groups])
    y = np.concatenate([g[1] for g in groups])
    rho = float(spearman(x, y))
    rng = np.random.default_rng(seed)
    shuffled = np.concatenate([g[1][np.argsort(rng.random((permutations, len(g[1]))), axis=1)] for g in groups], axis=1)
    null = spearman(np.broadcast_to(x, shuffled.shape), shuffled)
    p = (1 + int(np.sum(np.abs(null) >= abs(rho) - 1e-12))) / (1 + permutations)
    return {"mode": mode, "cells": table, "pairs": len(x), "groups": len(groups), "spearman": rho, "p_two_sided": p}


def study_tasks(rows: dict[str, Row]) -> list[str]:
    """Every task any row reports, in the registry's order."""
    return registry_order(t for row in rows.values() for t in row.runs)


def separate_rows(rows: dict[str, Row], tasks: list[str]) -> list[str]:
    """The rows of one-task runs that cover every task (merged separate rows: candidates for the control)."""
    return [n for n, row in rows.items() if not is_variant(n) and set(row.runs) >= set(tasks)
            and all(len(r.summary) == 1 for runs in row.runs.values() for r in runs)]  # fmt: skip


def control_row(rows: dict[str, Row], tasks: list[str], name: str | None) -> str:
    """The separate policies' row: the given one, else the only row of one-task runs that covers every task."""
    if name is not None:
        if name not in rows:
            raise SystemExit(f"error: no row {name!r} in the study; pick one of {sorted(rows)} with --control")
        return name
    merged = separate_rows(rows, tasks)
    if len(merged) != 1:
        found = ", ".join(merged) or "none"
        raise SystemExit(f"error: the control (separate policies, one run per task) is ambiguous ({found}); "
                         "name it with --control")  # fmt: skip
    return merged[0]


def _row_means(row: Row, tasks: list[str], mode: str, at: str) -> tuple[list[float], list[float], list[int]] | None:
    """Per task, a row's mean validation L1 (final or evaluated step) and success over its seeds, and the number
    of seeds; None when a task has no run with both."""
    l1s, successes, seeds = [], [], []
    for task in tasks:
        pairs = []
        for run in row.runs.get(task, []):
            if mode not in run.summary[task] or run.path is None:
                continue
            l1 = val_l1_at(run.path, run.trained.index(task), run.step if at == "evaluated" else None)
            if l1 is not None:
                pairs.append((l1, run.summary[task][mode]["success"]["mean"]))
        if not pairs:
            return None
        l1s.append(float(np.mean([p[0] for p in pairs])))
        successes.append(float(np.mean([p[1] for p in pairs])))
        seeds.append(len(pairs))
    return l1s, successes, seeds


def gap_to_separate(folder: Path, mode: str = "te", control: str | None = None, at: str = "final",
                    permutations: int = PERMUTATIONS, seed: int = 0,
                    rows: dict[str, Row] | None = None) -> dict:  # fmt: skip
    """Per multi-task row and task, the fit gap and the success gap to the control; the between-rows and the
    within-rows rank correlations of the two, with their permutation p-values (two-sided)."""
    rows = load_study(folder) if rows is None else rows
    tasks = study_tasks(rows)
    name = control_row(rows, tasks, control)
    reference = _row_means(rows[name], tasks, mode, at)
    if reference is None:
        raise SystemExit(f"error: the control row {name} lacks validation L1 or {MODES[mode]} success on a task")
    cells, fit_gap, success_gap = [], [], []
    separate = set(separate_rows(rows, tasks)) | {name}  # the control, and other separate rows: not multi-task
    for row_name, row in rows.items():
        means = None if row_name in separate or is_variant(row_name) else _row_means(row, tasks, mode, at)
        if means is None:  # the control or another separate row, @last / @oracle, or a task without a run
            continue
        l1s, successes, seeds = means
        fit_gap.append(np.subtract(l1s, reference[0]))
        success_gap.append(np.subtract(successes, reference[1]))
        cells.append({"row": row_name, "seeds": seeds, "val_l1": l1s, "success": successes,
                      "fit_gap": fit_gap[-1].tolist(), "success_gap": success_gap[-1].tolist()})  # fmt: skip
    if len(cells) < 2:
        raise SystemExit(f"error: fewer than 2 multi-task rows beside the control {name} under {folder}")
    x, y = np.array(fit_gap), np.array(success_gap)  # rows x tasks
    rng = np.random.default_rng(seed)
    between = float(spearman(x.mean(axis=1), y.mean(axis=1)))
    shuffled = y.mean(axis=1)[np.argsort(rng.random((permutations, len(y))), axis=1)]
    null = spearman(np.broadcast_to(x.mean(axis=1), shuffled.shape), shuffled)
    p_between = (1 + int(np.sum(np.abs(null) >= abs(between) - 1e-12))) / (1 + permutations)
    xc, yc = x - x.mean(axis=1, keepdims=True), y - y.mean(axis=1, keepdims=True)
    within = float(spearman(xc.ravel(), yc.ravel()))
    orders = np.array(list(itertools.permutations(range(len(tasks)))))  # every order of the tasks (6! = 720)
    null = spearman(
        np.broadcast_to(xc.ravel(), (len(orders), xc.size)), yc[:, orders].transpose(1, 0, 2).reshape(len(orders), -1)
    )
    p_within = float(np.mean(np.abs(null) >= abs(within) - 1e-12))  # exact: the identity is among the orders
    if not np.isfinite(between):
        between, p_between = None, None
    if not np.isfinite(within):
        within, p_within = None, None
    control_cell = {"row": name, "val_l1": reference[0], "success": reference[1], "seeds": reference[2]}
    return {"mode": mode, "at": at, "tasks": tasks, "control": control_cell, "rows": cells,
            "between_rows": {"spearman": between, "rows": len(cells), "p_two_sided": p_between},
            "within_rows": {"spearman": within, "cells": int(xc.size), "orders": len(orders),
                            "p_two_sided": p_within}}  # fmt: skip


def gap_markdown(result: dict) -> str:
    tasks = result["tasks"]
    step = "final" if result["at"] == "final" else "evaluated"
    lines = [f"Fit gap (validation L1 at the {step} step, row minus control) / success gap ({MODES[result['mode']]}) "
             f"against `{result['control']['row']}`:", "",
             "| row | seeds | " + " | ".join(task_label(t) for t in tasks) + " | mean |",
             "| --- | --- | " + " | ".join("---" for _ in tasks) + " | --- |"]  # fmt: skip
    control = result["control"]
    lines.append(f"| {control['row']} (control: L1 / success) | {', '.join(map(str, control['seeds']))} | "
                 + " | ".join(f"{a:.4f} / {b:.2f}" for a, b in zip(control["val_l1"], control["success"], strict=True))
                 + " | |")  # fmt: skip
    for cell in result["rows"]:
        gaps = list(zip(cell["fit_gap"], cell["success_gap"], strict=True))
        lines.append(f"| {cell['row']} | {', '.join(map(str, cell['seeds']))} | "
                     + " | ".join(f"{a:+.4f} / {b:+.2f}" for a, b in gaps)
                     + f" | {np.mean(cell['fit_gap']):+.4f} / {np.mean(cell['success_gap']):+.2f} |")  # fmt: skip
    between, within = result["between_rows"], result["within_rows"]

    def test(stat: dict) -> str:
        if stat["spearman"] is None:
            return "undefined (a gap is the same everywhere)"
        return f"{stat['spearman']:+.2f}, p = {stat['p_two_sided']:.3f}"

    lines.append(
        f"\nBetween rows (mean gaps, {between['rows']} rows, permuted): rank correlation {test(between)}. Within rows "
        f"(gaps centred on the row's mean, {within['cells']} cells, all {within['orders']} orders of the tasks): "
        f"{test(within)} (negative: a row loses most where it fits worst)"
    )
    return "\n".join(lines)


TRAIN_WINDOW = 250
"""Steps over which a training-batch L1 is averaged (logged every ``train.log_every`` steps on one batch, so a
single point is noisy); a point at step s is the mean of the values logged in (s - 250, s]."""


def _smoothed(curve: dict[int, float], window: int) -> dict[int, float]:
    return {s: float(np.mean([v for t, v in curve.items() if s - window < t <= s])) for s in curve}


def _mean_l1_curve(row: Row, task: str, split: str = "val") -> dict[int, float]:
    """A row's L1 curve of one task (``val``: held-out demonstrations; ``train``: its training batches, averaged
    over :data:`TRAIN_WINDOW` steps), the mean over its seeds at the steps every seed logged."""
    curves = [dict(read_metric(r.path, f"{split}/l1_task{r.trained.index(task)}"))
              for r in row.runs.get(task, []) if r.path is not None]  # fmt: skip
    if split == "train":
        curves = [_smoothed(c, TRAIN_WINDOW) for c in curves]
    steps = sorted(set.intersection(*(set(c) for c in curves))) if curves else []
    return {s: float(np.mean([c[s] for c in curves])) for s in steps}


SPLIT_LABELS = {"val": "validation L1", "train": f"training-batch L1 (means over {TRAIN_WINDOW} steps)"}


def _ratios(row: Row, reference: Row, tasks: list[str], split: str) -> dict[str, dict[int, float]]:
    """Per task, ``row``'s mean L1 curve over ``reference``'s at every step both logged."""
    ratios = {}
    for task in tasks:
        base = _mean_l1_curve(reference, task, split)
        ratios[task] = {s: v / base[s] for s, v in _mean_l1_curve(row, task, split).items() if s in base}
    return ratios


def fit_ratio_curves(
    folder: Path, control: str | None = None, rows: dict[str, Row] | None = None, split: str = "val"
) -> dict:
    """Per multi-task row and task, its L1 over the control's at every step both logged: does the fit gap close
    as training goes on (a ratio falling to 1) or hold (a ratio that stays)? ``split="train"`` compares the fit
    of the training batches themselves: a shared network that fits its own data worse than the per-task ones do
    is short of capacity (or of steps), not overfitting."""
    rows = load_study(folder) if rows is None else rows
    tasks = study_tasks(rows)
    name = control_row(rows, tasks, control)
    separate = set(separate_rows(rows, tasks)) | {name}
    ratios = {
        row_name: _ratios(row, rows[name], tasks, split)
        for row_name, row in rows.items()
        if row_name not in separate and not is_variant(row_name) and set(row.runs) >= set(tasks)
    }
    return {"control": name, "tasks": tasks, "split": split, "ratios": ratios}


def probe_ratios(run: Path, folder: Path, control: str | None = None, rows: dict[str, Row] | None = None) -> dict:
    """The fit ratios of one training run that was not evaluated (a probe stopped early to read its fit, e.g. a
    wider row's first steps): per task its L1 over the study's control row's, on the training batches and on the
    validation demonstrations, at every step both logged. Its tasks are its ``config.yaml``'s ``data.tasks``."""
    from omegaconf import OmegaConf

    config = run / "config.yaml"
    if not config.is_file():
        raise SystemExit(f"error: {run} holds no config.yaml; pass a run folder written by `maeact train`")
    tasks = list(OmegaConf.load(config).data.tasks)
    rows = load_study(folder) if rows is None else rows
    name = control_row(rows, study_tasks(rows), control)
    probe = Row(run.name, {t: [Run(seed=0, summary={}, curves={}, path=run, trained=tasks)] for t in tasks})
    ratios = {split: _ratios(probe, rows[name], tasks, split) for split in ("train", "val")}
    return {"control": name, "tasks": tasks, "run": str(run), "ratios": ratios}


def probe_markdown(result: dict, every: int = 250) -> str:
    lines = []
    for split in ("train", "val"):
        what, ratios = SPLIT_LABELS[split], result["ratios"][split]
        steps = sorted({s for c in ratios.values() for s in c if s % every == 0})
        if not steps:
            lines += [f"`{result['run']}`: no {what} at a multiple of {every} steps logged yet", ""]
            continue
        header = " | ".join(map(str, steps))
        rule = " | ".join("---" for _ in steps)
        lines += [f"`{result['run']}`: {what} over `{result['control']}`'s, by step:", "",
                  f"| task | {header} |", f"| --- | {rule} |"]  # fmt: skip
        for task, curve in ratios.items():
            cells = " | ".join(f"{curve[s]:.2f}" if s in curve else "-" for s in steps)
            lines.append(f"| {task_label(task)} | {cells} |")
        means = [np.mean([c[s] for c in ratios.values() if s in c]) for s in steps]
        lines += ["| mean | " + " | ".join(f"{m:.2f}" for m in means) + " |", ""]
    return "\n".join(lines).rstrip()


def ratio_markdown(result: dict, every: int = 500) -> str:
    steps = sorted(
        {s for per_task in result["ratios"].values() for c in per_task.values() for s in c if s % every == 0}
    )
    header = " | ".join(map(str, steps))
    what = SPLIT_LABELS[result.get("split", "val")]
    lines = [f"{what[0].upper() + what[1:]} over `{result['control']}`'s (means over seeds), by step:", "",
             f"| row | task | {header} |", "| --- | --- | " + " | ".join("---" for _ in steps) + " |"]  # fmt: skip
    for row_name, per_task in result["ratios"].items():
        for task in result["tasks"]:
            values = " | ".join(f"{per_task[task][s]:.2f}" if s in per_task[task] else "-" for s in steps)
            lines.append(f"| {row_name} | {task_label(task)} | {values} |")
    return "\n".join(lines)


def markdown(result: dict) -> str:
    lines = [f"| row | task | seeds | validation L1 at the evaluated step | success {MODES[result['mode']]} |",
             "| --- | --- | --- | --- | --- |"]  # fmt: skip
    for cell in result["cells"]:
        l1 = " / ".join("-" if v is None else f"{v:.4f}" for v in cell["val_l1"])
        success = " / ".join(f"{v:.2f}" for v in cell["success"])
        seeds = ", ".join(map(str, cell["seeds"]))
        lines.append(f"| {cell['row']} | {task_label(cell['task'])} | {seeds} | {l1} | {success} |")
    lines.append(
        f"\nRank correlation of the seeds' deviations (L1, success) from their (row, task) mean: "
        f"{result['spearman']:+.2f} over {result['pairs']} (row, task, seed) cells in {result['groups']} groups; "
        f"two-sided permutation p = {result['p_two_sided']:.3f} (negative: the better-fitting seed succeeds more)"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="a study folder (<row>/seed<k>/eval.json and metrics/val)")
    parser.add_argument("--mode", choices=sorted(MODES), default="te", help="which evaluation mode's success")
    parser.add_argument("--control", default=None, help="the separate policies' row (default: the only merged one)")
    parser.add_argument("--out", type=Path, default=None, help="also write the tables and the tests as JSON")
    parser.add_argument("--probe", type=Path, default=None,
                        help="an unevaluated run folder: print only its fit ratios to the control")  # fmt: skip
    args = parser.parse_args(argv)
    if not args.folder.is_dir():
        raise SystemExit(f"error: {args.folder} is not a study folder; run a study (maeact study run) first")
    rows = load_study(args.folder)  # once, for every analysis below
    if args.probe is not None:
        probe = probe_ratios(args.probe, args.folder, args.control, rows=rows)
        print(probe_markdown(probe))
        if args.out:
            args.out.write_text(json.dumps(probe, indent=1) + "\n")
        return 0
    result = fit_vs_success(args.folder, args.mode, rows=rows)
    print(markdown(result))
    result["gap_to_separate"] = {}
    if args.control is None and not separate_rows(rows, study_tasks(rows)):
        print("\nNo separate row covers every task: the gap to separate is left out (--control names a row).")
    else:
        for at in ("final", "evaluated"):
            result["gap_to_separate"][at] = gap_to_separate(args.folder, args.mode, args.control, at, rows=rows)
            print("\n" + gap_markdown(result["gap_to_separate"][at]))
        result["fit_ratio_curves"] = fit_ratio_curves(args.folder, args.control, rows=rows)
        print("\n" + ratio_markdown(result["fit_ratio_curves"]))
        result["train_fit_ratio_curves"] = fit_ratio_curves(args.folder, args.control, rows=rows, split="train")
        print("\n" + ratio_markdown(result["train_fit_ratio_curves"]))
    if args.out:
        args.out.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
