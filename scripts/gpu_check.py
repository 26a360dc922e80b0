"""Short GPU check of the paper-scale configs (issues 6, 11), in one call on the first GPU this project gets.

    python -m scripts.gpu_check [--steps 300] [--out results/gpu-check]      # speed table, then the short runs
    python -m scripts.gpu_check --speed-only                                # the speed table only (~2 min)
    python -m scripts.gpu_check --device cpu --tiny --data-root <tiny data> --out <folder>   # the test suite's run

1. Speed (issue 11's GPU goals): the reference ACT (`act_separate_transfer_cube`) and MAE-ACT U+K+H
   (`mae_act_ukh`) at paper scale, synthetic batch 8 at 480x640, in fp32, bf16 autocast and bf16 +
   `torch.compile`: median training step (bench/policy.py's step), the compiled step against the eager bf16
   one (issue 58: ``train.compile=auto`` stays off on CUDA until this measures >= 1.2x), peak GPU memory, and
   inference latency at
   batch 1 (goal: < 10 ms; the step goal, >= 2.5x LeRobot's default fp32 step, needs LeRobot's figure on the
   same GPU: `bench/peer_lerobot.py` in a scratch venv, where one can be made).
2. Collects 3 scripted episodes per task at 480x640, trains both rows for `--steps` steps on the GPU (the
   default precision: `train.amp=auto`), prints/saves the median samples/s and peak GPU memory, then evaluates
   each `best.pt` on 2 episodes per task (both modes). Needs a CUDA device.
3. Lockstep evaluation (issue 58): episodes per minute of the first row's `best.pt` at G = 1 and G = 50 (one
   batched policy call per control step for 50 episodes), transfer cube with temporal ensemble.

``--tiny`` runs every step at toy size so that the test suite runs the script end to end on the CPU (``--device
cpu``) in seconds: a GPU lent for minutes is not lost to a bug in it. Toy size: a D 32 model, 24x32 images, one
timed step per cell, one training step per row, one 5-step episode per task and mode, lockstep at G = 1 and
G = 4 over 6 episodes (a full group and a padded one), and ``torch.compile`` with dynamo's ``eager`` backend
(the model's graph capture, where model code breaks, without AOT autograd's and inductor's minutes of tracing
and code generation on a CPU: 21 s for the first row against 75 s with ``aot_eager``) of MAE-ACT's row only
(the script's compile path once; the graph capture is most of the check's time).
``--data-root`` uses collected episodes instead of collecting them (the rows' tasks as ``sim_<task>_scripted``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

import maeact
from maeact.config import RecipeConfig, load_recipe
from maeact.data.collect import collect
from maeact.evaluation import evaluate
from maeact.training import train

PAPER_ROWS = ("act_separate_transfer_cube", "mae_act_ukh")
"""The reference ACT and MAE-ACT U+K+H recipes at paper scale."""
SPEED_MODES = (("fp32", False, False), ("bf16", True, False), ("bf16 + compile", True, True))
TINY = ["model.hidden_dim=32", "model.ff_dim=64", "model.enc_layers=1", "model.cvae_layers=1", "model.chunk_size=10"]
"""--tiny: a toy-size model of each row."""


def speed_table(
    device: str, steps: int, out: Path, image_hw=(480, 640), overrides=(), batch_size: int = 8, tiny: bool = False
) -> dict:
    """Training step, peak memory and batch-1 inference of both paper-scale rows in each precision mode; the
    compiled step against the eager one of its precision."""
    from bench.policy import infer_fn, make_batch, timed, train_step_fn
    from maeact.modules import build_policy

    rows = {}
    print("| row | mode | train step (ms) | vs eager | peak memory (GiB) | inference, batch 1 (ms) |")
    print("| --- | --- | --- | --- | --- | --- |")
    backend = "eager" if tiny else "inductor"
    warmup, infer_iters = (1, 1) if tiny else (3, 30)
    for name in PAPER_ROWS:
        recipe: RecipeConfig = load_recipe(name, list(overrides))
        eager_ms: dict[bool, float] = {}
        modes = SPEED_MODES if not tiny or name == PAPER_ROWS[-1] else SPEED_MODES[:-1]
        for mode, amp, compiled in modes:
            torch.manual_seed(0)
            policy = build_policy(recipe.model).to(device).train()
            policy = policy.to(memory_format=torch.channels_last)
            if compiled:
                for module in policy.modules():
                    if hasattr(module, "module") and isinstance(module.module, torch.nn.Module):
                        module.module.compile(backend=backend)
            cuda = device.startswith("cuda")
            if cuda:
                torch.cuda.reset_peak_memory_stats()
            batch = make_batch(recipe.model, batch_size, image_hw, True, device, channels_last=True)
            step = timed(train_step_fn(policy, batch, amp=amp), steps, warmup + compiled, device)
            peak = torch.cuda.max_memory_allocated() / 2**30 if cuda else float("nan")
            policy.eval()
            single = make_batch(recipe.model, 1, image_hw, False, device, channels_last=True)
            infer = timed(infer_fn(policy, single, amp=amp), infer_iters, warmup + compiled, device)
            eager_ms.setdefault(amp, 1e3 * step)  # the eager step comes first in SPEED_MODES
            speedup = eager_ms[amp] / (1e3 * step)
            rows[f"{name} {mode}"] = {"train_step_ms": 1e3 * step, "vs_eager": speedup, "peak_gib": peak,
                                      "inference_ms": 1e3 * infer}  # fmt: skip
            print(f"| {name} | {mode} | {1e3 * step:.1f} | {speedup:.2f}x | {peak:.2f} | {1e3 * infer:.2f} |",
                  flush=True)  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    name = torch.cuda.get_device_name(0) if device.startswith("cuda") else device
    report = {"device": name, "image_hw": list(image_hw), "compile_backend": backend, "rows": rows}
    (out / "speed.json").write_text(json.dumps(report, indent=2) + "\n")
    return rows


def lockstep_rates(
    ckpt: Path, out: Path, max_steps: int | None, groups=(1, 50), episodes: int = 50, device: str = "cpu"
) -> dict[int, float]:
    """Episodes per minute of ``ckpt`` on the same transfer-cube episodes (TE) at each group size G, the policy
    on ``device``."""
    rates = {}
    for group in groups:
        t0 = time.perf_counter()
        evaluate(ckpt, tasks=["transfer_cube"], episodes=episodes, seeds=1, temporal_ensemble="on", device=device,
                 max_steps=max_steps, group=group, out=out / f"lockstep_g{group}", progress=False)  # fmt: skip
        rates[group] = 60 * episodes / (time.perf_counter() - t0)
        print(f"lockstep G = {group}: {rates[group]:.1f} episodes/min", flush=True)
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--out", type=Path, default=Path("results/gpu-check"))
    parser.add_argument("--workers", type=int, default=8)
    parser.add_argument("--speed-steps", type=int, default=20, help="timed training steps per speed-table cell")
    parser.add_argument("--speed-only", action="store_true", help="the speed table only")
    parser.add_argument("--device", default="cuda", help="cuda (default) or cpu (with --tiny: the test suite's run)")
    parser.add_argument("--tiny", action="store_true", help="every step at toy size (see above)")
    parser.add_argument("--data-root", type=Path, default=None, help="collected episodes to use instead of collecting")
    args = parser.parse_args()
    cuda = args.device.startswith("cuda")
    if cuda and not torch.cuda.is_available():
        raise SystemExit("error: no CUDA device; run this on a GPU machine (or --device cpu --tiny)")
    if not cuda and not args.tiny:
        raise SystemExit("error: --device cpu is for the --tiny check (the paper-scale run needs a GPU)")
    overrides = TINY if args.tiny else []
    if args.tiny:  # toy shapes, one timed step a cell, compile's aot_eager backend
        speed_table(args.device, 1, args.out, (24, 32), overrides, batch_size=2, tiny=True)
    else:
        speed_table(args.device, args.speed_steps, args.out)
    if args.speed_only:
        return
    data = args.data_root or args.out / "data"
    rows = PAPER_ROWS
    tasks = dict.fromkeys(t for row in rows for t in load_recipe(row).data.tasks)  # the rows' tasks, in order
    if args.data_root is None:
        size = (24, 32) if args.tiny else (480, 640)
        for task in tasks:
            collect(task, 3, data / f"sim_{task}_scripted", workers=args.workers, shadows=False, image_size=size)
    device = torch.cuda.get_device_name(0) if cuda else args.device
    report = {"gpu": device, "maeact_version": maeact.__version__, "tiny": args.tiny, "rows": {}}
    steps, max_steps = (1, 5) if args.tiny else (args.steps, None)
    for name in rows:
        recipe = load_recipe(name, [f"data.root={data}", f"out={args.out / name}", f"train.steps={steps}",
                                    f"train.device={args.device}", "train.val_every=100", "train.ckpt_every=100",
                                    "data.val_fraction=0.34", f"data.cache_dir={args.out / 'cache'}",
                                    *overrides])  # fmt: skip
        if cuda:
            torch.cuda.reset_peak_memory_stats()
        t0 = time.perf_counter()
        run = train(recipe, progress=not args.tiny)
        wall = time.perf_counter() - t0
        samples = (run / "metrics" / "scalars" / "train" / "samples_per_s.csv").read_text().split()
        rates = sorted(float(line.split(",")[1]) for line in samples)
        ev = evaluate(run / "best.pt", episodes=1 if args.tiny else 2, seeds=1, workers=args.workers,
                      max_steps=max_steps, out=run / "eval", progress=False)  # fmt: skip
        report["rows"][name] = {
            "steps": steps,
            "train_wall_s": wall,
            "median_samples_per_s": rates[len(rates) // 2] if rates else None,
            "peak_gpu_memory_gib": torch.cuda.max_memory_allocated() / 2**30 if cuda else None,
            "eval_summary": ev["summary"],
        }
        print(name, json.dumps({k: v for k, v in report["rows"][name].items() if k != "eval_summary"}))
    first = args.out / rows[0] / "best.pt"
    groups, episodes = ((1, 4), 6) if args.tiny else ((1, 50), 50)
    report["lockstep_episodes_per_min"] = lockstep_rates(first, args.out, max_steps, groups, episodes, args.device)
    (args.out / "gpu_check.json").write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
