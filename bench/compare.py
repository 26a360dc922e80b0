"""maeact vs LeRobot 0.4.4's ACT, side by side from one run: training step at two shapes, fp32 and our default.

    .venv/bin/python -m bench.compare                                   # both shapes, peer from /work/lerobot-venv
    .venv/bin/python -m bench.compare --shapes small --steps 10 --peer-python /path/to/venv/bin/python
    .venv/bin/python -m bench.compare --no-peer                          # our side only

Shapes (batch 8, one camera, chunk 100, one decoder layer: LeRobot's default): ``small`` 120x160 image, D 256,
FF 1024, 2+2 encoder layers; ``reference`` 480x640, D 512, FF 3200, 4+4. Both sides: ResNet18 from random init,
L1 + 10 KL, backward, AdamW, one torch thread (comparable on shared cores), median of ``--steps`` after a warm-up.
"default" is what ``maeact train`` does here with ``train.amp=auto train.channels_last=auto``. The peer runs in
its scratch venv (`bench/peer_lerobot.py`) in a subprocess; the table goes to stdout and, with ``--out``, a file.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
from pathlib import Path

import torch

import maeact  # noqa: F401  (before tensordict: preloads triton ahead of EGL)
from bench.peer_lerobot import BATCH, CHUNK, SHAPES  # the shapes are defined once, beside the peer
from bench.policy import make_batch, timed, train_step_fn  # bench/policy.py: the same step everywhere
from maeact.modules import ModelConfig, build_policy
from maeact.precision import resolve_amp, resolve_training_channels_last

DEFAULT_PEER = Path("/work/lerobot-venv/bin/python")


def our_step_time(shape: str, amp: bool, channels_last: bool, steps: int, warmup: int) -> float:
    """Median seconds of our training step at `shape` (bench/policy.py's step: the same loss as the peer's)."""
    h, w, dim, ff, enc, vae = SHAPES[shape]
    cfg = ModelConfig(hidden_dim=dim, ff_dim=ff, enc_layers=enc, cvae_layers=vae, decoder_layers=1, chunk_size=CHUNK)
    torch.manual_seed(0)
    policy = build_policy(cfg).train()
    if channels_last:
        policy = policy.to(memory_format=torch.channels_last)
    data = make_batch(cfg, BATCH, (h, w), True, "cpu", channels_last=channels_last)
    return timed(train_step_fn(policy, data, amp=amp), steps, warmup, "cpu")


def peer_step_times(python: Path, shapes: list[str], steps: int, warmup: int, threads: int) -> dict[str, dict]:
    script = Path(__file__).with_name("peer_lerobot.py")
    results = {}
    for shape in shapes:
        cmd = [str(python), str(script), "--shape", shape, "--steps", str(steps), "--warmup", str(warmup),
               "--threads", str(threads)]  # fmt: skip
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
        if done.returncode or not lines:
            raise SystemExit(f"error: the peer benchmark failed ({python}): {done.stderr.strip().splitlines()[-1:]}")
        results[shape] = json.loads(lines[-1])
    return results


def _seconds(value: float | None) -> str:
    return f"{value:.3f}" if value is not None else "-"


def _ratio(theirs: float | None, ours: float) -> str:
    """How many times faster than the peer (its time over ours)."""
    return f"{theirs / ours:.2f}x" if theirs is not None else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shapes", default="small,reference", help="comma list of: " + ", ".join(SHAPES))
    parser.add_argument("--steps", type=int, default=5, help="timed steps per case (after --warmup)")
    parser.add_argument("--warmup", type=int, default=1)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--peer-python", type=Path, default=Path(os.environ.get("MAEACT_LEROBOT_PYTHON", DEFAULT_PEER)))
    parser.add_argument("--no-peer", action="store_true", help="time our side only")
    parser.add_argument("--out", type=Path, default=None, help="also write the table (markdown) here")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    shapes = [s for s in args.shapes.split(",") if s]
    cpu = torch.device("cpu")
    amp = resolve_amp("auto", "images", cpu)
    channels_last = resolve_training_channels_last("auto", "images", cpu, amp)
    peer = {}
    if not args.no_peer:
        if not args.peer_python.is_file():
            raise SystemExit(f"error: no peer interpreter at {args.peer_python}; make the scratch venv "
                             "(bench/peer_lerobot.py says how) or pass --no-peer")  # fmt: skip
        peer = peer_step_times(args.peer_python, shapes, args.steps, args.warmup, args.threads)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    lines = [
        f"training step, batch {BATCH}, {args.threads} torch thread(s), median of {args.steps} after {args.warmup} "
        f"warm-up; load average {load}; maeact torch {torch.__version__}"
        + (f", LeRobot torch {next(iter(peer.values()))['torch']}" if peer else ""),
        f"maeact default here: amp={amp}, channels_last={channels_last} (train.amp/channels_last=auto)",
        "",
        "| shape | LeRobot fp32 (s) | maeact fp32 (s) | ratio | maeact default (s) | ratio |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    print("\n".join(lines), flush=True)
    for shape in shapes:
        fp32 = our_step_time(shape, False, False, args.steps, args.warmup)
        default = our_step_time(shape, amp, channels_last, args.steps, args.warmup)
        theirs = peer[shape]["step_s"] if shape in peer else None
        h, w, dim, ff, enc, vae = SHAPES[shape]
        cells = [f"{shape}: {h}x{w}, D {dim}, FF {ff}, {enc}+{vae} enc, 1 dec", _seconds(theirs), _seconds(fp32),
                 _ratio(theirs, fp32), _seconds(default), _ratio(theirs, default)]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
