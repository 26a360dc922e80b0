"""Does the temporal ensemble's weighting decide a grasp? Success and first contact per ensemble weight k.

    .venv/bin/python scripts/te_weight_probe.py runs/six-tasks/<row>/seed1/best_success.pt [...] \
        [--ks 0.01,-0.05,-0.2,-1,0.05,0.2] [--tasks transfer_cube,stack_cube,cube_to_bin] [--episodes 10] \
        [--root runs/te_probe] [--out <file>.json]

ACT's temporal ensemble plays, at each step, the average of every chunk's prediction for it, weighted exp(-k i)
with i = 0 the oldest (k = 0.01: nearly a plain average of 100). A negative k favours the newest predictions
(k = -1 is close to receding-horizon control: re-plan and play the first action every step), a large positive
k the oldest (close to playing the first chunk open-loop). Each checkpoint x k is one ``maeact eval --te-k k``
on the SELECTION seeds (50000 + i: the seeds checkpoints are chosen on, disjoint from the reported ones, so
choosing a k here leaves the reported episodes untouched), temporal ensemble only, into
``<root>/<row>/<seed>/k<k>/``; an evaluation already there for the same checkpoint and protocol is reused.
Prints, per checkpoint and k, each task's success / share of episodes reaching first contact (stage 1).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import maeact  # noqa: F401  (before tensordict: preloads triton ahead of EGL)
from maeact.evaluation import SELECTION_SEED_BASE, evaluate
from maeact.evaluation.report import checkpoint_hash


def run_folder(root: Path, ckpt: Path, k: float) -> Path:
    """``<root>/<row>/<seed folder>/k<k>`` for ``runs/<study>/<row>/<seed folder>/<name>.pt``."""
    return root / ckpt.parent.parent.name / ckpt.parent.name / f"k{k:g}"


def probe(ckpt: Path, k: float, tasks: list[str], episodes: int, folder: Path, workers: int) -> dict:
    """The evaluation of ``ckpt`` at weight ``k`` (reused from ``folder`` when it is this checkpoint's and
    protocol's)."""
    saved = folder / "eval.json"
    if saved.is_file():
        report = json.loads(saved.read_text())
        protocol = report["protocol"]
        if (report["checkpoint_sha256"] == checkpoint_hash(ckpt) and protocol.get("temporal_ensemble_k") == k
                and protocol["episodes_per_seed"] == episodes and protocol["seeds"] == [SELECTION_SEED_BASE]
                and set(tasks) <= set(report["summary"])):  # fmt: skip
            return report
    return evaluate(ckpt, tasks=tasks, episodes=episodes, seeds=1, seed_base=SELECTION_SEED_BASE,
                    temporal_ensemble="on", ensemble_k=k, workers=workers, out=folder, progress=False)  # fmt: skip


def cells(report: dict, tasks: list[str]) -> dict[str, dict[str, float]]:
    """task -> success and first-contact (stage 1) shares of the TE episodes."""
    out = {}
    for task in tasks:
        stats = report["summary"][task]["te"]
        out[task] = {"success": stats["success"]["mean"], "stage_1": stats["stage_1"]["mean"],
                     "episodes": stats["episodes"]}  # fmt: skip
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpts", nargs="+", type=Path)
    parser.add_argument("--ks", default="0.01,-0.05,-0.2,-1,0.05,0.2", help="comma list of ensemble weights")
    parser.add_argument("--tasks", default="transfer_cube,stack_cube,cube_to_bin")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per task (selection seed group 50000)")
    parser.add_argument("--root", type=Path, default=Path("runs/te_probe"))
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    ks = [float(k) for k in args.ks.split(",")]
    tasks = args.tasks.split(",")
    print("| checkpoint | k | " + " | ".join(f"{t}: success / first contact" for t in tasks) + " |")
    print("| --- " * (2 + len(tasks)) + "|")
    results: dict[str, dict[str, dict]] = {}
    for ckpt in args.ckpts:
        for k in ks:
            report = probe(ckpt, k, tasks, args.episodes, run_folder(args.root, ckpt, k), args.workers)
            row = cells(report, tasks)
            results.setdefault(str(ckpt), {})[f"{k:g}"] = row
            shown = " | ".join(f"{row[t]['success']:.1f} / {row[t]['stage_1']:.1f}" for t in tasks)
            print(f"| {ckpt} | {k:g} | {shown} |", flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        document = {"seed_group": SELECTION_SEED_BASE, "episodes_per_task": args.episodes, "results": results}
        args.out.write_text(json.dumps(document, indent=1) + "\n")


if __name__ == "__main__":
    main()
