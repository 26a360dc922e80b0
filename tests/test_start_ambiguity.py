"""scripts/start_ambiguity.py: which tasks are twins, the start distance to a twin, and the binned table."""

from __future__ import annotations

import numpy as np
import pytest

from maeact.envs.tasks import TASKS
from maeact.evaluation.rollout import start_objects
from tests.scripts import load_script

ambiguity = load_script("scripts/start_ambiguity.py")
SIX = ["insertion", "transfer_cube", "transfer_cube_mirror", "insertion_mirror", "stack_cube", "cube_to_bin"]


def test_twins_are_the_tasks_with_the_same_objects():
    assert set(SIX) <= set(TASKS)
    twins = ambiguity.twins(SIX)
    assert twins["transfer_cube"] == ["transfer_cube_mirror"] and twins["insertion_mirror"] == ["insertion"]
    assert twins["stack_cube"] == [] and twins["cube_to_bin"] == []  # a second object of their own


def _episode(task: str, seed: int, episode: int, beliefs: list[int] | None, stage: int) -> dict:
    ep = {"task": task, "seed": seed, "episode": episode, "temporal_ensemble": True, "max_reward": stage}
    return ep | ({"beliefs": beliefs} if beliefs is not None else {})


def _report(episodes: list[dict]) -> dict:
    return {"recipe": {"data": {"tasks": SIX}}, "episodes": episodes}


def test_the_distance_to_the_mirror_is_the_cubes_distance_from_the_centre_line():
    # the mirror's cube x is in [-0.2, 0] with the same y range, so its nearest start is the cube moved to x = 0
    episodes = [_episode("transfer_cube", 100000, i, [0, 400, 0, 0, 0, 0], 4) for i in range(5)]
    result = ambiguity.analyse(_report(episodes), samples=20000)
    for ep in result["transfer_cube"]["transfer_cube_mirror"]:
        x = start_objects("transfer_cube", ep["seed"], ep["episode"])[0]
        assert ep["gap_cm"] == pytest.approx(100 * x, abs=0.3)
        assert ep["twin_share"] == 0.0 and ep["success"]


def test_the_table_bins_episodes_by_distance_with_the_twin_belief():
    near = next(i for i in range(1000) if start_objects("transfer_cube", 100000, i)[0] < 0.008)
    far = next(i for i in range(1000) if start_objects("transfer_cube", 100000, i)[0] > 0.1)
    episodes = [
        _episode("transfer_cube", 100000, near, [0, 100, 300, 0, 0, 0], 0),  # believed the mirror 3/4 of the steps
        _episode("transfer_cube", 100000, far, [0, 400, 0, 0, 0, 0], 4),
        _episode("insertion", 100000, 0, [390, 0, 0, 10, 0, 0], 4),  # its twin's starts are far from every one
        _episode("stack_cube", 100000, 0, [0, 0, 0, 0, 400, 0], 4),  # no twin: not in the table
    ]
    result = ambiguity.analyse(_report(episodes), samples=5000)
    assert set(result) == {"transfer_cube", "insertion"}  # the tasks with episodes in the report and a twin ...
    assert result["insertion"]["insertion_mirror"][0]["gap_cm"] > 20  # peg and socket start 20+ cm from the twin's
    rows = ambiguity.table_rows("r", result)
    assert "| r | transfer_cube | transfer_cube_mirror | 0-1 cm | 1 | 0.750 | 1 | 0.00 |" in rows
    assert "| r | transfer_cube | transfer_cube_mirror | >= 5 cm | 1 | 0.000 | 0 | 1.00 |" in rows
    assert "| r | insertion | insertion_mirror | >= 5 cm | 1 | 0.025 | 0 | 1.00 |" in rows


def test_a_policy_without_a_prototype_gets_success_by_distance_alone():
    result = ambiguity.analyse(_report([_episode("transfer_cube", 100000, 0, None, 4)]), samples=1000)
    (row,) = ambiguity.table_rows("u", result)
    assert row.endswith("| 1 | - | - | 1.00 |")
    assert np.isfinite(result["transfer_cube"]["transfer_cube_mirror"][0]["gap_cm"])


def test_also_measures_a_separate_policys_distance_to_a_twin_it_never_saw():
    report = {"recipe": {"data": {"tasks": ["transfer_cube_mirror"]}},
              "episodes": [_episode("transfer_cube_mirror", 100000, 0, None, 4)]}  # fmt: skip
    assert ambiguity.analyse(report, samples=1000) == {}  # alone, the task has no twin
    (ep,) = ambiguity.analyse(report, samples=1000, also=("transfer_cube",))["transfer_cube_mirror"]["transfer_cube"]
    x = start_objects("transfer_cube_mirror", 100000, 0)[0]
    assert ep["twin_share"] is None and ep["gap_cm"] == pytest.approx(-100 * x, abs=1.0)
