"""Evaluation throughput: episodes per minute with 1 and 2 workers, at 480x640 (images) and at the mini size,
and where one worker's time goes.

    .venv/bin/python -m bench.eval [--episodes 4] [--breakdown-episodes 2] [--data-root data] [--cases 0 1 2]
    .venv/bin/python -m bench.eval --breakdown-only --breakdown-episodes 2
    .venv/bin/python -m bench.eval --breakdown-only --cases 2 --chunked [--render-every-step] --data-root <images>
    .venv/bin/python -m bench.eval --lockstep 4 8 16 [--lockstep-cases 0 1] [--episodes 16]
    .venv/bin/python -m bench.eval --lockstep 8 --episodes 8 --lockstep-cases 2 --data-root <120x160 images>

``--lockstep G ...`` runs, per case of LOCKSTEP_CASES, the same checkpoint on the same episodes (transfer cube,
temporal ensemble, one worker, one torch thread) at batch 1 and in lockstep groups of each G, side by side in one
run, and prints episodes per minute and the ratio to batch 1; the default G (`maeact.evaluation.DEFAULT_GROUP`)
is the G whose worst ratio over the cases is the best (a larger G pads more episodes and can lose to cache). It
then prints where the time of those same episodes went (timed by part, as the breakdown below, per episode step)
against the render + physics floor. The image case (2: 60x80 rendered at 120x160, no shadows) needs episodes
collected with the top camera (``--data-root``, e.g. ``maeact collect --task transfer_cube --episodes 4
--image-size 120x160 --no-shadows --out <root>/sim_transfer_cube_scripted``).

The breakdown runs one worker in this process with timers around render, image resize, the policy network,
the executor's own work (temporal ensemble / chunk queue), physics and the Rerun recording; "other" is the rest
of the episode's wall time (env and TensorDict plumbing, processor, bookkeeping). The floor is render + policy
+ physics of the same configuration measured ALONE (a loop of each, same sizes); "of floor" is floor / actual
(a step of the temporal ensemble's: not shown for ``--chunked``).
"policy after render" times the same policy call when each one follows a render (as in an episode), which
tells the cost of sharing the caches with the software renderer from the cost of our own plumbing.
Rollouts use the evaluation's default inference settings (`maeact eval --amp/--channels-last auto`).

Each case builds an UNTRAINED checkpoint of a recipe (real network, statistics from the real episodes), then
times `maeact.evaluation.evaluate` on full 400-step episodes of transfer cube with temporal ensemble (the costly
mode: a policy query every step), or with ``--chunked`` without it (a query per chunk; only the observations the
policy reads are rendered, ``--render-every-step`` renders the others too, as rollouts did before). Image cases
render the top camera at 480x640 like the collected data and resize to the recipe's input size. Run it alone: the
cores are what is measured.
"""

from __future__ import annotations

import argparse
import contextlib
import tempfile
import time
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch

import maeact  # noqa: F401  (before tensordict/dm_control: preloads triton ahead of EGL)
from bench.train import D128
from maeact.checkpoint import save_checkpoint
from maeact.config import RecipeConfig, load_recipe
from maeact.data.dataset import TaskDatasets
from maeact.data.hdf5 import EpisodeFileError
from maeact.evaluation import evaluate
from maeact.evaluation.driver import inference_settings
from maeact.evaluation.rollout import worker
from maeact.modules import build_policy

CASES = (  # name, recipe, render size, recipe overrides
    ("mini state-only D 128 (no rendering)", "mini/act_separate_transfer_cube", (480, 640), D128),
    ("mini images 60x80, rendered at 480x640", "mini/act_separate_transfer_cube_images", (480, 640), ()),
    ("mini images 60x80, rendered at 120x160", "mini/act_separate_transfer_cube_images", (120, 160), ()),
    ("six-task MAE-ACT U+K+H D 256 (no rendering)", "mini/mae_act_ukh_detach_six", (480, 640), ()),
)


LOCKSTEP_CASES = (  # name, recipe, overrides, render size (None: no camera)
    ("six-task MAE-ACT U+K+H D 256, state-only, TE", "mini/mae_act_ukh_six", (), None),
    ("two-task ACT (Unified) D 256, state-only, TE", "mini/act_unified", (), None),
    ("60x80 image ACT, rendered at 120x160, TE", "mini/act_separate_transfer_cube_images", (), (120, 160)),
)
PARTS = ("render", "resize/normalise", "policy", "ensemble", "physics", "recording", "other")
"""The breakdown's columns (see the module docstring)."""


def untrained_checkpoint(
    recipe_name: str, data_root: str, folder: Path, overrides: tuple[str, ...] = ()
) -> tuple[Path, RecipeConfig]:
    """An untrained checkpoint of the recipe (and the recipe it holds, so callers need not read it back)."""
    recipe = load_recipe(recipe_name, [f"data.root={data_root}", f"data.cache_dir={folder / 'cache'}",
                                       "data.max_episodes=4", *overrides])  # fmt: skip
    ds = TaskDatasets.build(recipe.data, chunk_size=recipe.model.chunk_size, observation=recipe.model.observation,
                            progress=False)  # fmt: skip
    torch.manual_seed(0)
    path = save_checkpoint(
        folder / "best.pt", recipe=recipe, policy=build_policy(recipe.model), processor=ds.processor, step=0
    )
    return path, recipe


class StepTimers:
    """Wall time spent inside chosen functions while active (inclusive; nested timers are subtracted later)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)

    @contextlib.contextmanager
    def around(self, owner, attr: str, name: str) -> Iterator[None]:
        original = getattr(owner, attr)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds[name] += time.perf_counter() - start

        setattr(owner, attr, timed)
        try:
            yield
        finally:
            setattr(owner, attr, original)


@contextlib.contextmanager
def timed_parts(timers: StepTimers) -> Iterator[None]:
    """Timers around each part of an episode's step, in this process (inline evaluation, one worker)."""
    import maeact.deploy
    import maeact.envs.sim
    import maeact.modules.executors
    import maeact.processor
    import maeact.recording.writer

    patches = [
        (maeact.envs.sim.Sim, "render", "render"),
        (maeact.envs.sim, "step_physics", "physics"),
        (maeact.processor.PolicyProcessor, "observation_for", "resize/normalise"),  # batch 1
        (maeact.processor.PolicyProcessor, "observations_for", "resize/normalise"),  # a lockstep group at once
        (maeact.deploy.PolicyTap, "forward", "policy"),
        (maeact.modules.executors.TemporalEnsemble, "forward", "executor"),
        (maeact.modules.executors.ChunkExecutor, "forward", "executor"),
        (maeact.recording.writer, "log_episode", "recording"),
    ]
    with contextlib.ExitStack() as stack:
        for owner, attr, name in patches:
            if hasattr(owner, attr):
                stack.enter_context(timers.around(owner, attr, name))
        yield


def parts_ms(timers: StepTimers, wall: float, steps: int) -> dict[str, float]:
    """Milliseconds per episode step by part; the executor's own share is the ensemble (its time less the
    policy's); "other" is the rest of the wall time."""
    ms = {k: 1e3 * v / steps for k, v in timers.seconds.items()}
    ms["ensemble"] = ms.pop("executor", 0.0) - ms.get("policy", 0.0)
    ms["other"] = 1e3 * wall / steps - sum(ms.values())
    ms["total"] = 1e3 * wall / steps
    return ms


def breakdown(
    ckpt: Path, recipe: RecipeConfig, render: tuple[int, int], episodes: int, record: bool, temporal_ensemble: bool
) -> dict[str, float]:
    """Milliseconds per control step by component for `episodes` episodes in this process (one worker)."""
    from maeact.evaluation.rollout import EpisodeJob, RolloutWorker

    timers, worker, steps = StepTimers(), RolloutWorker(), 0
    fast = inference_settings(recipe, "auto", "auto")
    with timed_parts(timers):
        start = time.perf_counter()
        for i in range(episodes):
            job = EpisodeJob(str(ckpt), "transfer_cube", 100000, i, temporal_ensemble, render, False, record=record,
                             **fast)  # fmt: skip
            steps += worker.run(job).steps
        wall = time.perf_counter() - start
    ms = parts_ms(timers, wall, steps)
    alone = floor_ms(ckpt, render, worker, fast)
    ms["floor"] = alone["render"] + alone["physics"] + alone["policy"]
    ms["policy after render"] = alone["policy after render"]
    return ms


def floor_ms(ckpt: Path, render: tuple[int, int], worker, fast: dict[str, bool], n: int = 100) -> dict[str, float]:
    """render, physics and the batch-1 policy of the configuration, each measured alone (ms per control step),
    and the policy's time when each call follows a render."""
    from tensordict import TensorDict

    from maeact.deploy import DeployedPolicy
    from maeact.envs.aloha import INIT_ENV_STATE_KEY
    from maeact.envs.assets import step_physics
    from maeact.envs.render import DEFAULT_MULTISAMPLE
    from maeact.envs.tasks import get_task

    policy, recipe, processor = worker.policy(str(ckpt), fast["channels_last"])
    cameras = tuple(recipe.model.cameras) if recipe.model.observation == "images" else ()
    env = worker.env("transfer_cube", cameras, render, False, DEFAULT_MULTISAMPLE, None)  # as the episodes render
    start_state = get_task("transfer_cube").sample_objects(np.random.default_rng(0))
    td = env.reset(TensorDict({INIT_ENV_STATE_KEY: torch.as_tensor(start_state)}, []))
    sim = env.sim
    t0 = time.perf_counter()
    for _ in range(n):
        for cam in sim.cameras:
            sim.render(cam)
    render_s = time.perf_counter() - t0
    ctrl = sim.physics.data.ctrl.copy()
    t0 = time.perf_counter()
    for _ in range(n):
        step_physics(sim.physics, ctrl)
    physics_s = time.perf_counter() - t0
    deployed = DeployedPolicy(policy, recipe, processor, "transfer_cube", temporal_ensemble=True, **fast)
    obs = deployed.policy_input(td)
    obs["is_init"] = torch.tensor([[True]])
    with torch.no_grad():
        deployed.tap(obs.clone())
        t0 = time.perf_counter()
        for _ in range(n):
            deployed.tap(obs.clone())
        policy_s = time.perf_counter() - t0
        after_render_s = 0.0
        for _ in range(n):
            for cam in sim.cameras:
                sim.render(cam)
            t0 = time.perf_counter()
            deployed.tap(obs.clone())
            after_render_s += time.perf_counter() - t0
    seconds = {"render": render_s, "physics": physics_s, "policy": policy_s, "policy after render": after_render_s}
    return {k: 1e3 * v / n for k, v in seconds.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=4, help="episodes per worker count (throughput table)")
    parser.add_argument("--breakdown-episodes", type=int, default=2, help="episodes of the one-worker breakdown")
    case_list = "; ".join(f"{i} {c[0]}" for i, c in enumerate(CASES))
    parser.add_argument("--cases", type=int, nargs="+", default=list(range(len(CASES))), help=f"by index: {case_list}")
    parser.add_argument("--data-root", default="data")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--breakdown-only", action="store_true", help="skip the episodes/min table")
    parser.add_argument("--record", action="store_true", help="record each breakdown episode into Rerun")
    parser.add_argument("--chunked", action="store_true", help="without temporal ensemble (a query per chunk)")
    parser.add_argument(
        "--render-every-step",
        action="store_true",
        help="with --breakdown-only: render the observations the policy does not read too (as before)",
    )
    parser.add_argument("--lockstep", type=int, nargs="+", default=None, help="group sizes G against batch 1")
    lock_list = "; ".join(f"{i} {c[0]}" for i, c in enumerate(LOCKSTEP_CASES))
    parser.add_argument("--lockstep-cases", type=int, nargs="+", default=list(range(len(LOCKSTEP_CASES))),
                        help=f"with --lockstep, by index: {lock_list}")  # fmt: skip
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.lockstep:
        lockstep_table(args)
        return
    if args.render_every_step and not args.breakdown_only:
        parser.error("--render-every-step changes this process, not the evaluation workers: add --breakdown-only")
    if args.render_every_step:  # every observation read: the rollout renders, and prepares, each one
        import maeact.deploy

        maeact.deploy.DeployedPolicy.queries_next = lambda self: True
    mode = "chunked" if args.chunked else "TE"
    if args.render_every_step:
        mode += ", every step rendered"
    print(f"mode: {mode}")
    parts = PARTS
    print(f"| case (1 worker, ms per control step) | {' | '.join(parts)} | total | floor | of floor "
          "| policy after render |")  # fmt: skip
    print("| --- |" + " --- |" * (len(parts) + 4))
    throughput: list[str] = []  # the episodes/min rows, printed after the breakdown table
    for name, recipe, render, overrides in (CASES[i] for i in args.cases):
        with tempfile.TemporaryDirectory() as tmp:
            try:  # one checkpoint per case, shared by both tables
                ckpt, config = untrained_checkpoint(recipe, args.data_root, Path(tmp), overrides)
            except EpisodeFileError as e:  # e.g. a dataset collected without cameras
                print(f"| {name} | skipped: {e} (e.g. `maeact collect --task transfer_cube --episodes 4 --out "
                      f"<root>/sim_transfer_cube_scripted` and --data-root <root>) |")  # fmt: skip
                continue
            ms = breakdown(ckpt, config, render, args.breakdown_episodes, args.record, not args.chunked)
            cells = " | ".join(f"{ms.get(p, 0.0):.1f}" for p in parts)
            floor = "- | -" if args.chunked else f"{ms['floor']:.1f} | {ms['floor'] / ms['total']:.0%}"  # a TE floor
            print(f"| {name} | {cells} | {ms['total']:.1f} | {floor} | {ms['policy after render']:.1f} |", flush=True)
            if not args.breakdown_only:
                throughput += episodes_per_minute(name, ckpt, render, args.episodes, args.workers, Path(tmp),
                                                  temporal_ensemble="off" if args.chunked else "on")  # fmt: skip
    if throughput:
        print()
        print("| case | workers | episodes | wall s | episodes/min | speed-up |")
        print("| --- | --- | --- | --- | --- | --- |")
        print("\n".join(throughput))


def lockstep_table(args: argparse.Namespace) -> None:
    """Batch 1 and lockstep groups of each G on the same checkpoint and episodes; the ratios; the chosen G; and
    where the time of those same episodes went (inline, timed by part) against the render + physics floor."""
    sizes = sorted(set(args.lockstep))
    episodes = max(args.episodes, *sizes)
    print(f"lockstep vs batch 1: {episodes} full episodes of transfer cube, TE, 1 worker, 1 torch thread")
    print("| case | G | wall s | episodes/min | vs batch 1 |")
    print("| --- | --- | --- | --- | --- |")
    ratios: dict[str, dict[int, float]] = {}
    parts: list[str] = []
    for name, recipe_name, overrides, render in (LOCKSTEP_CASES[i] for i in args.lockstep_cases):
        with tempfile.TemporaryDirectory() as tmp:
            ckpt, recipe = untrained_checkpoint(recipe_name, args.data_root, Path(tmp), overrides)
            base = None
            view = {"render_size": render, "shadows": False} if render else {}
            for size in [1, *sizes]:
                timers = StepTimers()
                with timed_parts(timers):
                    t0 = time.perf_counter()
                    report = evaluate(ckpt, tasks=["transfer_cube"], episodes=episodes, seeds=1, group=size,
                                      temporal_ensemble="on", out=Path(tmp) / f"g{size}", progress=False,
                                      **view)  # fmt: skip
                    wall = time.perf_counter() - t0
                rate = 60 * episodes / wall
                base = base or rate
                ratios.setdefault(name, {})[size] = rate / base
                print(f"| {name} | {size} | {wall:.1f} | {rate:.2f} | {rate / base:.2f}x |", flush=True)
                ms = parts_ms(timers, wall, sum(e["steps"] for e in report["episodes"]))
                cells = " | ".join(f"{ms.get(p, 0.0):.1f}" for p in PARTS)
                parts.append(f"| {name} | {size} | {cells} | {ms['total']:.1f} | FLOOR |")
            alone = floor_ms(ckpt, render or (480, 640), worker(), inference_settings(recipe, "auto", "auto"))
            floor = alone["render"] + alone["physics"]
            parts = [p.replace("FLOOR", f"{floor:.1f} | {floor / float(p.split('|')[-3]):.0%}") for p in parts]
    worst = {g: min(case[g] for case in ratios.values()) for g in sizes}
    chosen = max(worst, key=worst.get)
    print(f"\nchosen default G: {chosen} (the best worst case over the cases: {worst[chosen]:.2f}x)")
    print("\nwhere the time of those episodes went (inline, ms per episode step: a group's render and physics are "
          "G renders and G physics steps, its policy, resize/normalise and ensemble one call for the G episodes); "
          "floor: render + physics, each measured alone; of floor: floor / total")  # fmt: skip
    print(f"| case | G | {' | '.join(PARTS)} | total | floor | of floor |")
    print("| --- | --- |" + " --- |" * (len(PARTS) + 3))
    print("\n".join(parts))


def episodes_per_minute(
    name: str,
    ckpt: Path,
    render: tuple[int, int],
    episodes: int,
    workers: list[int],
    tmp: Path,
    temporal_ensemble: str = "on",
) -> list[str]:
    """One table row per worker count: `evaluate` on `episodes` episodes of transfer cube (temporal ensemble "on"
    or "off"); the speed-up is against the first worker count."""
    rows, base = [], None
    for n in workers:
        t0 = time.perf_counter()
        evaluate(ckpt, tasks=["transfer_cube"], episodes=episodes, seeds=1, temporal_ensemble=temporal_ensemble,
                 workers=n, render_size=render, shadows=False, out=tmp / f"ev{n}", progress=False)  # fmt: skip
        wall = time.perf_counter() - t0
        rate = 60 * episodes / wall
        base = base or rate
        rows.append(f"| {name} | {n} | {episodes} | {wall:.1f} | {rate:.2f} | {rate / base:.2f}x |")
    return rows


if __name__ == "__main__":
    main()
