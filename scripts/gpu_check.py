"""Short GPU check of the paper-scale configs (issue 6): a few hundred reference training steps + a 2-episode eval.

    python scripts/gpu_check.py [--steps 300] [--out results/gpu-check]

Collects 3 scripted episodes per task at 480x640, trains the reference ACT (`act_separate_transfer_cube`) and
MAE-ACT U+K+H (`mae_act_ukh`) for `--steps` steps on the GPU, and prints/saves the median step time, samples/s
and peak GPU memory, then evaluates each `best.pt` on 2 episodes per task (both modes). Needs a CUDA device.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

import maeact
from maeact.config import load_recipe
from maeact.data.collect import collect
from maeact.evaluation import evaluate
from maeact.training import train


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--out", type=Path, default=Path("results/gpu-check"))
    parser.add_argument("--workers", type=int, default=8)
    args = parser.parse_args()
    if not torch.cuda.is_available():
        raise SystemExit("error: no CUDA device; run this on a GPU machine")
    data = args.out / "data"
    for task in ("transfer_cube", "insertion"):
        collect(task, 3, data / f"sim_{task}_scripted", workers=args.workers, shadows=False)
    report = {"gpu": torch.cuda.get_device_name(0), "maeact_version": maeact.__version__, "rows": {}}
    for name in ("act_separate_transfer_cube", "mae_act_ukh"):
        recipe = load_recipe(name, [f"data.root={data}", f"out={args.out / name}", f"train.steps={args.steps}",
                                    "train.device=cuda", "train.val_every=100", "train.ckpt_every=100",
                                    "data.val_fraction=0.34"])  # fmt: skip
        torch.cuda.reset_peak_memory_stats()
        t0 = time.perf_counter()
        run = train(recipe)
        wall = time.perf_counter() - t0
        samples = (run / "metrics" / "scalars" / "train" / "samples_per_s.csv").read_text().split()
        rates = sorted(float(line.split(",")[1]) for line in samples)
        ev = evaluate(run / "best.pt", episodes=2, seeds=1, workers=args.workers, out=run / "eval", progress=False)
        report["rows"][name] = {
            "steps": args.steps,
            "train_wall_s": wall,
            "median_samples_per_s": rates[len(rates) // 2],
            "peak_gpu_memory_gib": torch.cuda.max_memory_allocated() / 2**30,
            "eval_summary": ev["summary"],
        }
        print(name, json.dumps({k: v for k, v in report["rows"][name].items() if k != "eval_summary"}))
    (args.out / "gpu_check.json").write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
