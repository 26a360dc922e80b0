"""A multi-seed study: tables and figures over training seeds (results/cpu-study-2 layout).

Input: a study folder holding ``<row>/seed<k>/`` per training run, each with the ``eval.json`` of its selected
checkpoint (``maeact eval``) and ``metrics/`` (the run's CSV curves, incl. the selection rollouts
``eval/success_<task>.csv``). Rows named ``act_separate_<task>[_suffix]`` are one task's half of the separate
baseline and are merged into one ``act_separate[_suffix]`` row, as in the paper.

Outputs (into ``--out``): ``study.md`` (success and reward-stage shares per task and mode, mean ± std over
training seeds, with each seed's value and episode count), ``curves.png`` (selection-rollout success vs step,
mean over seeds with a min-max band, separate vs unified side by side per task) and ``success.png`` (bars with
the std over training seeds as error bars).

    python viz/study.py results/cpu-study-2 --out results/cpu-study-2/figures
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import statistics
from dataclasses import dataclass, field
from pathlib import Path

from matplotlib.figure import Figure

MODES = {"te": "w/ TE", "no_te": "w/o TE"}
TASK_LABELS = {"insertion": "Peg Insertion", "transfer_cube": "Transfer Cube"}
SEPARATE = re.compile(r"^act_separate_(?P<task>[a-z_]+?)(?P<suffix>_d\d+.*)?$")


@dataclass
class Run:
    """One training run (row x seed): its reported evaluation and its selection curves."""

    seed: int
    summary: dict  # task -> mode -> summary of eval.json
    curves: dict[str, list[tuple[int, float]]]  # task -> [(step, success)]
    step: int | None = None
    """Step of the evaluated (selected) checkpoint."""


@dataclass
class Row:
    name: str
    runs: dict[str, list[Run]] = field(default_factory=dict)
    """task -> runs (a merged separate row has different runs per task)."""


def _row_and_task(name: str, tasks: list[str]) -> tuple[str, list[str]]:
    m = SEPARATE.match(name)
    if m and m["task"] in tasks:
        return f"act_separate{m['suffix'] or ''}", [m["task"]]
    return name, tasks


def _curve(path: Path) -> list[tuple[int, float]]:
    with open(path) as f:
        return [(int(float(s)), float(v)) for s, v in csv.reader(f)]


def load_study(folder: Path) -> dict[str, Row]:
    rows: dict[str, Row] = {}
    for report_path in sorted(folder.glob("*/seed*/eval.json")):
        run_dir = report_path.parent
        report = json.loads(report_path.read_text())
        tasks = list(report["summary"])
        row_name, own = _row_and_task(run_dir.parent.name, tasks)
        seed = int(run_dir.name.removeprefix("seed"))
        curves = {}
        for task in own:
            path = run_dir / "metrics" / "eval" / f"success_{task}.csv"
            curves[task] = _curve(path) if path.is_file() else []
        run = Run(seed, {t: report["summary"][t] for t in own}, curves, report.get("checkpoint_step"))
        row = rows.setdefault(row_name, Row(row_name))
        for task in own:
            row.runs.setdefault(task, []).append(run)
    return rows


def _stat(values: list[float]) -> str:
    if not values:
        return "-"
    mean = statistics.fmean(values)
    std = statistics.pstdev(values) if len(values) > 1 else 0.0
    return f"{mean:.2f} ± {std:.2f}"


def cell_values(runs: list[Run], task: str, mode: str, key: str = "success") -> list[float]:
    return [r.summary[task][mode][key]["mean"] for r in runs if mode in r.summary[task]]


def study_table(rows: dict[str, Row], tasks: list[str]) -> str:
    """Success per task and mode: mean ± std over training seeds (per-seed values and episodes below)."""
    head = "| row | seeds (selected step) | " + " | ".join(
        f"{TASK_LABELS.get(t, t)} {MODES[m]}" for t in tasks for m in MODES
    )
    lines = [head + " |", "| --- | --- |" + " --- |" * (len(tasks) * len(MODES))]
    for name, row in rows.items():
        per_task = {t: ", ".join(f"{r.seed} ({r.step})" for r in sorted(runs, key=lambda r: r.seed))
                    for t, runs in row.runs.items()}  # fmt: skip
        if len(set(per_task.values())) == 1:
            seeds = next(iter(per_task.values()))
        else:  # a merged separate row: each task has its own runs
            seeds = "; ".join(f"{TASK_LABELS.get(t, t)}: {v}" for t, v in per_task.items())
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


def stage_table(rows: dict[str, Row], tasks: list[str], mode: str = "te") -> str:
    """Reward-stage shares (reached stage >= k), mean over training seeds."""
    head = "| row | " + " | ".join(f"{TASK_LABELS.get(t, t)} stage {k}" for t in tasks for k in (1, 2, 3, 4))
    lines = [head + " |", "| --- |" + " --- |" * (4 * len(tasks))]
    for name, row in rows.items():
        cells = []
        for t in tasks:
            runs = row.runs.get(t, [])
            for k in (1, 2, 3, 4):
                values = cell_values(runs, t, mode, f"stage_{k}")
                cells.append(f"{statistics.fmean(values):.2f}" if values else "-")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def curves_figure(rows: dict[str, Row], tasks: list[str]) -> Figure:
    fig = Figure(figsize=(6 * len(tasks), 4), layout="constrained")
    axes = fig.subplots(1, len(tasks), squeeze=False)[0]
    colors = {name: f"C{i}" for i, name in enumerate(rows)}  # one colour per row in every panel
    for ax, task in zip(axes, tasks, strict=True):
        for name, row in rows.items():
            runs = [r for r in row.runs.get(task, []) if r.curves.get(task)]
            if not runs:
                continue
            steps = sorted(set.intersection(*[{s for s, _ in r.curves[task]} for r in runs]))
            table = [[dict(r.curves[task])[s] for r in runs] for s in steps]
            mean = [statistics.fmean(v) for v in table]
            line = ax.plot(steps, mean, marker="o", color=colors[name], label=f"{name} ({len(runs)} seeds)")[0]
            ax.fill_between(steps, [min(v) for v in table], [max(v) for v in table], color=line.get_color(), alpha=0.15)
        ax.set_title(f"{TASK_LABELS.get(task, task)}: selection rollouts (TE)")
        ax.set_xlabel("training step")
        ax.set_ylabel("success rate (mean over seeds, band = min-max)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def success_figure(rows: dict[str, Row], tasks: list[str]) -> Figure:
    fig = Figure(figsize=(6 * len(tasks), 4), layout="constrained")
    axes = fig.subplots(1, len(tasks), squeeze=False)[0]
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
        ax.set_title(f"{TASK_LABELS.get(task, task)} (error bars: std over training seeds)")
        ax.set_ylabel("success rate")
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize=8)
    return fig


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="study folder (<row>/seed<k>/eval.json)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default <folder>/figures)")
    args = parser.parse_args(argv)
    rows = load_study(args.folder)
    if not rows:
        raise SystemExit(f"error: no <row>/seed<k>/eval.json under {args.folder}; run scripts/study_row.sh first")
    tasks = sorted({t for row in rows.values() for t in row.runs}, key=lambda t: (t != "insertion", t))
    out = args.out or args.folder / "figures"
    out.mkdir(parents=True, exist_ok=True)
    text = "\n\n".join(
        [
            "## Success rate (mean ± std over training seeds; per-seed values; episodes per seed)",
            study_table(rows, tasks),
            "## Reward-stage shares with TE (episodes reaching stage >= k, mean over training seeds)",
            stage_table(rows, tasks),
        ]
    )
    (out / "study.md").write_text(text + "\n")
    curves_figure(rows, tasks).savefig(out / "curves.png", dpi=120)
    success_figure(rows, tasks).savefig(out / "success.png", dpi=120)
    print(text)
    print(f"figures: {out / 'curves.png'}, {out / 'success.png'}")


if __name__ == "__main__":
    main()
