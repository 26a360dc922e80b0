"""Reward stages agree with gym-aloha's own task code on the same physics states, along scripted rollouts."""

from __future__ import annotations

import numpy as np
import pytest
from gym_aloha.tasks.sim import InsertionTask, TransferCubeTask

from maeact.data.scripted_episode import joint_trajectory, object_poses
from maeact.envs import get_task
from maeact.envs.sim import Sim

GYM_TASK = {"transfer_cube": TransferCubeTask, "insertion": InsertionTask}


@pytest.mark.parametrize("task_name", ["transfer_cube", "insertion"])
def test_reward_stages_match_gym_aloha(task_name):
    task = get_task(task_name)
    reference = GYM_TASK[task_name]()
    ee, sim = Sim(task, end_effector=True), Sim(task)
    seen: set[int] = set()
    compared = 0
    for seed in (0, 1):
        # States of the end-effector rollout (its insertion often stalls at stage 3) ...
        obs = ee.reset(object_poses(task, seed))
        script = task.script(*ee.mocap_poses(), obs["env_state"])
        for t in range(task.episode_len):
            _, ours = ee.step(script(t))
            assert ours == reference.get_reward(ee.physics), f"EE seed {seed} step {t}"
            seen.add(ours)
        # ... and of the joint replay.
        traj, _ = joint_trajectory(ee, seed)
        sim.reset(object_poses(task, seed))
        for t, action in enumerate(traj):
            _, ours = sim.step(action)
            assert ours == reference.get_reward(sim.physics), f"replay seed {seed} step {t}"
            seen.add(ours)
        compared += 2 * task.episode_len
    assert compared == 1600
    # The rollouts must visit the stages, or the agreement says little.
    assert seen >= ({0, 1, 2, 4} if task_name == "transfer_cube" else {0, 1, 2, 3, 4})


def test_reward_is_zero_at_start():
    for name in ("transfer_cube", "insertion"):
        task = get_task(name)
        sim = Sim(task)
        sim.reset(task.sample_objects(np.random.default_rng(0)))
        assert sim.reward() == 0
