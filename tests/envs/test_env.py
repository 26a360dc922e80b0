"""AlohaEnv: specs, seeding, reset inputs, bounds, and use inside ParallelEnv."""

from __future__ import annotations

import os
from functools import partial

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import EnvCreator, ParallelEnv
from torchrl.envs.utils import check_env_specs

from maeact.envs import TASKS, get_task
from maeact.envs.aloha import INIT_ENV_STATE_KEY, RENDER_KEY, AlohaEnv
from maeact.pool import fresh_context


def test_mujoco_gl_defaults_to_egl():
    assert os.environ["MUJOCO_GL"] in {"egl", os.environ.get("MUJOCO_GL")}
    import maeact  # noqa: F401  (sets it on import when unset)

    assert os.environ.get("MUJOCO_GL")


@pytest.mark.parametrize("task", list(TASKS))
@pytest.mark.parametrize("cameras", [["top"], []])
def test_check_env_specs(task, cameras):
    env = AlohaEnv(task, cameras=cameras, image_size=(24, 32), shadows=False, max_steps=4, seed=0)
    check_env_specs(env)
    # hold the start pose (random actions can throw the arms into the table and diverge the physics)
    td = env.rollout(4, policy=lambda td: td.set("action", td["observation", "qpos"].clone()))
    assert td["next", "reward"].shape == (4, 1)
    assert td["next", "truncated"][-1].item()
    if cameras:
        assert td["observation", "images", "top"].shape == (4, 3, 24, 32)
        assert td["observation", "images", "top"].dtype == torch.uint8
    assert td["observation", "env_state"].shape[-1] == get_task(task).env_state_dim


@pytest.mark.parametrize("task", ["insertion", "stack_cube", "cube_to_bin"])
def test_same_seed_same_objects_and_independent_generators(task):
    a = AlohaEnv(task, cameras=[], seed=3)
    b = AlohaEnv(task, cameras=[], seed=3)
    c = AlohaEnv(task, cameras=[], seed=4)
    first = [a.reset()["observation", "env_state"] for _ in range(3)]
    second = [b.reset()["observation", "env_state"] for _ in range(3)]
    for x, y in zip(first, second, strict=True):
        torch.testing.assert_close(x, y)
    assert not torch.equal(first[0], c.reset()["observation", "env_state"])
    assert not torch.equal(first[0], first[1])
    a.set_seed(3)
    torch.testing.assert_close(a.reset()["observation", "env_state"], first[0])


def test_object_ranges():
    env = AlohaEnv("transfer_cube", cameras=[], seed=0)
    xy = torch.stack([env.reset()["observation", "env_state"][:2] for _ in range(20)])
    assert (xy[:, 0] >= 0).all() and (xy[:, 0] <= 0.2).all()
    assert (xy[:, 1] >= 0.4).all() and (xy[:, 1] <= 0.6).all()


@pytest.mark.parametrize("task", ["stack_cube", "cube_to_bin"])
def test_two_object_ranges_keep_the_objects_apart(task):
    """The red cube (transfer_cube's object) on the right, the blue cube / the bin nearer the centre."""
    env = AlohaEnv(task, cameras=[], seed=0)
    states = torch.stack([env.reset()["observation", "env_state"] for _ in range(20)]).reshape(20, 2, 7)
    red, other = states[:, 0], states[:, 1]
    assert ((red[:, 0] >= 0.05) & (red[:, 0] <= 0.2)).all() and ((other[:, 0] >= -0.15) & (other[:, 0] <= -0.05)).all()
    assert ((states[..., 1] >= 0.4) & (states[..., 1] <= 0.6)).all()
    assert (red[:, 0] - other[:, 0] >= 0.1).all()


def test_model_files_ours_and_gym_alohas():
    """A TaskSpec names either a project model file (maeact/envs/models, built on gym-aloha's included robot and
    scene, not copies of them) or a gym-aloha one; both get the timestep check and the stiffer mocap weld."""
    from maeact.envs.assets import MOCAP_WELD_SOLIMP, asset_path, load_physics, model_assets, models_dir

    assert asset_path("bimanual_viperx_stack_cube.xml").parent == models_dir()
    assert asset_path("bimanual_viperx_transfer_cube.xml").parent != models_dir()
    assert not list(models_dir().glob("vx300s*")) and not list(models_dir().glob("*.stl"))
    assert "scene.xml" in model_assets()  # (and no name of ours shadows one of gym-aloha's: it would raise)
    with pytest.raises(FileNotFoundError, match=r"project's models .* gym_aloha assets"):
        asset_path("no_such_model.xml")
    assert load_physics("bimanual_viperx_insertion.xml", multisample=0).model.vis.quality.offsamples == 0
    with pytest.raises(ValueError, match="multisample must be >= 0"):
        load_physics("bimanual_viperx_insertion.xml", multisample=-1)
    physics = load_physics("bimanual_viperx_end_effector_cube_to_bin.xml", shadows=False)
    assert physics.model.nmocap == 2 and physics.model.opt.timestep == pytest.approx(0.002)
    np.testing.assert_allclose(physics.model.eq_solimp[:, :3], [MOCAP_WELD_SOLIMP] * 2)


def test_reset_with_given_object_poses():
    env = AlohaEnv("transfer_cube", cameras=[], seed=0)
    pose = torch.tensor([0.05, 0.45, 0.05, 1.0, 0, 0, 0], dtype=torch.float64)
    td = env.reset(TensorDict({INIT_ENV_STATE_KEY: pose}, []))
    np.testing.assert_allclose(td["observation", "env_state"].numpy(), pose.numpy(), atol=1e-6)


def test_a_step_can_leave_the_images_out():
    """``"render"`` False: the next observation has no images (a policy playing its chunk reads none); the
    physics is the same."""
    env = AlohaEnv("transfer_cube", cameras=["top"], image_size=(24, 32), seed=0)
    td = env.reset()
    td["action"] = env.action_spec.zero()
    skipped = env.step(td.clone().set(RENDER_KEY, torch.tensor(False)))["next", "observation"]
    env.reset(TensorDict({INIT_ENV_STATE_KEY: td["observation", "env_state"]}, []))
    rendered = env.step(td.clone())["next", "observation"]
    assert "images" not in skipped.keys() and rendered["images", "top"].shape == (3, 24, 32)  # noqa: SIM118 (TensorDict)
    torch.testing.assert_close(skipped["qpos"], rendered["qpos"])


def test_action_bounds_are_joint_ranges():
    env = AlohaEnv("transfer_cube", cameras=[])
    low, high = env.action_spec.space.low, env.action_spec.space.high
    assert low.shape == (14,)
    assert low[1].item() == pytest.approx(-1.85005) and high[1].item() == pytest.approx(1.25664)
    assert (low[[6, 13]] < 0.1).all() and (high[[6, 13]] > 0.9).all()  # normalised grippers span ~[0, 1]


def test_success_flag_latches_within_episode():
    from maeact.data.scripted_episode import joint_trajectory, object_poses
    from maeact.envs.sim import Sim

    task = get_task("transfer_cube")
    traj, _ = joint_trajectory(Sim(task, end_effector=True), 0)
    env = AlohaEnv(task, cameras=[])
    td = env.reset(TensorDict({INIT_ENV_STATE_KEY: torch.as_tensor(object_poses(task, 0))}, []))
    rewards, success = [], []
    for action in traj:
        td["action"] = torch.as_tensor(action)
        td = env.step(td)
        rewards.append(td["next", "reward"].item())
        success.append(td["next", "success"].item())
        td = td["next"]
    assert max(rewards) == 4
    first = rewards.index(4)
    assert not any(success[:first]) and all(success[first:])
    assert td["truncated"].item()


def _make_env(task: str = "transfer_cube"):
    return AlohaEnv(task, cameras=["top"], image_size=(24, 32), shadows=False, max_steps=3)


def _parallel(makers) -> ParallelEnv:
    """Two workers from the preloaded fork server of maeact's pools: fresh processes (none of this one's GL
    context or threads, as with ``spawn``) that start in ~0.1 s instead of ~6 s of imports each."""
    fresh_context()  # sets the server's preload (maeact, torch, tensordict) before it first starts
    return ParallelEnv(2, makers, mp_start_method="forkserver")


def test_parallel_env_in_fresh_processes():
    env = _parallel(EnvCreator(_make_env))
    try:
        env.set_seed(0)
        td = env.rollout(3)
        assert td.batch_size == (2, 3)
        assert td["observation", "images", "top"].shape == (2, 3, 3, 24, 32)
        # Workers are seeded differently: their cubes differ.
        assert not torch.equal(td["observation", "env_state"][0, 0], td["observation", "env_state"][1, 0])
    finally:
        env.close()


def test_parallel_env_runs_the_new_tasks_side_by_side():
    """One worker per new task (their specs match: two objects each)."""
    makers = [EnvCreator(partial(_make_env, task)) for task in ("stack_cube", "cube_to_bin")]
    env = _parallel(makers)
    try:
        env.set_seed(0)
        td = env.rollout(3, policy=lambda td: td.set("action", td["observation", "qpos"].clone()))
        assert td.batch_size == (2, 3)
        assert td["observation", "env_state"].shape == (2, 3, 14)
        assert td["observation", "images", "top"].shape == (2, 3, 3, 24, 32)
    finally:
        env.close()


def test_diverging_physics_terminates_the_episode_not_the_process():
    env = AlohaEnv("transfer_cube", cameras=[], seed=0)
    env.reset()
    env.set_seed(0)
    td = env.rollout(50, break_when_any_done=True)  # random joint targets over the full ranges
    # Either it survived 50 random steps or the divergence ended the episode cleanly.
    last = td[-1]["next"]
    assert td.shape[0] == 50 or last["terminated"].item()
