"""Planning an evaluation: its episode jobs, the lockstep groups they are played in, a shard's share of them.

Jobs are listed task by task, mode by mode, seed group by seed group, episode by episode (the report's order).
Each (task, mode) block of n jobs is cut by index into the fewest groups of at most G, ceil(n / G), each as full as
that allows: groups of ceil(n / ceil(n / G)) consecutive jobs. A selection rollout's 10 episodes a task at G 8 are
two groups of 5, not 8 and 2 padded to 8 (16 episodes' work for 10); 100 at G 8 stay 12 of 8 and one of 4. The
last group of a block may hold fewer and is padded at run time with throw-away repeats
(`maeact.evaluation.lockstep`), so every policy call of a block has the same batch shape. Groups are formed from
the whole evaluation before any shard or worker sees them, and a shard
takes every n-th group: an episode always shares its group, at the same place, with the same episodes, so its
trajectory (and the report) is the same for any number of workers and any shard split.
"""

from __future__ import annotations

from dataclasses import dataclass

from maeact.evaluation.protocol import EvalProtocol
from maeact.evaluation.rollout import EpisodeJob


@dataclass(frozen=True)
class EpisodeGroup:
    """Up to ``size`` jobs of one task and mode, played in lockstep through one policy call per control step."""

    jobs: tuple[EpisodeJob, ...]
    size: int
    """G: the batch every policy call has (``len(jobs)`` real episodes, the rest throw-away repeats)."""


def plan_jobs(
    ckpt: str, protocol: EvalProtocol, processor, record: int = 0, record_frames: bool = True
) -> list[EpisodeJob]:
    """Every episode job of a resolved ``protocol`` (`EvalProtocol.resolved`), in report order; the first
    ``record`` episodes of each task's first mode and seed group are recorded (a state-only policy's with a
    rendered camera unless ``record_frames`` is false)."""
    modes, seeds = protocol.modes, protocol.seed_list
    execution = {True: {"ensemble_k": protocol.ensemble_k}, False: {"execute_steps": protocol.execute_steps}}
    oracle = {"task_oracle": True} if protocol.task_oracle else {}
    assert protocol.tasks is not None, "plan a resolved protocol"
    jobs = []
    for task in protocol.tasks:
        size, shade, samples = processor.render_settings(task)
        size = protocol.render_size or size
        shade = protocol.shadows if protocol.shadows is not None else shade
        for te in modes:
            for s in seeds:
                for i in range(protocol.episodes):
                    rec = te == modes[0] and s == seeds[0] and i < record
                    jobs.append(EpisodeJob(
                        ckpt, task, s, i, te, tuple(size), shade, protocol.max_steps, rec, amp=bool(protocol.amp),
                        channels_last=bool(protocol.channels_last), **execution[te], **oracle, multisample=samples,
                        record_frames=record_frames,
                    ))  # fmt: skip
    return jobs


def plan_groups(jobs: list[EpisodeJob], size: int) -> list[EpisodeGroup]:
    """``jobs`` cut into groups of at most ``size`` consecutive jobs of one task and mode, as few and as full as
    that allows (see the module docstring)."""
    groups: list[EpisodeGroup] = []
    block: list[EpisodeJob] = []
    for job in [*jobs, None]:
        if block and (job is None or (job.task, job.temporal_ensemble) != (block[0].task, block[0].temporal_ensemble)):
            even = -(-len(block) // -(-len(block) // size))  # ceil(n / ceil(n / G))
            groups += [EpisodeGroup(tuple(block[i : i + even]), even) for i in range(0, len(block), even)]
            block = []
        if job is not None:
            block.append(job)
    return groups


def shard_groups(groups: list[EpisodeGroup], shard: tuple[int, int] | None) -> list[EpisodeGroup]:
    """Shard ``i/n``'s groups: every n-th from the i-th (all of them without a shard); one-line errors."""
    if shard is None:
        return groups
    index, count = shard
    if not 0 <= index < count:
        raise ValueError(f"--shard must be i/n with 0 <= i < n, got {index}/{count}")
    if index >= len(groups):
        episodes = sum(len(g.jobs) for g in groups)
        what = "(tasks x modes x seeds x episodes)" if groups[0].size == 1 else f"in {len(groups)} lockstep groups"
        raise ValueError(
            f"--shard {index}/{count} holds no episode: this evaluation has {episodes} {what}, so use at most "
            f"{len(groups)} shards"
        )
    return groups[index::count]
