"""maeact.gym: every registry task as a Gymnasium env with gym-aloha's conventions, over the TorchRL AlohaEnv."""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from maeact.data.scripted_episode import joint_trajectory
from maeact.envs import TASKS, get_task
from maeact.envs.aloha import AlohaEnv
from maeact.envs.sim import Sim
from maeact.envs.tasks import mirror_task
from maeact.evaluation.rollout import EVAL_SEED_BASE, SELECTION_SEED_BASE, start_objects
from maeact.gym import ENV_IDS, AlohaGymEnv, gym_id, register_tasks

SMALL = {
    "observation_height": 24,
    "observation_width": 32,
    "visualization_height": 24,
    "visualization_width": 32,
    "shadows": False,
    "multisample": 0,
}
"""Small, plain renders: the checks are about the API and the simulation, not the picture."""


def make(task: str, obs_type: str, **kwargs) -> gymnasium.Env:
    return gymnasium.make(gym_id(task), obs_type=obs_type, **{**SMALL, **kwargs})


def scripted_actions(task: str, seed: int) -> np.ndarray:
    """The scripted demonstration's 400 joint targets for episode `seed` (end-effector script, as collected)."""
    traj, _ = joint_trajectory(Sim(get_task(task), end_effector=True), seed)
    return traj


def test_every_registry_task_has_its_id():
    assert tuple(gym_id(t) for t in TASKS) == ENV_IDS
    assert gym_id("stack_cube") == "maeact/StackCube-v0"
    assert gym_id("transfer_cube_mirror") == "maeact/TransferCubeMirror-v0"
    for env_id, spec in zip(ENV_IDS, TASKS.values(), strict=True):
        assert gymnasium.spec(env_id).max_episode_steps == spec.episode_len == 400


@pytest.mark.parametrize(
    ("task", "obs_type"),
    [(t, "pixels_agent_pos") for t in TASKS] + [("stack_cube", "pixels"), ("stack_cube", "state")],
)
def test_gymnasium_check_env(task, obs_type):
    env = make(task, obs_type)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # check_env reports what it dislikes as warnings: none may come
        check_env(env.unwrapped)
    env.close()


def test_observation_layout_is_gym_alohas():
    env = make("insertion", "pixels_agent_pos", cameras=("top", "angle"))
    obs, info = env.reset(seed=0)
    assert set(obs) == {"pixels", "agent_pos"} and set(obs["pixels"]) == {"top", "angle"}
    assert obs["pixels"]["top"].shape == (24, 32, 3) and obs["pixels"]["top"].dtype == np.uint8
    assert obs["agent_pos"].shape == (14,) and obs["agent_pos"].dtype == np.float64
    assert info == {"is_success": False}
    assert env.action_space == gymnasium.spaces.Box(-1, 1, (14,), np.float32)
    assert env.render().shape == (24, 32, 3)
    assert env.unwrapped.task == "insertion"  # gym-aloha's attribute: the task's name
    pixels, _ = make("insertion", "pixels").reset(seed=0)
    assert set(pixels) == {"top"}  # gym-aloha's "pixels": the camera dict itself
    state, _ = make("insertion", "state").reset(seed=0)
    assert state["environment_state"].shape == (14,)  # peg and socket, 7 numbers each


@pytest.mark.parametrize("task", list(TASKS))
def test_scripted_policy_succeeds_through_gymnasium(task):
    env = make(task, "state")
    env.reset(seed=0)
    for t, action in enumerate(scripted_actions(task, 0)):  # noqa: B007 (t read after the loop)
        _, reward, terminated, truncated, info = env.step(action)
        assert not truncated
        if terminated:
            break
    assert info["is_success"] and reward == get_task(task).max_reward, f"{task}: ended at step {t}, reward {reward}"
    assert t < 399  # ended by its success, not by the time limit


def test_episodes_truncate_after_the_tasks_400_steps():
    env = make("transfer_cube", "state")
    obs, _ = env.reset(seed=0)
    hold = obs["agent_pos"].astype(np.float32)
    for t in range(400):
        _, reward, terminated, truncated, info = env.step(hold)
        assert not terminated and truncated == (t == 399)
    assert reward == 0 and not info["is_success"]
    short = make("transfer_cube", "state", max_episode_steps=5)
    short.reset(seed=0)
    assert [short.step(hold)[3] for _ in range(5)] == [False] * 4 + [True]


@pytest.mark.parametrize("task", list(TASKS))
def test_reset_seed_starts_where_maeact_evals_episode_starts(task):
    env = make(task, "state")
    for group, episode in [(EVAL_SEED_BASE, 0), (EVAL_SEED_BASE + 100_000, 7), (SELECTION_SEED_BASE, 3)]:
        obs, _ = env.reset(seed=group + episode)
        expected = start_objects(task, group, episode).astype(np.float32)
        np.testing.assert_array_equal(obs["environment_state"], expected)


@pytest.mark.parametrize("task", list(TASKS))
def test_same_observations_as_the_torchrl_env(task):
    """Same seed, same actions (the scripted demonstration's first 180 steps: approach and grasp): equal states."""
    gym_env = make(task, "state")
    torchrl_env = AlohaEnv(task, cameras=(), seed=11)  # its own generator, seeded as maeact eval seeds it
    obs, _ = gym_env.reset(seed=11)
    td = torchrl_env.reset()
    for action in scripted_actions(task, 11)[:180]:
        np.testing.assert_array_equal(obs["agent_pos"], td["observation", "qpos"].numpy())
        np.testing.assert_array_equal(obs["environment_state"], td["observation", "env_state"].numpy())
        obs, reward, *_ = gym_env.step(action)
        td = torchrl_env.step(td.set("action", torch.from_numpy(action)))["next"]
        assert reward == td["reward"].item()


def test_same_images_as_the_torchrl_env():
    gym_env = make("cube_to_bin", "pixels_agent_pos")
    torchrl_env = AlohaEnv("cube_to_bin", cameras=("top",), image_size=(24, 32), shadows=False, multisample=0, seed=5)
    obs, _ = gym_env.reset(seed=5)
    td = torchrl_env.reset()
    for action in scripted_actions("cube_to_bin", 5)[:60:6]:
        np.testing.assert_array_equal(
            obs["pixels"]["top"], td["observation", "images", "top"].numpy().transpose(1, 2, 0)
        )
        np.testing.assert_array_equal(obs["agent_pos"], td["observation", "qpos"].numpy())
        obs, *_ = gym_env.step(action)
        td = torchrl_env.step(td.set("action", torch.from_numpy(action)))["next"]


def test_same_seed_same_episode():
    env = make("transfer_cube", "pixels_agent_pos")
    actions = scripted_actions("transfer_cube", 2)[:40]

    def episode(seed: int) -> list[dict]:
        observations = [env.reset(seed=seed)[0]]
        observations += [env.step(a)[0] for a in actions]
        return observations

    first, again, other = episode(2), episode(2), episode(3)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a["pixels"]["top"], b["pixels"]["top"])
        np.testing.assert_array_equal(a["agent_pos"], b["agent_pos"])
    assert not np.array_equal(first[0]["pixels"]["top"], other[0]["pixels"]["top"])  # the cube elsewhere


def test_sync_vector_env_of_two():
    envs = gymnasium.vector.SyncVectorEnv([lambda: make("stack_cube", "pixels_agent_pos") for _ in range(2)])
    obs, info = envs.reset(seed=[7, 8])
    assert obs["pixels"]["top"].shape == (2, 24, 32, 3) and obs["agent_pos"].shape == (2, 14)
    assert not np.array_equal(obs["pixels"]["top"][0], obs["pixels"]["top"][1])  # two start scenes
    single = make("stack_cube", "pixels_agent_pos")
    single_obs, _ = single.reset(seed=7)
    actions = scripted_actions("stack_cube", 7)[:20]
    for action in actions:
        obs, reward, terminated, truncated, info = envs.step(np.stack([action, action]))
        single_obs, *_ = single.step(action)
    assert reward.shape == terminated.shape == truncated.shape == info["is_success"].shape == (2,)
    np.testing.assert_array_equal(obs["pixels"]["top"][0], single_obs["pixels"]["top"])  # env 0 is seed 7's episode
    envs.close()


def test_a_task_added_to_the_registry_gets_its_id(monkeypatch):
    spec = mirror_task(get_task("stack_cube"), "stack_cube_mirror", "Stack Cube (mirror)")
    monkeypatch.setitem(TASKS, spec.name, dataclasses.replace(spec, episode_len=300))
    env_id = "maeact/StackCubeMirror-v0"
    try:
        assert env_id in register_tasks()
        env = gymnasium.make(env_id, obs_type="state")
        assert env.spec.max_episode_steps == 300
        obs, _ = env.reset(seed=0)
        np.testing.assert_array_equal(obs["environment_state"], start_objects(spec.name, 0, 0).astype(np.float32))
        env.step(obs["agent_pos"].astype(np.float32))
    finally:
        gymnasium.registry.pop(env_id, None)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match=r"unknown obs_type 'pixel'; use one of: state, pixels, pixels_agent_pos"):
        AlohaGymEnv("stack_cube", obs_type="pixel")
    with pytest.raises(ValueError, match=r"unknown task 'stack'; known tasks: "):
        AlohaGymEnv("stack")
    with pytest.raises(ValueError, match=r"unknown camera"):
        AlohaGymEnv("stack_cube", cameras=("wrist",))
    with pytest.raises(gymnasium.error.NameNotFound):
        gymnasium.make("maeact/Stack-v0")
    env = make("stack_cube", "state")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be 14 joint positions"):
        env.step(np.zeros(16, dtype=np.float32))


def test_render_frame_larger_than_the_observation():
    env = make("transfer_cube", "state", visualization_height=500, visualization_width=700)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (500, 700, 3) and frame.dtype == np.uint8 and frame.std() > 0
