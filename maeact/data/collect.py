"""`maeact collect`: scripted demonstrations -> ACT episode files, in parallel, resumable, deterministic.

Two phases, both deterministic per episode seed (``seed + attempt``), so the result does not depend on the
number of workers:

1. Screen: run the end-effector script and the joint replay without rendering (~0.5 s an episode) for attempts
   0, 1, 2, ... until `episodes` good ones exist (or `episodes` attempts with ``keep_failed``).
2. Record: replay each selected episode again with the cameras on and write ``episode_{i}.hdf5`` atomically.
   Files already present with the right seed are skipped, so an interrupted run resumes.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import h5py
import mujoco
from tqdm.auto import tqdm

import maeact
from maeact.data.atomic import sweep_temp_files, write_json
from maeact.data.hdf5 import EpisodeFileError, episode_path, list_episodes, read_episode, write_episode
from maeact.data.meta import META_FILE, MetaFileError, read_meta
from maeact.data.scripted_episode import ScriptedDemo
from maeact.envs.assets import load_physics
from maeact.envs.render import DEFAULT_MULTISAMPLE
from maeact.envs.tasks import get_task
from maeact.folders import check_dataset_folder
from maeact.pool import spawn_pool

log = logging.getLogger(__name__)
MAX_SEED = 2**63 - 1
"""Episode seeds are stored as HDF5 64-bit integer attributes."""


class CollectError(RuntimeError):
    """Collection cannot go on; the message says why and what to do."""


@dataclass(frozen=True)
class CollectSettings:
    task: str
    seed: int
    image_size: tuple[int, int]
    cameras: tuple[str, ...]
    shadows: bool
    compression: str | None = "gzip"
    multisample: int = DEFAULT_MULTISAMPLE

    def as_json(self) -> dict:
        d = asdict(self)
        d["image_size"], d["cameras"] = list(self.image_size), list(self.cameras)
        return d


@dataclass(frozen=True)
class Attempt:
    seed: int
    ee_max_reward: int
    replay_max_reward: int
    goal: int
    """The task's top reward stage: an attempt succeeds when the joint replay reaches it."""

    @property
    def success(self) -> bool:
        return self.replay_max_reward >= self.goal

    @property
    def ee_success(self) -> bool:
        return self.ee_max_reward >= self.goal


@dataclass
class CollectReport:
    out: Path
    attempts: list[Attempt]
    kept: list[Attempt]
    written: int
    skipped: int

    @property
    def success_rate(self) -> float:
        return sum(a.success for a in self.attempts) / max(len(self.attempts), 1)

    def summary(self) -> str:
        ok = sum(a.success for a in self.attempts)
        ee_ok = sum(a.ee_success for a in self.attempts)
        return (
            f"scripted success {ok}/{len(self.attempts)} ({self.success_rate:.0%}; end-effector rollout "
            f"{ee_ok}/{len(self.attempts)}); {len(self.kept)} episodes in {self.out} "
            f"({self.written} written, {self.skipped} already present)"
        )


# -- worker side: one ScriptedDemo per process, built on first use ---------------------------------------------
_DEMO: dict[CollectSettings, ScriptedDemo] = {}


def _demo(settings: CollectSettings) -> ScriptedDemo:
    if settings not in _DEMO:
        _DEMO[settings] = ScriptedDemo(
            get_task(settings.task),
            cameras=settings.cameras,
            image_size=settings.image_size,
            shadows=settings.shadows,
            multisample=settings.multisample,
        )
    return _DEMO[settings]


def _screen(job: tuple[CollectSettings, int]) -> Attempt:
    settings, seed = job
    r = _demo(settings).run(seed, record=False)
    return Attempt(seed, r.ee_max_reward, r.replay_max_reward, r.goal)


def _record(job: tuple[CollectSettings, int, int, Path]) -> int:
    settings, index, seed, out = job
    r = _demo(settings).run(seed, record=True)
    assert r.episode is not None
    r.episode.attrs.update(
        task=settings.task,
        episode_seed=seed,
        success=r.success,
        replay_max_reward=r.replay_max_reward,
        ee_max_reward=r.ee_max_reward,
        maeact_version=maeact.__version__,
    )
    write_episode(episode_path(out, index), r.episode, compression=settings.compression)
    return index


def _map(fn, jobs: Sequence, pool) -> Iterator:
    if pool is None:
        return map(fn, jobs)
    return pool.imap(fn, jobs)


# -- driver ----------------------------------------------------------------------------------------------------
def _existing_seed(path: Path) -> int | None:
    """Seed of an intact episode file, or None when absent/corrupt (it will be rewritten)."""
    if not path.is_file():
        return None
    try:
        with h5py.File(path, "r") as f:
            seed = f.attrs.get("episode_seed")
        read_episode(path, load_images=False)
    except (EpisodeFileError, OSError):
        log.warning("%s is unreadable; recording it again", path)
        return None
    return None if seed is None else int(seed)


def _load_meta(out: Path, settings: CollectSettings) -> list[Attempt]:
    meta = read_meta(out)
    if meta is None:
        return []
    # a folder collected before the multisample setting existed was rendered with the scene's 4 samples
    if {"multisample": DEFAULT_MULTISAMPLE, **(meta.get("settings") or {})} != settings.as_json():
        if not list_episodes(out):  # a collection that failed before its first episode: nothing to keep
            log.info("%s holds no episode yet: collecting it with the new settings", out)
            return []
        raise CollectError(
            f"{out} holds episodes collected with other settings ({meta.get('settings')}); "
            "use another --out folder or delete this one"
        )
    goal = get_task(settings.task).max_reward  # folders written before attempts recorded their goal
    return [Attempt(**{"goal": goal, **a}) for a in meta.get("attempts", [])]


def check_renderer(model_file: str, size: tuple[int, int], multisample: int, shadows: bool) -> None:
    """Allocate the offscreen buffer the recording will draw into (~0.3 s), so that settings the renderer cannot
    take are refused before anything is written: an image too large for it (MuJoCo fails the allocation), or
    more samples per pixel than it draws (it silently draws fewer, and meta.json would record a lie)."""
    from dm_control import _render  # the GL context class dm_control's own Physics renders with

    height, width = size
    physics = load_physics(model_file, shadows=shadows, offscreen=size, multisample=multisample)
    # dm_control's context, not mujoco.GLContext: dm_control remembers which context is current, and a renderer
    # of this process (an earlier collection's) then drew into the probe's freed one. Its own surface is 1x1 (the
    # scene draws into MuJoCo's offscreen buffer): one of the image's size took minutes to allocate at 20000x20000
    gl = _render.Renderer(max_width=1, max_height=1)
    try:
        with gl.make_current():
            try:
                context = mujoco.MjrContext(physics.model.ptr, mujoco.mjtFontScale.mjFONTSCALE_150)
            except mujoco.FatalError as e:
                raise CollectError(
                    f"--image-size {height}x{width} at {multisample} samples per pixel is more than this renderer "
                    f"can allocate (MuJoCo: {e}); use a smaller --image-size, or fewer --multisample samples"
                ) from None
            drawn = context.offSamples
            context.free()
    finally:
        gl.free()
    if drawn < multisample:
        raise CollectError(
            f"--multisample {multisample}: this renderer draws at most {drawn} samples per pixel; use 0 to {drawn} "
            f"(the scene's default is {DEFAULT_MULTISAMPLE})"
        )


def _write_meta(out: Path, settings: CollectSettings, attempts: list[Attempt], kept: list[Attempt]) -> None:
    write_json(
        out / META_FILE,
        {
            "settings": settings.as_json(),
            "maeact_version": maeact.__version__,
            "mujoco_version": mujoco.__version__,
            "scripted_success": {
                "replay": sum(a.success for a in attempts),
                "end_effector": sum(a.ee_success for a in attempts),
                "attempts": len(attempts),
            },
            "episodes": [{"index": i, **asdict(a), "success": a.success} for i, a in enumerate(kept)],
            "attempts": [asdict(a) for a in attempts],
        },
    )


def _select(attempts: Iterable[Attempt], n: int, keep_failed: bool) -> list[Attempt]:
    chosen = [a for a in attempts if keep_failed or a.success]
    return chosen[:n]


def collected(task: str, episodes: int, out: str | Path, *, image_size: tuple[int, int] = (480, 640),
              cameras: Sequence[str] = ("top",), seed: int = 0, keep_failed: bool = False, shadows: bool = True,
              multisample: int = DEFAULT_MULTISAMPLE, compression: str | None = "gzip") -> bool:  # fmt: skip
    """Whether `collect` with these arguments would find nothing to do: its meta.json has these settings and
    enough good attempts, and every kept episode's file is intact with its seed. Reads the episodes' small
    arrays only (no physics, no rendering), so a study checks its data in-process instead of starting a
    collection per task on every launch; any doubt (other settings, a corrupt file) is False: `collect` decides."""
    out = Path(out)
    settings = CollectSettings(task, int(seed), (int(image_size[0]), int(image_size[1])), tuple(cameras), shadows,
                               compression, int(multisample))  # fmt: skip
    try:
        kept = _select(_load_meta(out, settings), episodes, keep_failed) if out.is_dir() else []
    except (CollectError, MetaFileError):
        return False
    return len(kept) == episodes and all(_existing_seed(episode_path(out, i)) == a.seed for i, a in enumerate(kept))


def collect(
    task: str,
    episodes: int,
    out: str | Path,
    *,
    image_size: tuple[int, int] = (480, 640),
    cameras: Sequence[str] = ("top",),
    workers: int = 1,
    seed: int = 0,
    keep_failed: bool = False,
    shadows: bool = True,
    multisample: int = DEFAULT_MULTISAMPLE,
    compression: str | None = "gzip",
    max_attempts: int | None = None,
    progress: bool = True,
    shard: tuple[int, int] | None = None,
) -> CollectReport:
    """Collect `episodes` scripted demonstrations of `task` into `out` (see the module docstring).

    Args:
        multisample: samples per pixel of the render (0: none, a 120x160 frame ~2x faster in software GL; the
            policy's evaluation renders as its data was, from meta.json).
        max_attempts: cap on screened episodes (default ``2 * episodes + 10``); fewer good ones is an error.
        shard: ``(i, n)``: screen every attempt (cheap, no rendering, so every shard agrees on which attempts
            become episode 0, 1, ...) but record only the episodes whose index is ``i`` modulo ``n``. The shards'
            files together (one shared folder, or copied into one) are the unsharded run's, byte for byte.
    """
    # Everything that can be checked is checked before the folder is touched: a folder left by a failed start
    # holds a meta.json of settings that never produced an episode.
    if shard is not None and not 0 <= shard[0] < shard[1]:
        raise CollectError(f"--shard must be i/n with 0 <= i < n, got {shard[0]}/{shard[1]}")
    spec = get_task(task)
    unknown = [c for c in cameras if c not in spec.cameras]
    if unknown:
        raise CollectError(f"unknown camera(s) {unknown}; available: {', '.join(spec.cameras)}")
    if episodes < 1:
        raise CollectError(f"--episodes must be >= 1, got {episodes}")
    cap = max_attempts or 2 * episodes + 10
    if not 0 <= seed <= MAX_SEED - (cap - 1):
        raise CollectError(
            f"--seed must be 0 to {MAX_SEED - (cap - 1)}, got {seed}: episode seeds run from it to seed+{cap - 1} "
            "(every attempt) and are stored as 64-bit integers"
        )
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CollectError(f"--out {out} is a file, not a folder: name a folder (e.g. data/sim_{task}_scripted)")
    check_dataset_folder(out, task)
    size = (int(image_size[0]), int(image_size[1]))
    if multisample < 0:
        raise CollectError(f"--multisample must be >= 0 samples per pixel, got {multisample}")
    if cameras:
        check_renderer(spec.model_file, size, int(multisample), shadows)
    out.mkdir(parents=True, exist_ok=True)
    sweep_temp_files(out)  # what a killed run's interrupted writes left
    settings = CollectSettings(task, int(seed), size, tuple(cameras), shadows, compression, int(multisample))
    attempts = _load_meta(out, settings)
    pool = spawn_pool(workers) if workers > 1 else None
    with pool or contextlib.nullcontext():  # leaving early (Ctrl-C, an error) terminates the workers
        screened = min(len(_select(attempts, episodes, keep_failed)), episodes)
        # no bar for a phase with nothing left to do (it would print a rate of episodes done in no time)
        bar = tqdm(total=episodes, desc=f"screen {task}", unit="ep", disable=not progress or screened == episodes)
        bar.update(screened)
        while len(_select(attempts, episodes, keep_failed)) < episodes and len(attempts) < cap:
            missing = episodes - len(_select(attempts, episodes, keep_failed))
            batch = min(cap - len(attempts), max(missing, workers))
            jobs = [(settings, seed + len(attempts) + i) for i in range(batch)]
            for attempt in _map(_screen, jobs, pool):
                attempts.append(attempt)
                if keep_failed or attempt.success:
                    bar.update(1)
        bar.close()
        kept = _select(attempts, episodes, keep_failed)
        _write_meta(out, settings, attempts, kept)
        if len(kept) < episodes:
            raise CollectError(
                f"only {len(kept)}/{len(attempts)} scripted {task} episodes succeeded (need {episodes}); "
                "raise --max-attempts, pass --keep-failed, or check the MuJoCo version (see README)"
            )
        mine = [(i, a) for i, a in enumerate(kept) if shard is None or i % shard[1] == shard[0]]
        todo = [(settings, i, a.seed, out) for i, a in mine if _existing_seed(episode_path(out, i)) != a.seed]
        skipped = len(mine) - len(todo)
        bar = tqdm(total=len(mine), initial=skipped, desc=f"record {task}", unit="ep", disable=not progress or not todo)
        for _ in _map(_record, todo, pool):
            bar.update(1)
        bar.close()
    return CollectReport(out, attempts, kept, len(todo), skipped)
