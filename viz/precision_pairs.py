"""Does the bf16 path learn the same? Runs of one recipe trained fp32 and bf16 + channels-last, pair by pair
from the same training seed.

Input: the run folders (``maeact train`` outputs: ``config.yaml``, ``metrics/scalars/{train,val,eval}``,
or a study's copies with one ``metrics.csv``) and each one's
``eval.json`` (``maeact eval``, >= 100 episodes per task; default ``<run>/eval.json`` or
``<run>/eval/eval.json``). Outputs (into ``--out``):
``curves.png`` (training loss, validation loss and selection-rollout success vs step, every run overlaid)
and ``precision.md`` (success per run, task and mode with its Wilson 95% interval, whether each pair's intervals
overlap, and with several pairs the mean ± std over training seeds, the difference's interval from the study's
two-level bootstrap (``maeact.analysis.bootstrap``: training seeds, then episodes)
and the spread between the fp32 seeds,
then how far apart the validation losses of a seed's two precisions are beside those of two seeds:
bf16 rounds differently from the first step on, so a pair's runs part ways as two seeds' do, and one pair alone
cannot tell precision from seed).

    python -m viz.precision_pairs results/precision-images/fp32 results/precision-images/bf16 \
        --out results/precision-images   # one pair; --fp32 ... --bf16 ...: seed by seed
    python -m viz.precision_pairs --fp32 results/precision-images/fp32 results/precision-images/fp32_seed1 \
        --bf16 results/precision-images/bf16 results/precision-images/bf16_seed1 --out results/precision-images
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from itertools import combinations
from pathlib import Path
from statistics import mean, pstdev

import yaml
from matplotlib.figure import Figure

from maeact.analysis.bootstrap import difference
from maeact.analysis.intervals import wilson
from maeact.analysis.metrics import load_metrics
from maeact.analysis.tables import markdown_table

CURVES = (("train/total_loss", "training loss"), ("val/total_loss", "validation loss"))
LINE_STYLES = ("-", "--", ":", "-.")


def report_path(run: Path) -> Path:
    return run / "eval.json" if (run / "eval.json").is_file() else run / "eval" / "eval.json"


def train_config(run: Path) -> dict:
    return (yaml.safe_load((run / "config.yaml").read_text()) or {}).get("train", {})


def run_label(run: Path) -> str:
    """``fp32`` or ``bf16 + channels-last`` (what the run's config.yaml says ran)."""
    train = train_config(run)
    label = "bf16" if train.get("amp") is True else "fp32"
    return label + (" + channels-last" if train.get("channels_last") is True else "")


def training_seed(run: Path) -> int:
    return int(train_config(run).get("seed", 0))


def successes(report: dict, task: str, te: bool) -> tuple[int, int]:
    """(successful episodes, episodes) of one task and mode in an eval.json."""
    from maeact.evaluation.rollout import episode_success

    eps = [e for e in report["episodes"] if e["task"] == task and e["temporal_ensemble"] == te]
    return sum(episode_success(e) for e in eps), len(eps)


def success_table(pairs: Sequence[tuple[Path, Path]], reports: Sequence[tuple[dict, dict]]) -> str:
    """Every run's success with its Wilson interval and, per pair, whether the two intervals overlap; with
    several pairs, the mean ± std over training seeds of each precision, their difference with the study's
    two-level bootstrap interval over training seeds and episodes (``maeact.analysis.bootstrap``), and the fp32 seeds'
    own spread."""
    tasks = list(reports[0][0]["summary"])
    lines: list[list[str]] = []
    verdicts: list[str] = []
    # (task, mode) -> per precision ([0] fp32, [1] bf16): each seed's success rate and episode count
    shares: dict[tuple[str, str], tuple[tuple[list[float], list[int]], ...]] = {}
    for task in tasks:
        for te, mode in ((True, "w/ TE"), (False, "w/o TE")):
            for pair, pair_reports in zip(pairs, reports, strict=True):
                cells = [successes(r, task, te) for r in pair_reports]
                if any(n == 0 for _, n in cells):
                    continue
                intervals = [wilson(k, n) for k, n in cells]
                seed = training_seed(pair[0])
                for which, (run, (k, n), (lo, hi)) in enumerate(zip(pair, cells, intervals, strict=True)):
                    lines.append(
                        [run_label(run), str(seed), task, mode, f"{k / n:.2f}", f"[{lo:.2f}, {hi:.2f}]", str(n)]
                    )
                    rates, counts = shares.setdefault((task, mode), (([], []), ([], [])))[which]
                    rates.append(k / n)
                    counts.append(n)
                overlap = max(lo for lo, _ in intervals) <= min(hi for _, hi in intervals)
                verdicts.append(
                    f"- seed {seed}, {task} {mode}: the intervals {'overlap' if overlap else 'do NOT overlap'}"
                )
    header = ["run", "training seed", "task", "mode", "success", "95% interval (Wilson)", "episodes"]
    out = [markdown_table(header, lines), "", *verdicts]
    if len(pairs) > 1:
        seeds = []
        for (task, mode), (fp32, bf16) in shares.items():
            d = difference(fp32, bf16)
            cells = [f"{mean(rates):.2f} ± {pstdev(rates):.2f}" for rates, _ in (fp32, bf16)]
            spread = max(fp32[0]) - min(fp32[0])
            seeds.append([task, mode, *cells, f"{d.estimate:+.2f}", f"[{d.low:+.2f}, {d.high:+.2f}]", f"{spread:.2f}"])
        header = ["task", "mode", "fp32", "bf16", "bf16 - fp32", "95% interval (seeds x episodes)",
                  "fp32 seeds' spread (max - min)"]  # fmt: skip
        out += ["", f"Over {len(pairs)} training seeds (mean ± std of the seeds' success rates):", "",
                markdown_table(header, seeds)]  # fmt: skip
    return "\n".join(out)


def validation_gaps(pairs: Sequence[tuple[Path, Path]]) -> str:
    """How far apart the validation losses of a pair's two precisions are, beside how far apart two training
    seeds of one precision are: the relative gap |a - b| / a at every validation step all runs logged, mean and
    max. A precision effect would show as within-pair gaps as large as the between-seed ones."""
    curves = [[dict(load_metrics(run).get("val/total_loss", [])) for run in pair] for pair in pairs]
    steps = sorted(set.intersection(*(set(curve) for pair in curves for curve in pair)))
    if not steps:
        return ""

    def gaps(a: dict[int, float], b: dict[int, float]) -> list[float]:
        return [abs(a[t] - b[t]) / a[t] for t in steps]

    within = [g for fp32, bf16 in curves for g in gaps(fp32, bf16)]
    lines = [f"Validation loss at the {len(steps)} steps every run logged (relative gap |a - b| / a):",
             f"- a seed's two precisions: {mean(within):.1%} on average, at most {max(within):.1%}"]  # fmt: skip
    if len(pairs) > 1:
        between = [g for which in (0, 1) for i, j in combinations(range(len(curves)), 2)
                   for g in gaps(curves[i][which], curves[j][which])]  # fmt: skip
        lines.append(
            f"- two training seeds of one precision: {mean(between):.1%} on average, at most {max(between):.1%}"
        )
    return "\n".join(lines)


def curves_figure(pairs: Sequence[tuple[Path, Path]]) -> Figure:
    """One colour per precision, one line style per training seed."""
    fig = Figure(figsize=(4.2 * (len(CURVES) + 1), 3.4), layout="constrained")
    axes = fig.subplots(1, len(CURVES) + 1)
    styles = [(run, f"C{which}", LINE_STYLES[i % len(LINE_STYLES)]) for i, pair in enumerate(pairs)
              for which, run in enumerate(pair)]  # fmt: skip

    def label(run: Path) -> str:
        return run_label(run) + (f", seed {training_seed(run)}" if len(pairs) > 1 else "")

    for ax, (key, title) in zip(axes, CURVES, strict=False):
        for run, colour, style in styles:
            points = load_metrics(run).get(key, [])
            if points:
                ax.plot(*zip(*points, strict=True), label=label(run), lw=1.2, color=colour, ls=style)
        ax.set(title=title, xlabel="step", yscale="log")
    ax = axes[-1]
    for run, colour, style in styles:
        for key, points in load_metrics(run).items():
            task = key.removeprefix("eval/success_")
            if not key.startswith("eval/success_") or task == "mean":
                continue
            ax.plot(*zip(*points, strict=True), marker="o", ms=3, label=f"{label(run)}, {task}", color=colour,
                    ls=style)  # fmt: skip
    ax.set(title="selection-rollout success", xlabel="step", ylim=(-0.02, 1.02))
    for ax in axes:
        if ax.lines:
            ax.legend(fontsize=7)
    return fig


def main(argv: Sequence[str] | None = None) -> dict[str, Path]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="*", type=Path, help="one pair: the fp32 run folder and the bf16-path one")
    parser.add_argument("--fp32", nargs="+", type=Path, default=[], help="fp32 run folders, one per training seed")
    parser.add_argument("--bf16", nargs="+", type=Path, default=[], help="bf16-path run folders, in the same order")
    parser.add_argument("--eval", nargs="+", type=Path, default=None,
                        help="their eval.json files: the fp32 runs', then the bf16 runs'")  # fmt: skip
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if (args.runs and (args.fp32 or args.bf16)) or len(args.runs) not in (0, 2):
        parser.error("give one pair (FP32_RUN BF16_RUN) or --fp32 RUN ... --bf16 RUN ..., not both")
    fp32, bf16 = (args.runs[:1], args.runs[1:]) if args.runs else (args.fp32, args.bf16)
    if not fp32 or len(fp32) != len(bf16):
        parser.error(f"--fp32 and --bf16 need the same number of runs, one pair per training seed "
                     f"(got {len(fp32)} and {len(bf16)})")  # fmt: skip
    evals = args.eval or [report_path(run) for run in (*fp32, *bf16)]
    if len(evals) != 2 * len(fp32):
        parser.error(f"--eval needs one eval.json per run ({2 * len(fp32)}), got {len(evals)}")
    for path in (*[run / "config.yaml" for run in (*fp32, *bf16)], *evals):
        if not path.is_file():
            parser.error(f"{path} does not exist: give `maeact train` run folders, each evaluated")
    loaded = [json.loads(path.read_text()) for path in evals]
    pairs = list(zip(fp32, bf16, strict=True))
    reports = list(zip(loaded[: len(fp32)], loaded[len(fp32) :], strict=True))
    args.out.mkdir(parents=True, exist_ok=True)
    figure = args.out / "curves.png"
    curves_figure(pairs).savefig(figure, dpi=120)
    table = args.out / "precision.md"
    gaps = validation_gaps(pairs)
    table.write_text(success_table(pairs, reports) + (f"\n\n{gaps}" if gaps else "") + "\n")
    print(table.read_text())
    return {"curves": figure, "table": table}


if __name__ == "__main__":
    main()
