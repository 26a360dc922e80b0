"""scripts/closest_approach.py: the gripper-object surface gap, and how episodes are summed."""

from __future__ import annotations

import numpy as np
import pytest

from maeact.envs.rewards import RIGHT_FINGER
from maeact.envs.sim import Sim
from maeact.envs.tasks import get_task
from tests.scripts import load_script

approach = load_script("scripts/closest_approach.py")


def _cube_at(sim: Sim, offset_from_finger: np.ndarray) -> None:
    """Put the red cube's centre at the right finger geom's centre plus ``offset_from_finger`` (m)."""
    m, d = sim.physics.model, sim.physics.data
    adr = int(m.jnt_qposadr[m.name2id("red_box_joint", "joint")])
    d.qpos[adr : adr + 3] = d.geom_xpos[m.name2id(RIGHT_FINGER, "geom")] + offset_from_finger
    sim.physics.forward()


def test_gripper_gaps_is_the_surface_distance_with_the_finger_above_the_object():
    task = get_task("transfer_cube")
    sim = Sim(task)
    sim.reset(task.sample_objects(np.random.default_rng(0)))
    pairs = approach.geom_pairs(sim.physics.model, task.objects)
    _cube_at(sim, np.array([0.0, 0.0, -0.10]))  # 10 cm below the finger geom's centre
    gap, dx, dy, dz = approach.gripper_gaps(sim.physics, pairs)["red_box_joint"]["right"]
    assert 0.0 < gap < 0.10 and dz == pytest.approx(gap, abs=0.01) and abs(dx) < 0.01 and abs(dy) < 0.01
    far = approach.gripper_gaps(sim.physics, pairs)["red_box_joint"]["left"][0]
    assert far > 0.2  # the left gripper starts on the other side of the table
    _cube_at(sim, np.zeros(3))  # overlapping the finger: touching or penetrating
    assert approach.gripper_gaps(sim.physics, pairs)["red_box_joint"]["right"][0] <= 0.0


def _episode(stage: int, right_cm: float, dz: float) -> dict:
    far = {"cm": 30.0, "step": 0, "offset_cm": [0.0, 0.0, 30.0]}
    near = {"cm": right_cm, "step": 120, "offset_cm": [0.0, 0.0, dz]}
    return {"stage": stage, "success": stage == 4, "closest": {"red_box_joint": {"left": far, "right": near}}}


def test_summary_names_the_nearest_gripper_with_medians_and_the_stage_1_count():
    s = approach.summary([_episode(0, 8.0, 7.5), _episode(0, 9.0, 8.5), _episode(4, 0.0, 0.0)])
    assert (s["episodes"], s["stage_1"], s["success"]) == (3, 1, 1)
    assert s["objects"]["red_box_joint"] == {"gripper": "right", "median_cm": 8.0, "median_dz_cm": 7.5}
    row = approach.table_row("ckpt", "transfer_cube", s)
    assert row == "| ckpt | transfer_cube | 1/3 | 1/3 | red_box: right 8.0 (+7.5) |"
