"""How first grasps fail: each gripper's closest approach to each of the task's objects, closed loop.

    .venv/bin/python scripts/closest_approach.py runs/six-tasks/<row>/seed0/last.pt [...] \
        [--tasks transfer_cube,stack_cube] [--episodes 10] [--out <file>.json]

For every checkpoint and task (default: every task it was trained on), the first ``--episodes`` episodes of the
first REPORTED evaluation seed group (100000 + i, with temporal ensemble or, ``--no-te``, without: the same
episodes as the first rows of its ``maeact eval`` report in that mode, so the stages agree with eval.json), run by
``maeact eval``'s own rollout worker, and at every step the surface distance from each gripper (the nearer of its
two finger geoms) to each object of the task (MuJoCo's ``mj_geomDistance``: 0 when touching). Per episode: the
reward stage reached and, per object and gripper, the closest distance, its step and the vector from the object's
nearest point to the finger's there (dx, dy, dz). The table gives, per checkpoint and task, the episodes reaching
stage 1 (first contact) and, per object, the median closest distance of the gripper that came nearest and its
median height above the object there. A policy whose gripper reaches the object's xy but stays centimetres above it
has learned the approach and not the descent; one that ends far off in xy does not know where the object is.
``--report`` reprints the table from saved JSON files.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco
import numpy as np
import torch

import maeact  # noqa: F401  (before tensordict: preloads triton ahead of EGL)
from maeact.checkpoint import load_policy
from maeact.envs.rewards import LEFT_FINGERS, RIGHT_FINGERS
from maeact.envs.tasks import get_task
from maeact.evaluation.rollout import EVAL_SEED_BASE, EpisodeJob, RolloutWorker

GRIPPERS = {"left": LEFT_FINGERS, "right": RIGHT_FINGERS}


DISTMAX = 1.0
"""Farthest surface distance measured (m): beyond it mj_geomDistance reports this bound, far beyond any grasp."""


def geom_pairs(model, objects: tuple[str, ...]) -> dict[str, dict[str, list[tuple[int, int]]]]:
    """object joint -> gripper -> the (finger geom, object geom) id pairs to measure, resolved once per episode
    (the object's geoms are those of the body its free joint moves)."""
    out = {}
    for joint in objects:
        body = model.jnt_bodyid[model.name2id(joint, "joint")]
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body]
        out[joint] = {
            gripper: [(model.name2id(finger, "geom"), g) for finger in fingers for g in geoms]
            for gripper, fingers in GRIPPERS.items()
        }
    return out


def gripper_gaps(physics, pairs: dict[str, dict[str, list[tuple[int, int]]]]) -> dict[str, dict[str, np.ndarray]]:
    """object joint -> gripper -> [gap, dx, dy, dz] (m): the smallest surface distance between the gripper's finger
    geoms and the object's geoms (``pairs`` from :func:`geom_pairs`; 0 = touching, MuJoCo's ``mj_geomDistance``)
    and the vector from the object's nearest point to the finger's there (dz > 0: the finger above the object)."""
    m, d = physics.model.ptr, physics.data.ptr
    fromto = np.zeros(6)
    out = {}
    for joint, per_gripper in pairs.items():
        out[joint] = {}
        for gripper, ids in per_gripper.items():
            best = np.array([np.inf, 0.0, 0.0, 0.0])
            for finger, geom in ids:
                gap = mujoco.mj_geomDistance(m, d, finger, geom, DISTMAX, fromto)
                if gap < best[0]:
                    best = np.array([gap, *(fromto[:3] - fromto[3:])])
            out[joint][gripper] = best
    return out


def episode(worker: RolloutWorker, ckpt: str, task: str, i: int, temporal_ensemble: bool = True) -> dict:
    """One reported-seed episode and every gripper's closest approach to every object."""
    objects = get_task(task).objects
    trace: list[dict] = []
    pairs: dict = {}

    def measure(env, td) -> None:
        if not pairs:  # the env exists only once the episode runs
            pairs.update(geom_pairs(env.sim.physics.model, objects))
        trace.append(gripper_gaps(env.sim.physics, pairs))

    job = EpisodeJob(ckpt, task, EVAL_SEED_BASE, i, temporal_ensemble, render_size=None, shadows=False)
    result = worker.run(job, on_step=measure)
    closest = {}
    for joint in objects:
        closest[joint] = {}
        for gripper in GRIPPERS:
            gaps = np.array([step[joint][gripper] for step in trace])
            t = int(np.argmin(gaps[:, 0]))
            closest[joint][gripper] = {"cm": float(gaps[t, 0]) * 100, "step": t,
                                       "offset_cm": (gaps[t, 1:] * 100).round(2).tolist()}  # fmt: skip
    return {"episode": i, "stage": result.max_reward, "success": result.success, "closest": closest}


def summary(episodes: list[dict]) -> dict:
    """Stage-1 share, and per object the gripper that came nearest (median over episodes) with its medians."""
    out: dict = {"episodes": len(episodes), "stage_1": sum(e["stage"] >= 1 for e in episodes),
                 "success": sum(e["success"] for e in episodes), "objects": {}}  # fmt: skip
    for joint in episodes[0]["closest"]:
        medians = {
            gripper: (float(np.median([e["closest"][joint][gripper]["cm"] for e in episodes])),
                      float(np.median([e["closest"][joint][gripper]["offset_cm"][2] for e in episodes])))
            for gripper in GRIPPERS
        }  # fmt: skip
        nearest = min(medians, key=lambda g: medians[g][0])
        out["objects"][joint] = {
            "gripper": nearest,
            "median_cm": medians[nearest][0],
            "median_dz_cm": medians[nearest][1],
        }
    return out


TABLE_HEAD = (
    "| checkpoint | task | stage >= 1 | success "
    "| per object: nearest gripper, median closest cm (height above it cm) |\n"
    "| --- | --- | --- | --- | --- |"
)


def table_row(name: str, task: str, s: dict) -> str:
    objects = "; ".join(
        f"{joint.removesuffix('_joint')}: {o['gripper']} {o['median_cm']:.1f} ({o['median_dz_cm']:+.1f})"
        for joint, o in s["objects"].items()
    )
    return f"| {name} | {task} | {s['stage_1']}/{s['episodes']} | {s['success']}/{s['episodes']} | {objects} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ckpts", nargs="+", type=Path, help="checkpoints; or, with --report, JSON files of --out")
    parser.add_argument("--tasks", default=None, help="comma list (default: every task of the checkpoint)")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--no-te", action="store_true", help="without temporal ensemble (chunks played whole)")
    parser.add_argument("--out", type=Path)
    parser.add_argument("--report", action="store_true", help="print the table of saved results (no rollouts)")
    args = parser.parse_args()
    print(TABLE_HEAD)
    if args.report:
        for path in args.ckpts:
            for name, per_task in json.loads(path.read_text()).items():
                for task, result in per_task.items():
                    print(table_row(name, task, summary(result["episodes"])))
        return
    torch.set_num_threads(1)
    worker, results = RolloutWorker(), {}
    for ckpt in args.ckpts:
        trained = list(load_policy(ckpt)[1].data.tasks)
        tasks = args.tasks.split(",") if args.tasks else trained
        unknown = [t for t in tasks if t not in trained]
        if unknown:
            raise SystemExit(
                f"error: {ckpt} was not trained on {', '.join(unknown)}; its tasks are {', '.join(trained)}"
            )
        name = f"{ckpt} (no TE)" if args.no_te else str(ckpt)
        results[name] = {}
        for task in tasks:
            with torch.no_grad():
                episodes = [episode(worker, str(ckpt), task, i, not args.no_te) for i in range(args.episodes)]
            results[name][task] = {"summary": summary(episodes), "episodes": episodes}
            print(table_row(name, task, results[name][task]["summary"]), flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
