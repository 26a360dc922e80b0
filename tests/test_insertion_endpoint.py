"""scripts/insertion_endpoint.py: the peg's pose in the socket's frame, and how episodes are split and summed."""

from __future__ import annotations

import numpy as np
import pytest

from maeact.envs.sim import Sim
from maeact.envs.tasks import get_task
from tests.scripts import load_script

endpoint = load_script("scripts/insertion_endpoint.py")


def test_peg_in_socket_gives_the_gap_to_the_pin_the_lateral_offset_and_the_tilt():
    task = get_task("insertion")
    sim = Sim(task)
    sim.reset(task.sample_objects(np.random.default_rng(0)))
    physics = sim.physics
    m, d = physics.model, physics.data
    peg, pin = m.name2id("red_peg", "geom"), m.name2id("pin", "geom")
    adr = int(m.jnt_qposadr[m.name2id("red_peg_joint", "joint")])
    touching = m.geom_size[peg][0] + m.geom_size[pin][0]  # centre distance of end faces in contact
    target = d.geom_xpos[pin] + np.array([touching + 0.01, 0.003, 0.004])  # 1 cm short, 5 mm off the axis
    d.qpos[adr : adr + 3] += target - d.geom_xpos[peg]
    physics.forward()
    gap, lateral, angle = endpoint.peg_in_socket(physics)
    assert gap == pytest.approx(0.01, abs=1e-6) and lateral == pytest.approx(0.005, abs=1e-6)
    assert angle == pytest.approx(0.0, abs=1e-4)
    half = np.radians(10.0) / 2  # turn the peg 10 deg about the vertical
    d.qpos[adr + 3 : adr + 7] = (np.cos(half), 0.0, 0.0, np.sin(half))
    physics.forward()
    assert endpoint.peg_in_socket(physics)[2] == pytest.approx(10.0, abs=1e-3)


def _episode(success: bool, gap_at_contact: float | None, lateral_at_contact: float | None) -> dict:
    return {"success": success, "gap_cm_at_contact": gap_at_contact, "lateral_mm_at_contact": lateral_at_contact,
            "step_at_contact": None if gap_at_contact is None else 300, "angle_deg_at_contact": 1.0,
            "closest_gap_cm": 0.0 if success else 1.9, "lateral_mm_at_closest": 9.0 if success else 5.0,
            "angle_deg_at_closest": 2.0}  # fmt: skip


def test_summary_splits_clean_entries_from_rim_hits():
    episodes = [_episode(True, 0.0, 10.0), _episode(True, 2.1, 16.0), _episode(False, 2.1, 17.0),
                _episode(False, 2.0, 15.0), _episode(False, None, None)]  # fmt: skip
    s = endpoint.summary(episodes)
    assert (s["success"], s["failed"], s["no_contact"]) == (2, 3, 1)
    assert (s["clean_entry_success"], s["clean_entry"], s["rim_first_success"], s["rim_first"]) == (1, 1, 1, 3)
    assert s["failed_median_lateral_mm_at_contact"] == pytest.approx(16.0)  # the failure without contact has none
    assert s["failed_off_axis_8mm"] == 0
    row = endpoint.table_row("ckpt", s)
    assert row.startswith("| ckpt | 2/5 | 1/1 | 1/3 | 1 | 1.9 / 5.0 / 2.0 |")
