"""Does a multi-task run keep the tasks it fits best? Per-task validation L1 against success, between seeds.

    .venv/bin/python scripts/fit_vs_success.py results/six-tasks [--mode te] [--out fit_vs_success.json]

The seeds of one multi-task recipe keep different tasks (viz/tradeoff.py). If which tasks a run keeps were a
question of fit, the seed that fits a task's held-out demonstrations better (lower validation L1 at the
evaluated checkpoint's step, ``metrics/val/l1_task<i>.csv``; the split is the same for every training seed,
``data.seed``) would succeed at it more often. Each (row, task, seed) gives one pair of deviations from the
task's mean over the row's seeds, (L1 - mean L1, success - mean success); the pairs' rank correlation is
negative if fit drives success. Its p-value permutes which L1 goes with which success within each (row, task),
so it asks about seeds, not about tasks that are easy to fit and to do.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # viz/ (run as a script from anywhere)

from viz.metrics import read_curve
from viz.study import MODES, load_study, seed_by_task
from viz.task_style import registry_order, task_label

PERMUTATIONS = 20000


def val_l1_at(run: Path, task_index: int, step: int | None) -> float | None:
    """The run's validation L1 of one task at the last logged step <= ``step`` (the evaluated checkpoint's;
    its last logged point when the step is unknown); None when the run never logged it."""
    curve = read_curve(run / "metrics" / "val" / f"l1_task{task_index}.csv")
    points = [(s, v) for s, v in curve if step is None or s <= step]
    return points[-1][1] if points else None


def ranks(values: np.ndarray) -> np.ndarray:
    """Ranks 0..n-1 along the last axis, ties sharing their mean rank: (# smaller) + (# equal - 1) / 2."""
    less = (values[..., None, :] < values[..., :, None]).sum(axis=-1)
    equal = (values[..., None, :] == values[..., :, None]).sum(axis=-1)
    return less + (equal - 1) / 2


def spearman(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rank correlation of x and y along the last axis (y may carry leading permutation axes)."""
    rx, ry = ranks(x), ranks(y)
    rx, ry = rx - rx.mean(axis=-1, keepdims=True), ry - ry.mean(axis=-1, keepdims=True)
    return (rx * ry).sum(axis=-1) / np.sqrt((rx**2).sum(axis=-1) * (ry**2).sum(axis=-1))


def fit_vs_success(folder: Path, mode: str = "te", permutations: int = PERMUTATIONS, seed: int = 0) -> dict:
    """Per multi-task row with >= 2 seeds: per task and seed, validation L1 and success; over all of them the
    rank correlation of their deviations from the (row, task) mean and its permutation p-value (two-sided)."""
    rows = load_study(folder)
    tasks = registry_order(t for row in rows.values() for t in row.runs)
    table, groups = [], []  # groups: one (L1 deviations, success deviations) per (row, task)
    for name, row in rows.items():
        found = seed_by_task(row, tasks, mode)
        if found is None or not found[1]:
            continue  # one seed, or a merged separate row (its tasks are not one run's)
        success, _ = found
        runs = {r.seed: r for r in row.runs[tasks[0]] if mode in r.summary[tasks[0]]}
        assert len(runs) == len(success), "a multi-task row's runs are the same for every task"
        seeds = sorted(runs)
        l1 = []  # per seed, per task: each run's eval.json read once for its task order
        for s in seeds:
            run_dir = folder / name / f"seed{s}"
            trained = json.loads((run_dir / "eval.json").read_text())["recipe"]["data"]["tasks"]
            l1.append([val_l1_at(run_dir, trained.index(task), runs[s].step) for task in tasks])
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
    parser.add_argument("--out", type=Path, default=None, help="also write the table and the test as JSON")
    args = parser.parse_args(argv)
    if not args.folder.is_dir():
        raise SystemExit(f"error: {args.folder} is not a study folder; run a study (scripts/six_tasks.sh) first")
    result = fit_vs_success(args.folder, args.mode)
    print(markdown(result))
    if args.out:
        args.out.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
