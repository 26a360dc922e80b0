"""How first grasps fail: each gripper's closest approach to each of the task's objects, closed loop.

    maeact diagnose closest_approach --ckpt runs/six-tasks/<row>/seed0/last.pt [...]
        [--tasks transfer_cube,stack_cube] [--episodes 10] [--no-te] [--group G] [--out <file>.json]

For every checkpoint and task (default: every task it was trained on), the first ``--episodes`` episodes of the
first REPORTED evaluation seed group as `maeact eval --group G` plays them
(:func:`maeact.diagnose.harness.closed_loop`), and at every step the surface distance from each gripper (the nearer
of its two finger geoms) to each object of the task (MuJoCo's ``mj_geomDistance``: 0 when touching). Per episode:
the reward stage reached and, per object and gripper, the closest distance, its step and the vector from the
object's nearest point to the finger's there (dx, dy, dz). The table gives, per checkpoint and task, the episodes
reaching stage 1 (first contact) and, per object, the median closest distance of the gripper that came nearest and
its median height above the object there. A policy whose gripper reaches the object's xy but stays centimetres above
it has learned the approach and not the descent; one that ends far off in xy does not know where the object is.
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from maeact.diagnose.harness import Diagnostic, closed_loop, closed_loop_options
from maeact.envs.rewards import LEFT_FINGERS, RIGHT_FINGERS
from maeact.envs.tasks import get_task

GRIPPERS = {"left": LEFT_FINGERS, "right": RIGHT_FINGERS}

DISTMAX = 1.0
"""Farthest surface distance measured (m): beyond it mj_geomDistance reports this bound, far beyond any grasp."""

Pairs = dict[str, dict[str, list[tuple[int, int]]]]


def geom_pairs(model, objects: tuple[str, ...]) -> Pairs:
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


def gripper_gaps(physics, pairs: Pairs) -> dict[str, dict[str, np.ndarray]]:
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


class Approach:
    """The step probe: every gripper's gap to every object at every step; the closest of each in the record."""

    def __init__(self, task: str) -> None:
        self.objects = get_task(task).objects
        self.trace: list[dict] = []
        self.pairs: Pairs = {}

    def step(self, env, td) -> None:
        if not self.pairs:  # the env exists only once the episode runs
            self.pairs.update(geom_pairs(env.sim.physics.model, self.objects))
        self.trace.append(gripper_gaps(env.sim.physics, self.pairs))

    def record(self) -> dict:
        closest: dict = {}
        for joint in self.objects:
            closest[joint] = {}
            for gripper in GRIPPERS:
                gaps = np.array([step[joint][gripper] for step in self.trace])
                t = int(np.argmin(gaps[:, 0]))
                closest[joint][gripper] = {"cm": float(gaps[t, 0]) * 100, "step": t,
                                           "offset_cm": (gaps[t, 1:] * 100).round(2).tolist()}  # fmt: skip
        return {"closest": closest}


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


def markdown(document: dict, args: argparse.Namespace | None = None) -> str:
    rows = [table_row(name, task, summary(r["episodes"])) for name, per in document.items() for task, r in per.items()]
    return "\n".join([TABLE_HEAD, *rows])


DIAGNOSTIC = Diagnostic(
    name="closest_approach",
    help=__doc__,
    run=lambda args: closed_loop(args, Approach, summary),
    markdown=markdown,
    episodes=10,
    tasks=True,
    options=closed_loop_options,
)
