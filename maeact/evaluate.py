"""`maeact eval`: the paper's evaluation protocol on a checkpoint (REFERENCE.md, Evaluation protocol).

Episodes last 400 steps (no early stop); success = max reward 4; return = sum of rewards. Episode i of
evaluation seed s starts from the object poses drawn with seed ``s + i``, so a rerun gives the same episodes.
Episodes run in worker processes, each with its own env and a copy of the policy at batch 1: results are
identical for any number of workers (batching several envs through one network changes floating-point results
with the batch size, and 400 steps of contact-rich physics amplify that into different outcomes).
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing as mp
import statistics
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

import maeact
from maeact.data.atomic import write_json
from maeact.envs.tasks import get_task

log = logging.getLogger(__name__)
EVAL_SEED_BASE = 100_000
"""Reported evaluation seeds (100000, 200000, ...): far from the collection seeds (0, 1, 2, ...), so no start
pose is a training one."""
SELECTION_SEED_BASE = 50_000
"""Selection seeds (50000, 150000, ...) of the training-time rollouts that pick ``best_success.pt``: disjoint
from the reported ones (< 50000 episodes per seed), so a checkpoint is never chosen on the episodes it is
reported on."""
SEED_STRIDE = 100_000


@dataclass(frozen=True)
class EpisodeJob:
    ckpt: str
    task: str
    seed: int
    episode: int
    temporal_ensemble: bool
    render_size: tuple[int, int] | None
    shadows: bool
    max_steps: int | None = None
    record: bool = False


@dataclass
class EpisodeResult:
    task: str
    seed: int
    episode: int
    temporal_ensemble: bool
    max_reward: int
    episode_return: float
    task_accuracy: float | None
    steps: int
    digest: str
    """sha1 of the episode's qpos trajectory: equal digests = identical rollouts (reproducibility checks)."""
    frames: dict | None = field(default=None, repr=False)

    @property
    def success(self) -> bool:
        return self.max_reward >= 4


def eval_seeds(n: int, base: int = EVAL_SEED_BASE) -> list[int]:
    """The first seed of each of ``n`` seed groups; episode i of group s starts from seed ``s + i``."""
    return [base + SEED_STRIDE * j for j in range(n)]


def checkpoint_hash(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# -- worker side -----------------------------------------------------------------------------------------------
_LOADED: dict[str, tuple] = {}
_ENVS: dict[tuple, object] = {}


def _worker_init() -> None:
    torch.set_num_threads(1)


def _policy(ckpt: str):
    """The checkpoint's policy, loaded once per process; only the latest checkpoint is kept (the trainer's
    periodic evaluations load a new snapshot each time)."""
    key = f"{ckpt}:{Path(ckpt).stat().st_mtime_ns}"
    if key not in _LOADED:
        from maeact.checkpoint import load_policy

        _LOADED.clear()
        _LOADED[key] = load_policy(ckpt, "cpu")
    return _LOADED[key]


def _env(task: str, cameras: tuple[str, ...], size, shadows: bool, max_steps):
    key = (task, cameras, size, shadows, max_steps)
    if key not in _ENVS:
        from maeact.envs.aloha import AlohaEnv

        _ENVS[key] = AlohaEnv(
            task, cameras=cameras, image_size=size or (480, 640), shadows=shadows, max_steps=max_steps
        )
    return _ENVS[key]


def run_episode(job: EpisodeJob) -> EpisodeResult:
    """One evaluation episode (in a worker process or inline)."""
    from tensordict import TensorDict

    from maeact.deploy import DeployedPolicy
    from maeact.envs.aloha import INIT_ENV_STATE_KEY

    policy, recipe, stats = _policy(job.ckpt)
    cameras = tuple(recipe.model.cameras) if recipe.model.observation == "images" else ()
    if job.record and not cameras:
        cameras = ("top",)
    env = _env(job.task, cameras, job.render_size, job.shadows, job.max_steps)
    spec = get_task(job.task)
    deployed = DeployedPolicy(policy, recipe, stats, job.task, temporal_ensemble=job.temporal_ensemble)
    start = spec.sample_objects(np.random.default_rng(job.seed + job.episode))
    td = env.reset(TensorDict({INIT_ENV_STATE_KEY: torch.as_tensor(start)}, []))
    tasks = list(recipe.data.tasks)
    true_task = tasks.index(job.task) if job.task in tasks else -1
    rewards, correct, queried = [], 0, 0
    digest = hashlib.sha1()
    frames: dict | None = None
    if job.record:
        frames = {k: [] for k in ("qpos", "action", "reward", "success", "images", "chunk", "probs")}
    for t in range(env.max_steps):
        action = deployed.act(td, first=t == 0)
        probs = deployed.task_probs()
        if probs is not None:
            queried += 1
            correct += int(int(probs.argmax()) == true_task)
        td["action"] = action
        td = env.step(td)
        reward = float(td["next", "reward"].item())
        digest.update(td["next", "observation", "qpos"].numpy().tobytes())
        rewards.append(reward)
        if frames is not None:
            obs = td["observation"]  # the observation the action was chosen from
            frames["qpos"].append(obs["qpos"].numpy())
            frames["action"].append(action.numpy())
            frames["reward"].append(reward)
            frames["success"].append(bool(td["next", "success"].item()))
            frames["images"].append({c: obs["images", c].permute(1, 2, 0).numpy() for c in cameras})
            chunk = deployed.action_chunk()
            frames["chunk"].append(None if chunk is None else chunk.numpy())
            frames["probs"].append(None if probs is None else probs.numpy())
        td = td["next"]
    return EpisodeResult(
        job.task,
        job.seed,
        job.episode,
        job.temporal_ensemble,
        int(max(rewards)),
        float(sum(rewards)),
        correct / queried if queried else None,
        len(rewards),
        digest.hexdigest(),
        frames,
    )


# -- driver ----------------------------------------------------------------------------------------------------
def _summary(results: list[EpisodeResult], seeds: list[int]) -> dict:
    """mean +- std over seeds of the per-seed success rate, return, stage shares, prototype accuracy."""
    per_seed = []
    for s in seeds:
        rs = [r for r in results if r.seed == s]
        if not rs:
            continue
        acc = [r.task_accuracy for r in rs if r.task_accuracy is not None]
        per_seed.append(
            {
                "success": sum(r.success for r in rs) / len(rs),
                "return": sum(r.episode_return for r in rs) / len(rs),
                **{f"stage_{k}": sum(r.max_reward >= k for r in rs) / len(rs) for k in (1, 2, 3, 4)},
                **({"task_accuracy": sum(acc) / len(acc)} if acc else {}),
            }
        )
    out = {"episodes": len(results), "seeds": len(per_seed)}
    for key in per_seed[0] if per_seed else []:
        values = [p[key] for p in per_seed]
        out[key] = {"mean": statistics.fmean(values), "std": statistics.pstdev(values), "per_seed": values}
    return out


def default_render(recipe, task: str) -> tuple[tuple[int, int] | None, bool]:
    """Render like the training data: the collection settings in the dataset's meta.json when present."""
    from maeact.data.dataset import task_folder

    meta = task_folder(recipe.data.root, task) / "meta.json"
    if meta.is_file():
        settings = json.loads(meta.read_text()).get("settings", {})
        return tuple(settings.get("image_size", (480, 640))), bool(settings.get("shadows", True))
    return (480, 640), True


def evaluate(
    ckpt: str | Path,
    *,
    tasks: Sequence[str] | None = None,
    episodes: int = 50,
    seeds: int = 3,
    temporal_ensemble: str = "both",
    workers: int = 1,
    record: int = 0,
    out: str | Path | None = None,
    render_size: tuple[int, int] | None = None,
    shadows: bool | None = None,
    max_steps: int | None = None,
    progress: bool = True,
    seed_base: int = EVAL_SEED_BASE,
    shard: tuple[int, int] | None = None,
) -> dict:
    """Evaluate a checkpoint; writes ``eval.json`` (and ``rollouts.rrd`` with ``record``) into `out`.

    ``shard=(i, n)`` runs only every n-th episode job starting at the i-th (0-based), a deterministic slice of
    the same protocol: :func:`merge_reports` of all n shards equals the unsharded run.
    Returns the results dictionary (see ``eval.json``).
    """
    from maeact.checkpoint import read_checkpoint, recipe_from_dict

    ckpt = str(Path(ckpt))
    if not Path(ckpt).is_file():
        raise FileNotFoundError(f"checkpoint {ckpt} does not exist; train one with `maeact train recipe=...`")
    payload = read_checkpoint(ckpt)
    recipe = recipe_from_dict(payload["recipe"])
    tasks = list(tasks or recipe.data.tasks)
    for t in tasks:
        get_task(t)
    modes = {"on": [True], "off": [False], "both": [True, False]}.get(temporal_ensemble)
    if modes is None:
        raise ValueError(f"--temporal-ensemble must be on|off|both, got {temporal_ensemble!r}")
    out = Path(out) if out else Path(ckpt).parent / "eval"
    if episodes < 1 or seeds < 1:
        raise ValueError(f"evaluation needs >= 1 episode and >= 1 seed, got episodes={episodes}, seeds={seeds}")
    if episodes >= SEED_STRIDE:
        raise ValueError(f"at most {SEED_STRIDE - 1} episodes per seed (seed groups are {SEED_STRIDE} apart)")
    seed_list = eval_seeds(seeds, seed_base)
    jobs = []
    for task in tasks:
        size, shade = default_render(recipe, task)
        size = render_size or size
        shade = shadows if shadows is not None else shade
        for te in modes:
            for s in seed_list:
                for i in range(episodes):
                    rec = te == modes[0] and s == seed_list[0] and i < record
                    jobs.append(EpisodeJob(ckpt, task, s, i, te, size, shade, max_steps, rec))
    if shard is not None:
        index, count = shard
        if not 0 <= index < count:
            raise ValueError(f"--shard must be i/n with 0 <= i < n, got {index}/{count}")
        jobs = jobs[index::count]
    results: list[EpisodeResult] = []
    bar = tqdm(total=len(jobs), desc="evaluate", unit="ep", disable=not progress)
    if workers > 1:
        with mp.get_context("spawn").Pool(workers, initializer=_worker_init) as pool:
            for r in pool.imap(run_episode, jobs):
                results.append(r)
                bar.update(1)
    else:
        threads = torch.get_num_threads()
        _worker_init()  # as in a worker: one thread (a batch-1 policy gains nothing from more, and spin-waits)
        try:
            for job in jobs:
                results.append(run_episode(job))
                bar.update(1)
        finally:
            torch.set_num_threads(threads)
    bar.close()
    report = _report(ckpt, recipe, tasks, modes, seed_list, episodes, results, max_steps)
    report["checkpoint_step"] = int(payload["step"])
    if shard is not None:
        report["shard"] = list(shard)
    report["weights"] = "ema" if payload.get("ema") is not None else "raw"
    del payload
    out.mkdir(parents=True, exist_ok=True)
    recorded = [r for r in results if r.frames is not None]
    if recorded:
        report["recording"] = str(_record(recorded, out / "rollouts.rrd", list(recipe.data.tasks)))
    write_json(out / "eval.json", report)
    (out / "table.md").write_text(results_table([report]) + "\n")
    report["out"] = str(out)
    return report


def _report(ckpt, recipe, tasks, modes, seeds, episodes, results, max_steps) -> dict:
    from maeact.config import to_dict

    summary = {}
    for task in tasks:
        summary[task] = {}
        for te in modes:
            rs = [r for r in results if r.task == task and r.temporal_ensemble == te]
            summary[task]["te" if te else "no_te"] = _summary(rs, seeds)
    return {
        "checkpoint": ckpt,
        "checkpoint_sha256": checkpoint_hash(ckpt),
        "name": recipe.name,
        "maeact_version": maeact.__version__,
        "protocol": {"episodes_per_seed": episodes, "seeds": seeds, "max_steps": max_steps or 400},
        "recipe": to_dict(recipe),
        "summary": summary,
        "episodes": [{k: v for k, v in asdict(r).items() if k != "frames"} for r in results],
    }


def merge_reports(reports: Sequence[dict]) -> dict:
    """One report from the shards of one evaluation (``evaluate(..., shard=(i, n))`` for i < n).

    The shards must share checkpoint (sha256), protocol and tasks, and together hold every episode once; the
    summary is recomputed from the merged episodes, so it equals the unsharded run's.
    """
    if not reports:
        raise ValueError("nothing to merge: give the eval.json of every shard")
    reports = sorted(reports, key=lambda r: tuple(r.get("shard") or (0, 1)))
    first = reports[0]
    for key in ("checkpoint_sha256", "protocol", "name"):
        others = {json.dumps(r.get(key), sort_keys=True) for r in reports}
        if len(others) > 1:
            raise ValueError(f"the shards differ in {key!r}: they are not shards of one evaluation")
    shards = sorted(tuple(r.get("shard") or (0, 1)) for r in reports)
    count = shards[0][1]
    if shards != [(i, count) for i in range(count)]:
        raise ValueError(f"need every shard of {count} exactly once, got {['/'.join(map(str, s)) for s in shards]}")
    episodes = [e for r in reports for e in r["episodes"]]
    keys = [(e["task"], e["temporal_ensemble"], e["seed"], e["episode"]) for e in episodes]
    if len(set(keys)) != len(keys):
        raise ValueError("the shards hold the same episode twice")
    results = [EpisodeResult(**e) for e in episodes]
    tasks = list(dict.fromkeys(e["task"] for e in episodes))
    modes = sorted({e["temporal_ensemble"] for e in episodes}, reverse=True)
    order = {(t, te): i for i, (t, te) in enumerate((t, te) for t in tasks for te in modes)}
    results.sort(key=lambda r: (order[(r.task, r.temporal_ensemble)], r.seed, r.episode))
    merged = {k: v for k, v in first.items() if k not in ("shard", "out", "recording")}
    seeds = first["protocol"]["seeds"]
    merged["summary"] = {}
    for t in tasks:
        merged["summary"][t] = {}
        for te in modes:
            rs = [r for r in results if r.task == t and r.temporal_ensemble == te]
            merged["summary"][t]["te" if te else "no_te"] = _summary(rs, seeds)
    merged["episodes"] = [{k: v for k, v in asdict(r).items() if k != "frames"} for r in results]
    merged["merged_from"] = count
    return merged


def _cell(stat: dict | None, key: str, scale: float = 1.0, digits: int = 2) -> str:
    if not stat or key not in stat:
        return "-"
    m, s = stat[key]["mean"] * scale, stat[key]["std"] * scale
    return f"{m:.{digits}f}±{s:.{digits}f}"


def results_table(reports: list[dict]) -> str:
    """The paper's Table 1/3 layout (success rate and reward, with / without temporal ensemble, per task)."""
    tasks = ["insertion", "transfer_cube"]
    names = {"insertion": "Peg Insertion", "transfer_cube": "Transfer Cube"}
    head = "| Model | " + " | ".join(
        f"{names[t]} {mode} {m}" for t in tasks for mode in ("w/ TE", "w/o TE") for m in ("Success", "Reward")
    )
    lines = [head + " |", "|" + " --- |" * (1 + 4 * len(tasks))]
    for rep in reports:
        cells = []
        for t in tasks:
            for mode in ("te", "no_te"):
                stat = rep["summary"].get(t, {}).get(mode)
                cells += [_cell(stat, "success"), _cell(stat, "return", digits=1)]
        lines.append(f"| {rep['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _record(results: list[EpisodeResult], path: Path, task_names: list[str]) -> Path:
    """One recording, one entity prefix per recorded episode (see `maeact.rerun_log`)."""
    from maeact.rerun_log import EpisodeRecorder

    with EpisodeRecorder(path, recording_name="maeact eval") as rec:
        for r in results:
            f = r.frames
            rec.begin_episode(task=r.task, seed=r.seed + r.episode, temporal_ensemble=r.temporal_ensemble)
            for t in range(r.steps):
                probs = f["probs"][t]
                rec.log_step(
                    t,
                    qpos=f["qpos"][t],
                    action=f["action"][t],
                    images=f["images"][t],
                    action_chunk=f["chunk"][t],
                    task_probs=None if probs is None else dict(zip(task_names, probs.tolist(), strict=True)),
                    reward=f["reward"][t],
                    success=f["success"][t],
                )
            rec.end_episode(success=r.success, max_reward=r.max_reward, episode_return=r.episode_return)
    return path
