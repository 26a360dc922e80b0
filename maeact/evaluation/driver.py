"""`maeact eval`: the paper's evaluation protocol on a checkpoint (docs/design.md, the evaluation protocol).

Episodes last 400 steps (no early stop); success = the task's top reward stage; return = sum of rewards. The
scene is rendered as the policy's training data was (the checkpoint's processor knows how), unless told
otherwise. What is played is an `EvalProtocol`; its episodes are planned into lockstep groups, the groups run
inline or in a pool of worker processes (results do not depend on the count), and the report is built last.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from maeact.data.atomic import write_json
from maeact.evaluation.journal import EpisodeJournal, exclusive_folder, job_key
from maeact.evaluation.lockstep import play_group
from maeact.evaluation.plan import EpisodeGroup, plan_groups, plan_jobs, shard_groups
from maeact.evaluation.protocol import EvalProtocol, device_type, inference_settings, oracle_check
from maeact.evaluation.report import build_report, checkpoint_hash, report_markdown
from maeact.evaluation.rollout import EpisodeResult, worker_init
from maeact.pool import imap_polling, spawn_pool

__all__ = ["EvalProtocol", "EvaluationStopped", "evaluate", "inference_settings", "oracle_check", "record_episode"]


def evaluate(
    ckpt: str | Path,
    protocol: EvalProtocol | None = None,
    *,
    workers: int = 1,
    device: str = "cpu",
    out: str | Path | None = None,
    record: int = 0,
    shard: tuple[int, int] | None = None,
    resume: bool = True,
    progress: bool = True,
    stop: Callable[[], bool] | None = None,
    record_frames: bool = True,
    on_recorded: Callable[[list[EpisodeResult]], None] | None = None,
    **settings: Any,
) -> dict:
    """Evaluate a checkpoint under ``protocol`` (`EvalProtocol`; ``settings`` change single fields of it, e.g.
    ``episodes=2``); writes ``eval.json`` and ``table.md`` (and ``rollouts.rrd`` with ``record``).

    Three steps: plan the episode groups (`maeact.evaluation.plan`), run them (:func:`run_groups`: inline or in
    ``workers`` processes, the same episodes for any number), build and write the report (:func:`write_report`).

    ``device``: where the policy runs (the physics stays on the host; the report's episodes are those of the
    device, as they are of G: floating-point sums differ between devices).
    ``resume``: groups an interrupted run of the same evaluation (checkpoint and protocol) journalled in ``out``
    are reused, not rerun (`maeact.evaluation.journal`; the report is the same either way); false starts afresh.
    ``record``: the first K episodes of each task's first mode and seed group are recorded (and always rerun).
    ``shard=(i, n)`` runs only every n-th lockstep group starting at the i-th (0-based), a deterministic slice of
    the same protocol: `maeact.evaluation.merge_reports` of all n shards equals the unsharded run.
    ``record_frames`` false records a state-only policy's episodes without rendering a camera for them;
    ``on_recorded``, if given, receives the recorded episodes (with their frames) once the report is written,
    instead of ``rollouts.rrd`` (a training run records its selection rollouts into its own recording).
    ``stop``: asked after every control step (every half second while workers run the groups); once it says
    true, the evaluation raises :class:`EvaluationStopped`, its finished groups journalled for a rerun to reuse
    (the group under way is abandoned: the rerun plays it again, whole). A
    training run passes its stop signal, so a SIGTERM during a selection rollout is not kept waiting for it.

    For a policy with a task prototype, ``eval.json`` also holds its confusion matrix (``confusion``: true task x
    believed task, counted over control steps, per mode) and ``table.md`` shows it below the results table.
    Returns the results dictionary (see ``eval.json``).
    """
    protocol = EvalProtocol.of(protocol, **settings)
    ckpt = str(Path(ckpt))
    payload, recipe, processor = load_checked(ckpt)
    protocol = protocol.resolved(recipe)
    out = Path(out) if out else Path(ckpt).parent / "eval"
    jobs = plan_jobs(ckpt, protocol, processor, record, record_frames)
    groups = shard_groups(plan_groups(jobs, protocol.group), shard)
    sha = checkpoint_hash(ckpt)
    with exclusive_folder(out):  # one evaluation writes into it at a time (its journal)
        journal = EpisodeJournal(out, sha, protocol.digest(device), protocol.group)
        results, kept = run_groups(groups, journal, resume=resume, workers=workers, progress=progress, stop=stop,
                                   device=device)  # fmt: skip
        recorded = [r for r in results if r.frames is not None]
        if on_recorded is not None:  # the recording is the caller's
            results = [dataclasses.replace(r, frames=None) for r in results]
        report = write_report(out, ckpt, payload, recipe, protocol, results, sha, shard=shard, resumed=kept,
                              device=device)  # fmt: skip
        journal.close(remove=True)
    if on_recorded is not None and recorded:
        on_recorded(recorded)
    return report


def load_checked(ckpt: str) -> tuple[dict, object, object]:
    """``(payload, recipe, processor)`` of a checkpoint fit to evaluate; one-line errors for one that is not."""
    from maeact.checkpoint import nonfinite_weight, read_checkpoint, recipe_from_dict
    from maeact.processor import PolicyProcessor

    if Path(ckpt).is_dir():
        found = ", ".join(sorted(p.name for p in Path(ckpt).glob("*.pt"))) or "it holds no .pt file"
        raise ValueError(f"checkpoint {ckpt} is a folder, not a checkpoint file: pass one of its files ({found})")
    if not Path(ckpt).is_file():
        raise FileNotFoundError(f"checkpoint {ckpt} does not exist; train one with `maeact train recipe=...`")
    payload = read_checkpoint(ckpt)
    weights = "ema" if payload.get("ema") is not None else "model"  # what the rollouts load (load_policy)
    bad = nonfinite_weight(payload[weights])
    if bad is not None:
        raise ValueError(
            f"checkpoint {ckpt} holds non-finite weights ({weights} '{bad}' has NaN or inf): every episode would "
            "fail; evaluate another of the run's checkpoints (best.pt, best_success.pt), or retrain"
        )
    return payload, recipe_from_dict(payload["recipe"]), PolicyProcessor.from_state_dict(payload["processor"])


def run_groups(
    groups: list[EpisodeGroup],
    journal: EpisodeJournal,
    *,
    resume: bool,
    workers: int,
    progress: bool,
    stop: Callable[[], bool] | None,
    device: str = "cpu",
) -> tuple[list[EpisodeResult], int]:
    """Every real episode's result, in plan order, and how many were reused from the journal: a group is reused
    when all its episodes are journalled (and none is recorded), else it runs (and is journalled)."""
    done = journal.load() if resume else {}
    keys = [[job_key(job) for job in group.jobs] for group in groups]
    reused = [all(k in done for k in ks) and not any(j.record for j in g.jobs)
              for g, ks in zip(groups, keys, strict=True)]  # fmt: skip
    kept = {k: done[k] for ks, r in zip(keys, reused, strict=True) if r for k in ks}
    journal.open(kept, total=sum(len(g.jobs) for g in groups))
    try:
        todo = [g for g, r in zip(groups, reused, strict=True) if not r]
        fresh = iter(_run(todo, workers, progress, journal=journal, resumed=len(kept), stop=stop, device=device))
        results = [r for ks, again in zip(keys, reused, strict=True) for r in ([kept[k] for k in ks] if again
                                                                              else next(fresh))]  # fmt: skip
    finally:
        journal.close(remove=False)
    return results, len(kept)


def write_report(
    out: Path, ckpt: str, payload: dict, recipe, protocol: EvalProtocol, results: list[EpisodeResult], sha: str, *,
    shard: tuple[int, int] | None = None, resumed: int = 0, device: str = "cpu",
) -> dict:  # fmt: skip
    """The report of a finished evaluation, written as ``eval.json`` and ``table.md`` (and ``rollouts.rrd`` of the
    recorded episodes): the protocol (with its hash, group size and, off the CPU, the policy's device) and the
    episodes."""
    tasks, modes = list(protocol.tasks or ()), list(protocol.modes)
    report = build_report(ckpt, payload, recipe, tasks, modes, protocol.seed_list, protocol.episodes, results,
                          protocol.max_steps, sha)  # fmt: skip
    if resumed:
        report["resumed_episodes"] = resumed
    report["protocol"] |= {
        "amp": protocol.amp,
        "channels_last": protocol.channels_last,
        "temporal_ensemble_k": protocol.ensemble_k,
        "execute_steps": protocol.execute_steps or recipe.model.chunk_size,
        **({"task_oracle": True} if protocol.task_oracle else {}),  # reports without the diagnostic stay as they were
        "group": protocol.group,
        **({"device": kind} if (kind := device_type(device)) != "cpu" else {}),  # CPU reports as they were
        "hash": protocol.digest(device),
    }
    if shard is not None:
        report["shard"] = list(shard)
    recorded = [r for r in results if r.frames is not None]
    if recorded:
        report["recording"] = str(_record(recorded, out / "rollouts.rrd", list(recipe.data.tasks)))
    write_json(out / "eval.json", report)
    (out / "table.md").write_text(report_markdown(report) + "\n")
    report["out"] = str(out)
    return report


class EvaluationStopped(RuntimeError):
    """An evaluation's ``stop`` said true before its last episode; the finished ones are in its journal."""

    def __init__(self, done: int, total: int) -> None:
        super().__init__(f"evaluation stopped after {done} of {total} episodes (journalled: a rerun continues)")
        self.done, self.total = done, total


def _run(
    groups: list[EpisodeGroup],
    workers: int,
    progress: bool,
    journal: EpisodeJournal | None = None,
    resumed: int = 0,
    stop: Callable[[], bool] | None = None,
    device: str = "cpu",
) -> list[list[EpisodeResult]]:
    """Run ``groups`` (each group's results, in order), journalling each finished group; ``resumed`` episodes of
    the same evaluation were done before (the progress bar counts them). Raises :class:`EvaluationStopped` once
    ``stop`` says true."""
    out: list[list[EpisodeResult]] = []
    total = sum(len(g.jobs) for g in groups)

    def finished(group: EpisodeGroup, results: list[EpisodeResult]) -> None:
        if journal is not None:
            # a recorded episode too (without its frames), so a rerun without recording reuses its group
            journal.append_group([(job_key(j), dataclasses.replace(r, frames=None))
                                  for j, r in zip(group.jobs, results, strict=True)])  # fmt: skip
        out.append(results)
        bar.update(len(results))

    def check_stop() -> None:
        if stop is not None and stop():
            raise EvaluationStopped(resumed + sum(map(len, out)), resumed + total)

    with tqdm(total=total + resumed, initial=resumed, desc="evaluate", unit="ep", disable=not progress) as bar:
        if resumed:
            bar.write(f"resuming: {resumed} episodes of this evaluation were done before (journal)")
        if not groups:
            return out
        if workers > 1:
            with spawn_pool(min(workers, len(groups)), worker_init, (device,)) as pool:  # left early: terminated
                for group, results in zip(groups, imap_polling(pool, play_group, groups, check_stop), strict=True):
                    finished(group, results)
            return out
        threads = torch.get_num_threads()
        worker_init(device)  # as in a worker: one thread
        try:
            for group in groups:
                check_stop()
                finished(group, play_group(group, check=check_stop))  # a stop abandons the group under way
        finally:
            torch.set_num_threads(threads)
    return out


def record_episode(
    ckpt: str | Path, episode: dict, path: str | Path, protocol: EvalProtocol | None = None, **settings: Any
) -> Path:
    """Re-run one episode of an eval.json (``episodes[k]``) with recording on: rollouts are deterministic, so it
    is the same episode, now in a Rerun recording at ``path``. Give the evaluation's protocol (or the
    ``settings`` that differ from the defaults): at G > 1 the episode is re-run in its own lockstep group, which
    its episodes per seed, seed groups and G decide."""
    protocol = EvalProtocol.of(protocol, **settings)
    ckpt = str(ckpt)
    _, recipe, processor = load_checked(ckpt)
    mode = "on" if episode["temporal_ensemble"] else "off"
    protocol = dataclasses.replace(protocol, tasks=(episode["task"],), temporal_ensemble=mode).resolved(recipe)
    index = (episode["seed"], episode["episode"])
    for group in plan_groups(plan_jobs(ckpt, protocol, processor), protocol.group):
        at = [(job.seed, job.episode) for job in group.jobs]
        if index in at:
            member = at.index(index)
            jobs = tuple(dataclasses.replace(j, record=k == member) for k, j in enumerate(group.jobs))
            threads = torch.get_num_threads()
            worker_init()
            try:
                result = play_group(dataclasses.replace(group, jobs=jobs))[member]
            finally:
                torch.set_num_threads(threads)
            break
    else:
        raise ValueError(f"episode {index[1]} of seed {index[0]} is not one of this protocol's: pass the "
                         "evaluation's protocol (episodes, seeds, seed_base)")  # fmt: skip
    if result.digest != episode["digest"]:
        raise RuntimeError(f"re-running episode {episode['episode']} of seed {episode['seed']} gave another "
                           "trajectory: the evaluation is not deterministic on this machine")  # fmt: skip
    return _record([result], Path(path), list(recipe.data.tasks))


def _record(results: list[EpisodeResult], path: Path, task_names: list[str]) -> Path:
    """One recording, one entity prefix per recorded episode, each logged by columns (`maeact.recording`)."""
    from maeact.data.hdf5 import Episode
    from maeact.recording import EpisodeRecorder

    with EpisodeRecorder(path, recording_name="maeact eval") as rec:
        for r in results:
            f = r.frames
            assert f is not None
            cameras = list(f["images"][0]) if f["images"] else []
            qpos = np.stack(f["qpos"]).astype(np.float32)
            episode = Episode(
                qpos=qpos,
                qvel=np.zeros_like(qpos),
                action=np.stack(f["action"]).astype(np.float32),
                images={c: np.stack([frame[c] for frame in f["images"]]) for c in cameras},
            )
            probs = f["probs"]
            task_probs = None
            if probs and probs[0] is not None:
                table = np.stack([p if p is not None else np.full(len(task_names), np.nan) for p in probs])
                task_probs = {name: table[:, i] for i, name in enumerate(task_names)}
            rec.log_episode(
                episode,
                task_probs=task_probs,
                reward=np.asarray(f["reward"]),
                success=np.asarray(f["success"], dtype=np.float64),
                action_chunks=f["chunk"],
                task=r.task,
                seed=r.seed + r.episode,
                temporal_ensemble=r.temporal_ensemble,
                success_episode=r.success,
                max_reward=r.max_reward,
                episode_return=r.episode_return,
            )
    return path
