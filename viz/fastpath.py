"""Does the fast path learn the same? Two runs of one recipe from one seed, fp32 and bf16 + channels-last.

Input: the two run folders (``maeact train`` outputs: ``config.yaml``, ``metrics/scalars/{train,val,eval}``,
or copies with ``metrics/{train,val,eval}`` as `scripts/fastpath_equivalence.sh` makes) and each one's
``eval.json`` (``maeact eval``, >= 100 episodes per task; default ``<run>/eval.json`` or
``<run>/eval/eval.json``). Outputs (into ``--out``):
``curves.png`` (training loss, validation loss and selection-rollout success vs step, the two runs overlaid)
and ``fastpath.md`` (success per task with its Wilson 95% interval, and whether the intervals overlap).

    python viz/fastpath.py results/fastpath/fp32 results/fastpath/fast --out results/fastpath
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path

import yaml
from matplotlib.figure import Figure

try:  # imported as the package viz (tests, scripts/) or run as a script (viz/ on sys.path)
    from viz.metrics import read_curve, scalars
except ImportError:  # pragma: no cover - the script case
    from metrics import read_curve, scalars  # type: ignore[no-redef]

CURVES = (("train/total_loss", "training loss"), ("val/total_loss", "validation loss"))
Z95 = 1.959964


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial share (sensible at 0 and 1, unlike the normal approximation)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def report_path(run: Path) -> Path:
    return run / "eval.json" if (run / "eval.json").is_file() else run / "eval" / "eval.json"


def run_label(run: Path) -> str:
    """``fp32`` or ``bf16 + channels-last`` (what the run's config.yaml says ran)."""
    train = (yaml.safe_load((run / "config.yaml").read_text()) or {}).get("train", {})
    label = "bf16" if train.get("amp") is True else "fp32"
    return label + (" + channels-last" if train.get("channels_last") is True else "")


def successes(report: dict, task: str, te: bool) -> tuple[int, int]:
    """(successful episodes, episodes) of one task and mode in an eval.json."""
    from maeact.evaluation.rollout import episode_success

    eps = [e for e in report["episodes"] if e["task"] == task and e["temporal_ensemble"] == te]
    return sum(episode_success(e) for e in eps), len(eps)


def success_table(runs: Sequence[Path], reports: Sequence[dict]) -> str:
    tasks = list(reports[0]["summary"])
    lines = ["| run | task | mode | success | 95% interval (Wilson) | episodes |", "| --- |" + " --- |" * 5]
    verdicts = []
    for task in tasks:
        for te, mode in ((True, "w/ TE"), (False, "w/o TE")):
            cells = [successes(r, task, te) for r in reports]
            if any(n == 0 for _, n in cells):
                continue
            intervals = [wilson(k, n) for k, n in cells]
            for run, (k, n), (lo, hi) in zip(runs, cells, intervals, strict=True):
                lines.append(f"| {run_label(run)} | {task} | {mode} | {k / n:.2f} | [{lo:.2f}, {hi:.2f}] | {n} |")
            overlap = max(lo for lo, _ in intervals) <= min(hi for _, hi in intervals)
            verdicts.append(f"- {task} {mode}: the intervals {'overlap' if overlap else 'do NOT overlap'}")
    return "\n".join(lines + [""] + verdicts)


def curves_figure(runs: Sequence[Path]) -> Figure:
    fig = Figure(figsize=(4.2 * (len(CURVES) + 1), 3.4), layout="constrained")
    axes = fig.subplots(1, len(CURVES) + 1)
    for ax, (key, title) in zip(axes, CURVES, strict=False):
        for run in runs:
            points = read_curve(scalars(run) / f"{key}.csv")
            if points:
                ax.plot(*zip(*points, strict=True), label=run_label(run), lw=1.2)
        ax.set(title=title, xlabel="step", yscale="log")
    ax = axes[-1]
    for run in runs:
        for path in sorted((scalars(run) / "eval").glob("success_*.csv")):
            task = path.stem.removeprefix("success_")
            if task == "mean":
                continue
            points = read_curve(path)
            ax.plot(*zip(*points, strict=True), marker="o", ms=3, label=f"{run_label(run)}, {task}")
    ax.set(title="selection-rollout success", xlabel="step", ylim=(-0.02, 1.02))
    for ax in axes:
        if ax.lines:
            ax.legend(fontsize=7)
    return fig


def main(argv: Sequence[str] | None = None) -> dict[str, Path]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs=2, type=Path, help="the fp32 run folder and the fast-path run folder")
    parser.add_argument("--eval", nargs=2, type=Path, default=None, help="their eval.json files")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    evals = args.eval or [report_path(run) for run in args.runs]
    for path in (*[run / "config.yaml" for run in args.runs], *evals):
        if not path.is_file():
            parser.error(f"{path} does not exist: give two `maeact train` run folders, each evaluated")
    reports = [json.loads(path.read_text()) for path in evals]
    args.out.mkdir(parents=True, exist_ok=True)
    figure = args.out / "curves.png"
    curves_figure(args.runs).savefig(figure, dpi=120)
    table = args.out / "fastpath.md"
    table.write_text(success_table(args.runs, reports) + "\n")
    print(table.read_text())
    return {"curves": figure, "table": table}


if __name__ == "__main__":
    main()
