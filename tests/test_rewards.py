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


@pytest.mark.parametrize(("task_name", "stages"), [("transfer_cube_mirror", {0, 1, 2, 4}),
                                                   ("insertion_mirror", {0, 1, 2, 3, 4})])  # fmt: skip
def test_mirror_tasks_climb_every_stage_with_the_other_arm(task_name, stages):
    """gym-aloha has no mirror tasks to compare with: the scripted rollouts must climb the stages and succeed,
    and the first contact stage must be made by the arm the mirror gives that job (the left one for the cube)."""
    task = get_task(task_name)
    ee, sim = Sim(task, end_effector=True), Sim(task)
    visited: set[int] = set()
    for seed in (0, 1, 2):
        obs = ee.reset(object_poses(task, seed))  # the end-effector rollout (it often stalls at stage 3) ...
        script = task.script(*ee.mocap_poses(), obs["env_state"])
        visited |= {ee.step(script(t))[1] for t in range(task.episode_len)}
        traj, _ = joint_trajectory(ee, seed)  # ... and its joint replay
        sim.reset(object_poses(task, seed))
        seen = []
        for action in traj:
            _, reward = sim.step(action)
            seen.append(reward)
            if reward == 1 and seen.count(1) == 1 and task_name == "transfer_cube_mirror":
                qpos = sim.physics.data.qpos
                assert qpos[16] < 0  # the cube is still on the left half: the left arm has it
        assert max(seen) == 4, f"seed {seed}: the replay did not succeed"
        visited |= set(seen)
    assert visited >= stages  # (a stage can pass within one control step in a single rollout)
