"""Collection throughput (episodes per minute) and env step rate, printed as a table.

    python -m bench.collect [--episodes 4] [--image-size 480x640] [--task transfer_cube]

Each configuration collects `--episodes` fresh scripted episodes (screen + record, top camera) into a temporary
folder. Run it alone: the machine's cores are the resource being measured.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import maeact  # noqa: F401  (sets MUJOCO_GL before dm_control loads)
from maeact.cli.args import image_size as _image_size
from maeact.data.collect import collect
from maeact.envs.aloha import AlohaEnv


def env_step_rate(task: str, steps: int = 400) -> tuple[float, float]:
    """Control steps per second of the TorchRL env and of the bare sim, no rendering."""
    env = AlohaEnv(task, cameras=[], seed=0)
    hold = env.reset()["observation", "qpos"]  # hold the start pose

    def policy(td):
        return td.set("action", hold)

    env.rollout(10, policy)
    t0 = time.perf_counter()
    env.rollout(steps, policy, break_when_any_done=False)
    torchrl_rate = steps / (time.perf_counter() - t0)
    sim, action = env.sim, hold.numpy()
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step(action)
    return torchrl_rate, steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="transfer_cube")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--image-size", type=_image_size, default=(480, 640))
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()

    torchrl_rate, sim_rate = env_step_rate(args.task)
    print(f"env step rate without rendering ({args.task}): AlohaEnv {torchrl_rate:.0f} steps/s, "
          f"bare sim {sim_rate:.0f} steps/s")  # fmt: skip
    h, w = args.image_size
    print("\n| task | image | shadows | workers | episodes | wall s | episodes/min |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    seed = 1000
    for shadows in (True, False):
        for workers in args.workers:
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                collect(args.task, args.episodes, Path(tmp), image_size=args.image_size, workers=workers,
                        seed=seed, shadows=shadows, progress=False)  # fmt: skip
                wall = time.perf_counter() - t0
            seed += 100
            print(f"| {args.task} | {h}x{w} | {'on' if shadows else 'off'} | {workers} | {args.episodes} | "
                  f"{wall:.1f} | {60 * args.episodes / wall:.2f} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
