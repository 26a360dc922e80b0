"""Reward stages agree with gym-aloha's own task code on the same physics states, along scripted rollouts."""

from __future__ import annotations

import numpy as np
import pytest
from gym_aloha.tasks.sim import InsertionTask, TransferCubeTask

from maeact.data.scripted_episode import joint_trajectory, object_poses
from maeact.envs import TASKS, get_task
from maeact.envs.rewards import cube_to_bin_reward, stack_cube_reward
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
    for name in TASKS:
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


class _Touching:
    """A stand-in ContactChecker: the given group pairs touch, nothing else."""

    def __init__(self, *pairs: tuple[str, str]):
        self.pairs = {frozenset(p) for p in pairs}

    def touch(self, a: str, b: str) -> bool:
        return frozenset((a, b)) in self.pairs


def test_stack_cube_and_cube_to_bin_stages_from_contacts():
    on_table = ("top", "table")
    assert stack_cube_reward(_Touching(on_table, ("bottom", "table"))) == 0
    assert stack_cube_reward(_Touching(on_table, ("top", "right"))) == 1
    assert stack_cube_reward(_Touching(("top", "right"))) == 2
    assert stack_cube_reward(_Touching(("top", "right"), ("top", "bottom"))) == 3  # still held
    assert stack_cube_reward(_Touching(("top", "bottom"))) == 4  # let go, resting on the blue cube
    assert stack_cube_reward(_Touching(("top", "bottom"), ("top", "left"))) == 3  # the other gripper holds it
    assert stack_cube_reward(_Touching(("top", "bottom"), on_table)) == 0  # side by side on the table
    on_table = ("cube", "table")
    assert cube_to_bin_reward(_Touching(on_table)) == 0
    assert cube_to_bin_reward(_Touching(on_table, ("cube", "right"))) == 1
    assert cube_to_bin_reward(_Touching(("cube", "right"))) == 2
    assert cube_to_bin_reward(_Touching(("cube", "right"), ("cube", "bin"))) == 3  # held against a wall
    assert cube_to_bin_reward(_Touching(("cube", "bin"))) == 3  # lying on the rim
    assert cube_to_bin_reward(_Touching(("cube", "bin"), ("cube", "bin_floor"))) == 4
    assert cube_to_bin_reward(_Touching(("cube", "bin_floor"), ("cube", "right"), ("cube", "bin"))) == 3
    assert cube_to_bin_reward(_Touching(("cube", "bin"), on_table)) == 0  # against the bin's outside


@pytest.mark.parametrize(("task_name", "stages"), [("stack_cube", {0, 1, 2, 3, 4}), ("cube_to_bin", {0, 1, 2, 4})])
def test_new_tasks_climb_the_stages_and_end_with_the_job_done(task_name, stages):
    """The scripted rollouts (end-effector and joint replay) reach the top stage, stay there to the end, and the
    objects end where the task says: the red cube on the blue one, or inside the bin."""
    task = get_task(task_name)
    ee, sim = Sim(task, end_effector=True), Sim(task)
    visited: set[int] = set()
    for seed in (0, 1):
        obs = ee.reset(object_poses(task, seed))
        script = task.script(*ee.mocap_poses(), obs["env_state"])
        visited |= {ee.step(script(t))[1] for t in range(task.episode_len)}
        traj, _ = joint_trajectory(ee, seed)
        sim.reset(object_poses(task, seed))
        seen = [sim.step(action)[1] for action in traj]
        assert max(seen) == 4 and seen[-1] == 4, f"seed {seed}: the replay did not end at the top stage"
        visited |= set(seen)
        red, other = sim.env_state().reshape(2, 7)[:, :3]
        if task_name == "stack_cube":
            assert np.abs(red[:2] - other[:2]).max() < 0.015 and red[2] == pytest.approx(other[2] + 0.045, abs=0.005)
        else:
            assert np.abs(red[:2] - other[:2]).max() < 0.05 - 0.02 and red[2] < 0.04  # within the walls
    assert visited >= stages  # (cube_to_bin drops the cube straight onto the floor: stage 3 is skipped)
