"""What watching a run costs: a real selection rollout with and without its recording (``train.rerun=file``).

    .venv/bin/python -m bench.watch --ckpt runs/<run>/best_success.pt [--episodes 10] [--repeats 3]

The rollout is the training's own (`maeact.training.selection`: the selection seeds, temporal ensemble, lockstep
groups of G = 8, inline on one thread as a one-thread run plays them). "recorded" records its first episode per
task into a `RunRecording` as a training run does: the episode's trace (qpos, actions, rewards, beliefs, the
frames an image policy sees), its logging and the file's new segment (a ``rerun rrd merge``). Plain and recorded
rollouts alternate, so a neighbour's load falls on both; the overhead is the difference of the medians over
plain's. Both in CPU seconds (the process's threads, the renderer's included, and its finished children: the
``rerun rrd merge`` of a segment), which a neighbour's load does not inflate as it does wall time on a shared
2-core machine (wall figures are printed too); the recording's own part (logging + segment) is timed apart.
For a state-only policy a third case renders the recorded episode's top camera at ``--frames-size``
(``record_frames``): the cost that keeps frames out of state-only recordings.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import maeact  # noqa: F401  (sets MUJOCO_GL before dm_control loads)
from maeact.evaluation import SELECTION_SEED_BASE, EvalProtocol, evaluate
from maeact.evaluation.driver import load_checked
from maeact.recording.run_recording import RunRecording


def cpu_s() -> float:
    """CPU seconds of this process and of its children that have ended."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def rollout(ckpt: str, protocol: EvalProtocol, out: Path, recording: RunRecording | None, *, frames: bool,
            step: int) -> tuple[float, float, float]:  # fmt: skip
    """(CPU seconds of the selection rollout, of which inside the recording, wall seconds of the rollout)."""
    inside = [0.0]

    def record(results: list) -> None:
        t0 = cpu_s()
        assert recording is not None
        recording.log_selection(step, results, list(protocol.tasks or ()))
        inside[0] += cpu_s() - t0

    t0, w0 = cpu_s(), time.perf_counter()
    evaluate(ckpt, protocol, out=out, progress=False, resume=False, record=1 if recording else 0,
             record_frames=frames, on_recorded=record if recording else None)  # fmt: skip
    return cpu_s() - t0, inside[0], time.perf_counter() - w0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ckpt", required=True)
    parser.add_argument("--episodes", type=int, default=10, help="selection episodes per task (train.eval_episodes)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--frames-size", default="120x160", help="HxW of a state-only policy's recorded frames")
    parser.add_argument("--frames-repeats", type=int, default=1, help="state-only frames case runs (0: skip)")
    args = parser.parse_args()
    _, recipe, _ = load_checked(args.ckpt)
    tasks = tuple(recipe.data.tasks)
    protocol = EvalProtocol(episodes=args.episodes, seeds=1, seed_base=SELECTION_SEED_BASE, temporal_ensemble="on",
                            tasks=tasks)  # fmt: skip
    state_only = recipe.model.observation != "images"
    work = Path(tempfile.mkdtemp(prefix="bench-watch-"))
    ckpt = str(shutil.copy(args.ckpt, work / "ckpt.pt"))
    recording = RunRecording(work / "run", total_steps=args.repeats * 1000)
    cases: dict[str, list[float]] = {"plain": [], "recorded": [], "inside": [], "wall plain": [], "wall recorded": []}
    frames_case = state_only and args.frames_repeats > 0
    if frames_case:
        h, w = (int(x) for x in args.frames_size.split("x"))
        framed = EvalProtocol.of(protocol, render_size=(h, w), shadows=False)
        frames_rec = RunRecording(work / "run_frames", total_steps=args.repeats * 1000)
    print(f"checkpoint {args.ckpt}: {recipe.name}, {recipe.model.observation}, tasks {list(tasks)}")
    print(f"selection rollout: {args.episodes} episodes a task, TE, G {protocol.group}, one thread, inline; "
          "CPU seconds of the process (wall in brackets)")  # fmt: skip
    for k in range(args.repeats):
        cpu, _, wall = rollout(ckpt, protocol, work / f"plain_{k}", None, frames=False, step=k)
        cases["plain"].append(cpu)
        cases["wall plain"].append(wall)
        cpu, inside, wall = rollout(ckpt, protocol, work / f"rec_{k}", recording, frames=False, step=(k + 1) * 1000)
        cases["recorded"].append(cpu)
        cases["inside"].append(inside)
        cases["wall recorded"].append(wall)
        print(f"repeat {k}: plain {cases['plain'][-1]:.2f} s ({cases['wall plain'][-1]:.1f}), recorded {cpu:.2f} s "
              f"({wall:.1f}), the recording itself {inside:.3f} s", flush=True)  # fmt: skip
    recording.close()
    med = {name: statistics.median(values) for name, values in cases.items()}
    plain = med["plain"]
    share = 100 * med["inside"] / plain
    print(f"median plain {plain:.2f} s, recorded {med['recorded']:.2f} s: overhead "
          f"{100 * (med['recorded'] - plain) / plain:+.1f}%, of which the recording itself {med['inside']:.3f} s = "
          f"{share:.2f}% (wall {med['wall plain']:.1f} vs {med['wall recorded']:.1f} s)")  # fmt: skip
    for k in range(args.frames_repeats if frames_case else 0):
        cpu, inside, wall = rollout(ckpt, framed, work / f"frames_{k}", frames_rec, frames=True, step=(k + 1) * 1000)
        print(f"state-only, recorded with a {args.frames_size} top-camera frame a control step: {cpu:.2f} s "
              f"({wall:.1f}): overhead {100 * (cpu - plain) / plain:+.1f}% over the median plain, the recording itself "
              f"{inside:.3f} s", flush=True)  # fmt: skip
    if frames_case:
        frames_rec.close()
    size = recording.path.stat().st_size / 1e6
    print(f"recording: {recording.path.name} {size:.2f} MB after {args.repeats} selection points x {len(tasks)} tasks")
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
