"""The policy processor: the one raw <-> policy conversion, checked against hand-computed normalisation."""

from __future__ import annotations

import torch

from maeact.config import load_recipe
from maeact.data.dataset import TaskDatasets
from maeact.envs.aloha import AlohaEnv
from maeact.processor import POSE_DIM, PolicyProcessor


def _data(root, tmp_path, *overrides):
    recipe = load_recipe(None, [f"data.root={root}", f"data.cache_dir={tmp_path / 'cache'}", "model.observation=state",
                                "data.tasks=[transfer_cube,insertion]", "model.chunk_size=10",
                                "model.queries=mixture", *overrides])  # fmt: skip
    return TaskDatasets.build(recipe.data, chunk_size=10, observation="state", progress=False)


def test_training_batch_equals_hand_computed_normalisation(tiny_dataset_root, tmp_path):
    ds = _data(tiny_dataset_root, tmp_path)
    raw = torch.cat([ds.rows["train"][0][:3], ds.rows["train"][1][:3]])
    batch = ds.processor.training_batch(raw)
    qpos = torch.cat([td["qpos"] for td in ds.rows["train"]]).double()
    q_mean, q_std = qpos.mean(0), qpos.std(0, unbiased=False).clamp_min(1e-2)
    torch.testing.assert_close(batch["observation", "qpos"], ((raw["qpos"] - q_mean) / q_std).float())
    actions = torch.cat([td["step_action"] for td in ds.rows["train"]]).double()
    a_mean, a_std = actions.mean(0), actions.std(0, unbiased=False).clamp_min(1e-2)
    torch.testing.assert_close(batch["action"], ((raw["action"] - a_mean) / a_std).float())
    cube_rows = ds.rows["train"][0]["env_state"][:, :7].double()
    c_mean, c_std = cube_rows.mean(0), cube_rows.std(0, unbiased=False).clamp_min(1e-2)
    state = batch["observation", "env_state"]
    torch.testing.assert_close(state[:3, :7], ((raw["env_state"][:3, :7] - c_mean) / c_std).float())
    assert torch.all(state[:3, 7:] == 0) and torch.all(state[3:, :7] == 0)  # slots a task does not own


def test_per_task_qpos_statistics_follow_the_label_in_training(tiny_dataset_root, tmp_path):
    ds = _data(tiny_dataset_root, tmp_path, "data.qpos_normalization=per_task")
    raw = torch.cat([ds.rows["train"][0][:2], ds.rows["train"][1][:2]])
    batch = ds.processor.training_batch(raw)
    for task in range(2):
        rows = ds.rows["train"][task]["qpos"].double()
        mean, std = rows.mean(0), rows.std(0, unbiased=False).clamp_min(1e-2)
        got = batch["observation", "qpos"][2 * task : 2 * task + 2]
        torch.testing.assert_close(got, ((raw["qpos"][2 * task : 2 * task + 2] - mean) / std).float())
    assert ds.processor.needs_belief


def test_deployment_matches_training_and_round_trips(tiny_dataset_root, tmp_path):
    ds = _data(tiny_dataset_root, tmp_path)
    processor = PolicyProcessor.from_state_dict(ds.processor.state_dict())
    env = AlohaEnv("insertion", cameras=(), max_steps=2)
    obs = env.reset()["observation"]
    deployed = processor.observation_for(obs, "insertion")
    raw = torch.zeros(1, 21)
    raw[0, 7:] = obs["env_state"]
    row = torch.tensor([1])
    expected = ds.processor.training_batch(
        ds.rows["train"][1][:1].update({"qpos": obs["qpos"][None].float(), "env_state": raw})
    )
    torch.testing.assert_close(deployed["observation", "qpos"], expected["observation", "qpos"])
    torch.testing.assert_close(deployed["observation", "env_state"], expected["observation", "env_state"])
    action = torch.randn(1, 10, 14)
    torch.testing.assert_close(processor.normalize_action(processor.action(action, 1), row), action)
    assert processor.render_settings("insertion") == ((24, 32), False, 0)  # what the tiny dataset was rendered at


def test_a_shared_object_shares_its_slot(tiny_dataset_root, tmp_path):
    from maeact.processor import object_slots

    index, owned = object_slots(["transfer_cube", "insertion", "transfer_cube_mirror", "insertion_mirror"])
    assert owned.shape == (4, 21)  # cube, peg, socket: one slot group per object kind
    assert torch.equal(index[0], index[2]) and torch.equal(index[1], index[3])
    assert index[0].tolist() == list(range(7)) and index[1].tolist() == list(range(7, 21))
    recipe = load_recipe(None, ["data.tasks=[transfer_cube,transfer_cube_mirror]", "model.observation=state",
                                "model.queries=mixture"])  # fmt: skip
    assert recipe.model.env_state_dim == 7  # one cube slot: the task must be read from where the cube is


def test_new_tasks_share_the_cube_slot_and_add_their_own_kinds():
    from maeact.processor import object_kinds, object_slots

    tasks = ["transfer_cube", "stack_cube", "cube_to_bin"]
    assert object_kinds(tasks) == ["red_box_joint", "blue_box_joint", "bin_joint"]
    index, owned = object_slots(tasks)
    assert owned.shape == (3, 21)
    assert index[0].tolist() == index[1][:7].tolist() == index[2][:7].tolist() == list(range(7))  # one red cube
    assert index[1][7:].tolist() == list(range(7, 14)) and index[2][7:].tolist() == list(range(14, 21))


def test_mirror_tasks_swap_the_arms(tiny_dataset_root):
    import numpy as np

    from maeact.envs.scripted import mirror_pose
    from maeact.envs.tasks import get_task

    rng = np.random.default_rng(0)
    cube = get_task("transfer_cube_mirror").sample_objects(rng)
    assert -0.2 <= cube[0] <= 0.0 and 0.4 <= cube[1] <= 0.6  # the cube starts on the left half
    peg, socket = get_task("insertion_mirror").sample_objects(rng).reshape(2, 7)[:, 0]
    assert peg < 0 < socket
    groups = get_task("insertion_mirror").contact_groups()
    assert groups["left"] == get_task("insertion").contact_groups()["right"]
    pose = np.array([0.1, 0.45, 0.2, 0.9, 0.1, 0.3, 0.2, 1.0])
    np.testing.assert_allclose(mirror_pose(mirror_pose(pose)), pose)  # an involution


def test_per_task_statistics_follow_the_policys_belief_at_deployment(tiny_dataset_root, tmp_path):
    from maeact.checkpoint import load_policy
    from maeact.deploy import DeployedPolicy
    from maeact.training import train
    from tests.conftest import TINY_MAE_ACT

    recipe = load_recipe(None, [*TINY_MAE_ACT, f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'c'}",
                                f"out={tmp_path / 'run'}", "data.qpos_normalization=per_task",
                                "data.normalization=per_task", "train.steps=2", "train.device=cpu"])  # fmt: skip
    policy, saved, processor = load_policy(train(recipe, progress=False) / "last.pt")
    assert processor.needs_belief
    env = AlohaEnv("insertion", cameras=(), max_steps=3)
    deployed = DeployedPolicy(policy, saved, processor, "insertion", temporal_ensemble=True)
    td = env.reset()
    action = deployed.act(td, first=True)
    belief = deployed.believed_task()
    # the observation the policy acted on was normalised with the task it believes, and so is the action
    looked = deployed.policy_input(td)["observation", "qpos"][0]
    torch.testing.assert_close(
        looked, processor.normalize_qpos(td["observation", "qpos"].float(), torch.tensor(belief))
    )
    torch.testing.assert_close(processor.normalize_action(action[None], torch.tensor([belief])),
                               deployed.tap.last["action_pred"][:, 0], atol=1e-5, rtol=1e-5)  # fmt: skip


def test_the_start_scene_is_the_episodes_first_object_state(tiny_dataset_root, tmp_path):
    """Every cached row carries its episode's first object state; training and deployment normalise it alike,
    and a deployed policy keeps the first observation's for the whole episode (``model.prototype_input=start``)."""
    from maeact.deploy import DeployedPolicy
    from maeact.modules import build_policy

    ds = _data(tiny_dataset_root, tmp_path, "model.prototype_input=start")
    for rows in ds.rows["train"] + ds.rows["val"]:
        for episode in rows["episode"].unique():
            ep = rows[rows["episode"] == episode]
            first = ep[ep["step"] == 0]["env_state"]
            assert first.shape[0] == 1 and torch.equal(ep["env_state_start"], first.expand_as(ep["env_state"]))
    batch = ds.processor.training_batch(ds.rows["train"][1][5:6])
    torch.testing.assert_close(
        batch["observation", "env_state_start"],
        ds.processor.training_batch(ds.rows["train"][1][:1])["observation", "env_state"],
    )
    recipe = load_recipe(None, ["data.tasks=[transfer_cube,insertion]", "model.observation=state",
                                "model.queries=mixture", "model.prototype_input=start", "model.chunk_size=10",
                                "model.hidden_dim=32", "model.ff_dim=64"])  # fmt: skip
    deployed = DeployedPolicy(build_policy(recipe.model).eval(), recipe, ds.processor, "insertion",
                              temporal_ensemble=True)  # fmt: skip
    env = AlohaEnv("insertion", cameras=(), max_steps=3)
    td = env.reset()
    start = deployed.policy_input(td)["observation", "env_state"]  # before the first step: the start itself
    td["action"] = deployed.act(td, first=True)
    td = env.step(td)["next"]
    td["observation", "env_state"] = td["observation", "env_state"] + 0.05  # the objects have moved
    later = deployed.policy_input(td)["observation"]
    torch.testing.assert_close(later["env_state_start"], start)
    assert not torch.allclose(later["env_state"], start)
    deployed.reset()  # a new episode forgets the old start
    torch.testing.assert_close(deployed.policy_input(td)["observation", "env_state_start"], later["env_state"])


def test_the_start_scene_carries_the_presence_flags(tiny_dataset_root, tmp_path):
    """With ``data.presence_flags`` the start scene says which objects exist, as the current state does: an
    absent object's zeros are no longer the same input as that object at its mean pose."""
    ds = _data(tiny_dataset_root, tmp_path, "model.prototype_input=start", "data.presence_flags=true")
    for task, rows in enumerate(ds.rows["train"]):
        batch = ds.processor.training_batch(rows[:4])
        start, current = batch["observation", "env_state_start"], batch["observation", "env_state"]
        assert start.shape == current.shape
        flags = ds.processor.stats.env_state_owned[task][::POSE_DIM].float()
        assert torch.equal(start[:, -flags.numel() :], flags.expand(4, -1))
