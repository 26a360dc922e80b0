"""Chunk execution and temporal ensembling over a batch of envs, checked against direct recomputation."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from maeact.modules.config import ModelConfig
from maeact.modules.executors import ChunkExecutor, TemporalEnsemble
from maeact.modules.policy import build_policy

B, C, A = 3, 5, 2
QPOS = ("observation", "qpos")


class RandomChunks:
    """A policy function: a fresh random chunk per queried env, recorded as (env id, chunk)."""

    def __init__(self) -> None:
        self.calls: list[list[tuple[int, torch.Tensor]]] = []

    def __call__(self, qpos: torch.Tensor) -> torch.Tensor:
        chunks = torch.randn(qpos.shape[0], C, A)
        self.calls.append([(int(env), chunk) for env, chunk in zip(qpos[:, 0], chunks, strict=True)])
        return chunks


def recording_policy() -> tuple[TensorDictModule, RandomChunks]:
    record = RandomChunks()
    return TensorDictModule(record, in_keys=[QPOS], out_keys=["action_pred"]), record


def step_input(is_init: list[bool], batched: bool = True) -> TensorDict:
    qpos = torch.arange(B, dtype=torch.float32)[:, None].expand(B, 14).clone()
    td = TensorDict({"observation": {"qpos": qpos}, "is_init": torch.tensor(is_init)[:, None]}, batch_size=[B])
    return td if batched else td[0]


@pytest.mark.parametrize("k", [0.3, -0.3])  # large enough that a wrong weight order shows; both signs
def test_temporal_ensemble_matches_direct_weighted_average(k):
    torch.manual_seed(0)
    policy, record = recording_policy()
    executor = TemporalEnsemble(policy, k=k)
    history: list[list[tuple[int, torch.Tensor]]] = [[] for _ in range(B)]  # (query step, chunk) since reset
    resets = {0: range(B), 7: [1], 13: [0, 2]}
    for step in range(24):
        is_init = [env in resets.get(step, ()) for env in range(B)]
        action = executor(step_input(is_init))["action"]
        for env in range(B):
            if is_init[env]:
                history[env] = []
            history[env].append((step, record.calls[-1][env][1]))
            # all predictions for this step, oldest first; i = 0 is the oldest
            preds = [chunk[step - s] for s, chunk in history[env] if step - s < C]
            weights = torch.tensor([math.exp(-k * i) for i in range(len(preds))])
            expected = (weights[:, None] * torch.stack(preds)).sum(0) / weights.sum()
            torch.testing.assert_close(action[env], expected)
    assert len(record.calls) == 24 and all(len(call) == B for call in record.calls)


def test_temporal_ensemble_strongly_negative_k_plays_the_newest_chunk():
    """k -> -inf is receding-horizon control: each step plays the latest query's first action (no overflow: at
    k = -1000 the plain exp(-k i) is inf for every i > 0)."""
    torch.manual_seed(0)
    policy, record = recording_policy()
    executor = TemporalEnsemble(policy, k=-1000.0)
    for step in range(C + 5):
        action = executor(step_input([step == 0] * B))["action"]
        torch.testing.assert_close(action, torch.stack([chunk[0] for _, chunk in record.calls[-1]]))


def test_temporal_ensemble_reset_method_and_first_step():
    policy, record = recording_policy()
    executor = TemporalEnsemble(policy)
    no_init = step_input([False] * B)
    del no_init["is_init"]
    for _ in range(3):
        executor(no_init.clone())
    executor.reset()
    action = executor(no_init.clone())["action"]
    torch.testing.assert_close(action, torch.stack([chunk[0] for _, chunk in record.calls[-1]]))


@pytest.mark.parametrize("execute_steps", [None, 2])
def test_chunk_executor_queries_every_c_steps_per_env(execute_steps):
    policy, record = recording_policy()
    executor = ChunkExecutor(policy, execute_steps)
    interval = execute_steps or C
    resets = {0: range(B), 6: [2]}
    queried_at: list[list[int]] = [[] for _ in range(B)]
    playing: list[torch.Tensor | None] = [None] * B
    for step in range(20):
        is_init = [env in resets.get(step, ()) for env in range(B)]
        calls_before = len(record.calls)
        announced = executor.queries_next()  # what a rollout reads to skip rendering between queries
        action = executor(step_input(is_init))["action"]
        assert len(record.calls) - calls_before <= 1, "at most one batched policy call per step"
        assert (len(record.calls) > calls_before) == (announced or any(is_init))
        for call in record.calls[calls_before:]:
            for env, chunk in call:
                queried_at[env].append(step)
                playing[env] = chunk
        for env in range(B):
            torch.testing.assert_close(action[env], playing[env][step - queried_at[env][-1]])
    assert queried_at[0] == queried_at[1] == list(range(0, 20, interval))
    assert queried_at[2] == [s for s in range(0, 6, interval)] + list(range(6, 20, interval))


def test_chunk_executor_rejects_interval_longer_than_chunk():
    policy, _ = recording_policy()
    with pytest.raises(ValueError, match="exceeds the policy's chunk length"):
        ChunkExecutor(policy, C + 1)(step_input([True] * B))


@pytest.mark.parametrize("executor_cls", [ChunkExecutor, TemporalEnsemble])
def test_executors_accept_a_single_unbatched_env(executor_cls):
    policy, _ = recording_policy()
    executor = executor_cls(policy)
    for first in (True, False):
        td = step_input([first] * B, batched=False)
        assert executor(td)["action"].shape == (A,)


@pytest.mark.parametrize("executor_cls", [ChunkExecutor, TemporalEnsemble])
def test_executors_pass_only_observations_to_a_real_policy(executor_cls):
    """An env action and a task label left in the rollout tensordict must not reach the policy."""
    cfg = ModelConfig(
        observation="state",
        env_state_dim=7,
        hidden_dim=16,
        ff_dim=32,
        nheads=2,
        enc_layers=1,
        cvae_layers=1,
        chunk_size=C,
        latent_dim=4,
        num_tasks=2,
        queries="mixture",
        heads="task",
        selection="teacher",
    )
    policy = build_policy(cfg).eval()
    obs = TensorDict(
        {
            "observation": {"qpos": torch.randn(B, 14), "env_state": torch.randn(B, 7)},
            "is_init": torch.ones(B, 1, dtype=torch.bool),
        },
        batch_size=[B],
    )
    clean = executor_cls(policy)(obs.clone())["action"]
    dirty = obs.clone().set("action", torch.randn(B, 14)).set("task_id", torch.tensor([1, 0, 1]))
    torch.testing.assert_close(executor_cls(policy)(dirty)["action"], clean)
    with torch.no_grad():
        torch.testing.assert_close(clean, policy(obs.clone())["action_pred"][:, 0])
