"""Training throughput: samples/s and the share of each step spent waiting for data, through the real trainer.

    .venv/bin/python -m bench.train                          # mini configs, then the reference config once
    .venv/bin/python -m bench.train --skip-reference         # mini configs only (about a minute)
    .venv/bin/python -m bench.train --skip-reference --study --only "study"   # D 256 state-only, fp32 vs bf16
    .venv/bin/python -m bench.train --skip-reference --skip-mini --study --only images --data-root data/images_120x160
    .venv/bin/python -m bench.train --data-root /data/aloha  # episodes in <root>/sim_<task>_scripted

Each case loads a recipe, assembles the same run ``maeact train`` would (dataset feed, policy, loss, AdamW,
stepper), and times the optimiser steps one by one: ``data`` is drawing, normalising and moving a batch (the
feed), ``step`` is forward + backward + AdamW. Nothing is written to the data folder: the dataset cache goes to
a temporary folder (``--cache-dir`` to keep it) and only the first ``--episodes`` episodes per task are cached.
The reference config (one 480x640 camera, ResNet18 + D 512, batch 8) takes ~8 s a step on a 2-core CPU, so it
runs ``--reference-steps`` steps (default 3) after one warm-up step; on a shared CPU compare ``--threads 1``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import torch

import maeact  # noqa: F401  (before tensordict/dm_control: preloads triton ahead of EGL)
from maeact.config import load_recipe
from maeact.data.dataset import task_folder
from maeact.training import assemble


@dataclass
class Case:
    name: str
    recipe: str
    steps: int
    overrides: tuple[str, ...] = ()


D128 = ("model.hidden_dim=128", "model.ff_dim=512")
"""The state-only mini's width until the second study (results/bench figures and the floor comparison were
measured at it); the study-scale cases below time D 256, the mini's width since."""
MINI = (
    Case("mini state D 128, 1 task", "mini/act_separate_transfer_cube", 30, D128),
    Case("mini state D 128, 2 tasks (MAE U+K+H)", "mini/mae_act_ukh", 30, D128),
    Case("mini images 60x80, 1 task", "mini/act_separate_transfer_cube_images", 10),
)
S2 = "studies/cpu-study-2/recipes/"
"""The second study's recipes (run the benchmark from the repository root)."""
STUDY = (  # the second study's state-only D 256 rows, fp32 (as they were trained) and under bf16 autocast,
    # and the six-task study's MAE-ACT row (6 x batch_size samples a step)
    Case("study state D 256, 1 task, fp32", S2 + "act_separate_insertion_d256", 20, ("train.amp=false",)),
    Case("study state D 256, 1 task, bf16", S2 + "act_separate_insertion_d256", 20, ("train.amp=true",)),
    Case("study state D 256, 2 tasks, fp32", S2 + "mae_act_ukh_d256", 10, ("train.amp=false",)),
    Case("study state D 256, 2 tasks, bf16", S2 + "mae_act_ukh_d256", 10, ("train.amp=true",)),
    Case("study state D 256, 6 tasks, bf16", "mini/mae_act_ukh_six", 10, ("train.amp=true",)),
    # the study's image rows (60x80, --data-root data/images_120x160) in fp32, contiguous vs channels-last:
    # the evidence behind train.channels_last=auto on a CPU without bf16 autocast (maeact.precision)
    Case("study images 1 task, fp32", S2 + "act_separate_insertion_images", 6, ("train.channels_last=false",)),
    Case("study images 1 task, fp32 + CL", S2 + "act_separate_insertion_images", 6, ("train.channels_last=true",)),
    Case("study images 2 tasks, fp32", S2 + "act_unified_images", 10, ("train.channels_last=false",)),
    Case("study images 2 tasks, fp32 + CL", S2 + "act_unified_images", 10, ("train.channels_last=true",)),
)
REFERENCE = Case("reference ACT, 480x640", "act_separate_transfer_cube", 3)


@dataclass
class Timing:
    case: Case
    samples_per_step: int
    data_s: list[float]
    step_s: list[float]
    device: str
    threads: int

    def row(self) -> str:
        data, step = statistics.median(self.data_s), statistics.median(self.step_s)
        total = data + step
        return (
            f"{self.case.name:<34} {self.device:<6} {self.threads:>3} {len(self.step_s):>5} {self.samples_per_step:>7} "
            f"{1000 * total:>9.1f} {self.samples_per_step / total:>10.1f} {1000 * data:>8.2f} {data / total:>7.1%}"
        )


HEADER = (
    f"{'case':<34} {'device':<6} {'thr':>3} {'steps':>5} {'samples':>7} {'step ms':>9} {'samples/s':>10} "
    f"{'data ms':>8} {'data':>7}"
)


def missing_data(root: Path, tasks: list[str]) -> list[str]:
    return [t for t in tasks if not task_folder(root, t).is_dir()]


def run_case(case: Case, args: argparse.Namespace, cache: Path) -> Timing | None:
    overrides = [
        f"data.root={args.data_root}",
        f"data.cache_dir={cache}",
        f"data.max_episodes={args.episodes}",
        f"out={cache / 'runs' / case.recipe / ''.join(c if c.isalnum() else '_' for c in case.name)}",  # per case
        f"train.steps={case.steps + args.warmup}",
        f"train.device={args.device}",
        "train.val_batches=0",
        *case.overrides,
    ]
    if args.threads:
        overrides.append(f"train.num_threads={args.threads}")
    recipe = load_recipe(case.recipe, overrides)
    absent = missing_data(Path(args.data_root), recipe.data.tasks)
    if absent:
        fixes = "; ".join(f"maeact collect --task {t} --out {task_folder(args.data_root, t)}" for t in absent)
        print(f"{case.name}: no dataset for {absent} under {args.data_root}, skipped (collect it: {fixes})")
        return None
    run = assemble(recipe, progress=False)
    try:
        stepper, trainer, feed = run.trainer.optimization_stepper, run.trainer, run.feed
        batches = iter(feed)
        data_s, step_s = [], []
        for i in range(case.steps + args.warmup):
            wait0 = feed.wait_s
            batch = next(batches)
            start = time.perf_counter()
            stepper.step(trainer, batch)
            if feed.device.type == "cuda":
                torch.cuda.synchronize(feed.device)
            if i >= args.warmup:
                data_s.append(feed.wait_s - wait0)
                step_s.append(time.perf_counter() - start)
        return Timing(case, feed.frames_per_batch, data_s, step_s, str(feed.device), torch.get_num_threads())
    finally:
        run.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-root", type=Path, default=Path("data"), help="folder of sim_<task>_scripted")
    parser.add_argument("--cache-dir", type=Path, default=None, help="keep the dataset cache here (default: temp)")
    parser.add_argument("--episodes", type=int, default=2, help="episodes per task to cache (default 2)")
    parser.add_argument("--device", default="auto")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: the recipe's)")
    parser.add_argument("--warmup", type=int, default=1)
    parser.add_argument("--reference-steps", type=int, default=REFERENCE.steps)
    parser.add_argument("--skip-reference", action="store_true")
    parser.add_argument("--skip-mini", action="store_true")
    parser.add_argument("--study", action="store_true", help="also the study's D 256 state-only rows, fp32 and bf16")
    parser.add_argument("--only", default=None, help="run only the cases whose name contains this text")
    args = parser.parse_args()

    cases = [] if args.skip_mini else list(MINI)
    if args.study:
        cases += STUDY
    if not args.skip_reference:
        cases.append(Case(REFERENCE.name, REFERENCE.recipe, args.reference_steps))
    if args.only:
        cases = [c for c in cases if args.only in c.name]
    cache = args.cache_dir or Path(tempfile.mkdtemp(prefix="maeact-bench-"))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"torch {torch.__version__}, {os.cpu_count()} CPUs, load average {load:.2f}, data {args.data_root}")
    print("median per step over the timed steps; data = drawing + normalising + moving a batch; step = fwd+bwd+AdamW")
    rows = []
    try:
        for case in cases:
            timing = run_case(case, args, cache)
            if timing is not None:
                rows.append(timing.row())
    finally:
        if args.cache_dir is None:
            shutil.rmtree(cache, ignore_errors=True)
    print(HEADER)
    print("\n".join(rows))


if __name__ == "__main__":
    main()
