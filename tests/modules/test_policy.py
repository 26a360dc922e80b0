"""build_policy for every ablation row: keys and shapes, task selection, inference without task_id, sizes."""

from __future__ import annotations

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from maeact.modules.config import ModelConfig
from maeact.modules.policy import build_policy, parameter_groups
from maeact.modules.summary import COMPONENTS, format_parameter_table, parameter_table

C, S, H, W = 10, 21, 32, 48


def tiny(**overrides) -> ModelConfig:
    base = {
        "hidden_dim": 32,
        "ff_dim": 64,
        "nheads": 4,
        "enc_layers": 1,
        "cvae_layers": 1,
        "chunk_size": C,
        "latent_dim": 8,
        "dropout": 0.0,
        "observation": "state",
        "env_state_dim": S,
    }
    return ModelConfig(**{**base, **overrides})


def batch(cfg: ModelConfig, size: int = 3, train: bool = True) -> TensorDict:
    obs = {"qpos": torch.randn(size, 14)}
    if cfg.observation == "images":
        obs["images"] = {cam: torch.randint(0, 256, (size, 3, H, W), dtype=torch.uint8) for cam in cfg.cameras}
    else:
        obs["env_state"] = torch.randn(size, S)
    data = {"observation": obs}
    if train:
        is_pad = torch.zeros(size, C, dtype=torch.bool)
        is_pad[0, C // 2 :] = True
        data |= {
            "action": torch.randn(size, C, 14),
            "action_is_pad": is_pad,
            "task_id": torch.arange(size) % cfg.num_tasks,
        }
    return TensorDict(data, batch_size=[size])


ROWS = [(q, h) for q in ("positional", "expert", "mixture") for h in ("shared", "task")]


@pytest.mark.parametrize("num_tasks", [1, 3])
@pytest.mark.parametrize(("queries", "heads"), ROWS)
def test_state_policy_shapes_every_row(queries, heads, num_tasks):
    cfg = tiny(queries=queries, heads=heads, num_tasks=num_tasks)
    policy = build_policy(cfg)
    out = policy(batch(cfg))
    assert out["action_pred"].shape == (3, C, 14)
    assert out["is_pad_pred"].shape == (3, C)
    assert out["queries"].shape == out["decoder", "hidden"].shape == (3, C, 32)
    assert out["encoder", "memory"].shape == (3, 3, 32)  # [latent, qpos, env_state]
    for key in ("mu", "logvar", "z"):
        assert out["latent", key].shape == (3, 8)
    assert (("task", "probs") in out.keys(True)) is cfg.has_prototype
    if cfg.has_prototype:
        assert out["task", "logits"].shape == out["task", "probs"].shape == (3, num_tasks)
    out["action_pred"].sum().backward()
    policy.eval()
    with torch.no_grad():
        inferred = policy(batch(cfg, 2, train=False))
    assert inferred["action_pred"].shape == (2, C, 14)
    assert not inferred["latent", "z"].any()


@pytest.mark.parametrize(
    ("cameras", "queries", "heads"), [(["top"], "positional", "shared"), (["top", "angle"], "mixture", "task")]
)
def test_image_policy_shapes(cameras, queries, heads):
    cfg = tiny(observation="images", cameras=cameras, queries=queries, heads=heads, num_tasks=2)
    policy = build_policy(cfg)
    assert all(("observation", "images", cam) in policy.in_keys for cam in cameras)
    out = policy(batch(cfg, 2))
    tokens = len(cameras) * -(-H // 32) * -(-W // 32)  # ResNet stride 32, rounded up
    assert out["tokens", "obs"].shape == (2, tokens, 32)
    assert out["encoder", "memory"].shape == (2, 2 + tokens, 32)
    assert out["action_pred"].shape == (2, C, 14)


@pytest.mark.parametrize("queries", ["expert", "mixture"])
def test_inference_never_reads_task_id(queries):
    cfg = tiny(queries=queries, heads="task", num_tasks=3, selection="teacher")
    policy = build_policy(cfg).eval()
    obs = batch(cfg, 4, train=False)
    with torch.no_grad():
        reference = policy(obs.clone())["action_pred"]
        for task_id in (torch.zeros(4, dtype=torch.long), torch.tensor([2, 1, 0, 2])):
            torch.testing.assert_close(policy(obs.clone().set("task_id", task_id))["action_pred"], reference)
        # the same labels do change a teacher-selected policy in training mode, so the check above can fail
        policy.train()
        labels = policy(obs.clone().set("task_id", torch.tensor([2, 1, 0, 2])))["action_pred"]
        assert not torch.allclose(labels, reference)


def test_prototype_argmax_selects_expert_and_head():
    cfg = tiny(queries="expert", heads="task", num_tasks=3)
    policy = build_policy(cfg).eval()
    psi = next(m.module for m in policy.module if type(m.module).__name__ == "TaskPrototype")
    with torch.no_grad():
        psi.classifier.weight.zero_()
        psi.classifier.bias.copy_(torch.tensor([0.0, 0.0, 5.0]))
        out = policy(batch(cfg, 2, train=False))
    queries_module = next(m.module for m in policy.module if type(m.module).__name__ == "ExpertQueries")
    heads = next(m.module for m in policy.module if type(m.module).__name__ == "TaskHeads")
    with torch.no_grad():
        e = queries_module.expert_embeddings()
        torch.testing.assert_close(out["queries"], e[[2, 2]])
        torch.testing.assert_close(out["action_pred"], heads.action_heads[2](out["decoder", "hidden"]))


def test_build_policy_accepts_omegaconf():
    recipe = OmegaConf.create({"observation": "state", "env_state_dim": S, "hidden_dim": 32, "ff_dim": 64})
    policy = build_policy(OmegaConf.merge(recipe, {"chunk_size": C, "enc_layers": 1, "cvae_layers": 1}))
    assert policy(batch(tiny(), 2))["action_pred"].shape == (2, C, 14)


def _reference(**overrides) -> ModelConfig:
    return ModelConfig(decoder_layers=7, **overrides)


def test_act_reference_parameter_count_is_exact():
    rows = dict(parameter_table(build_policy(_reference())))
    assert rows["total"] == 83_923_087
    assert rows == {
        "backbone": 11_166_912,
        "cvae encoder": 4 * 4_333_184 + 512 + 7_680 + 7_680 + 32_832,
        "transformer encoder": 4 * 4_333_184,
        "transformer decoder": 7 * 5_384_832 + 1_024,
        "prototype": 0,
        "queries": 51_200,
        "heads": 7_182 + 513,
        "other": 262_656 + 7_680 + 16_896 + 1_024,
        "total": 83_923_087,
    }


@pytest.mark.parametrize("queries", ["expert", "mixture"])
def test_mae_act_reference_parameter_count(queries):
    rows = dict(parameter_table(build_policy(_reference(queries=queries, heads="task", num_tasks=2))))
    assert rows["total"] == 85_134_495
    assert rows["queries"] == 204_800 + 2 * 524_800
    assert rows["prototype"] == 1_026
    assert rows["heads"] == 2 * 7_182 + 513


def test_parameter_table_format_and_groups():
    policy = build_policy(tiny(observation="images", queries="mixture", heads="task", num_tasks=2))
    rows = parameter_table(policy)
    assert [name for name, _ in rows] == [*COMPONENTS, "total"]
    trainable = sum(p.numel() for p in policy.parameters() if p.requires_grad)
    assert rows[-1] == ("total", trainable) and sum(n for _, n in rows[:-1]) == trainable
    text = format_parameter_table(rows)
    assert "total" in text and f"{trainable:,}" in text
    groups = parameter_groups(policy, lr=1e-4, backbone_lr=1e-5)
    assert [(g["name"], g["lr"]) for g in groups] == [("backbone", 1e-5), ("rest", 1e-4)]
    assert sum(p.numel() for p in groups[0]["params"]) == 11_166_912
    assert sum(p.numel() for g in groups for p in g["params"]) == trainable
    torch.optim.AdamW(groups, weight_decay=1e-4)
    state_groups = parameter_groups(build_policy(tiny()), lr=1e-4, backbone_lr=1e-5)
    assert [g["name"] for g in state_groups] == ["rest"]


def test_docstring_examples_run():
    import doctest

    from maeact.modules import config, executors, policy, summary

    for module in (config, executors, policy, summary):
        result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
        assert result.attempted > 0 and result.failed == 0, module.__name__


def _library_copy(policy):
    """The same modules (shared weights) wrapped in the library's TensorDictModule."""
    from tensordict.nn import TensorDictModule, TensorDictSequential

    return TensorDictSequential(*(TensorDictModule(m.module, m.in_keys, m.out_keys) for m in policy.module))


@pytest.mark.parametrize("train", [True, False])
def test_policy_modules_write_what_the_library_writes_without_from_any(train, monkeypatch):
    """PolicyModule only skips TensorDict.from_any (an identity for tensors, but a sys.path scan per output)."""
    from tensordict import TensorDict as TD

    cfg = tiny(queries="mixture", heads="task", num_tasks=3)
    torch.manual_seed(0)
    policy = build_policy(cfg).eval()
    data = batch(cfg, train=train)
    calls = []
    original = TD.from_any.__func__
    monkeypatch.setattr(TD, "from_any", classmethod(lambda cls, obj, **kw: calls.append(1) or original(cls, obj, **kw)))
    with torch.no_grad():
        torch.manual_seed(1)  # the posterior samples z when the action chunk is given
        ours = policy(data.clone())
        assert calls == []  # no output took the library's conversion
        torch.manual_seed(1)
        theirs = _library_copy(policy)(data.clone())
    assert len(calls) == sum(len(m.out_keys) for m in policy.module)  # the library converts every output
    assert set(ours.keys(True, True)) == set(theirs.keys(True, True))
    for key in theirs.keys(True, True):
        assert torch.equal(ours[key], theirs[key]), key


def test_policy_module_with_an_output_tensordict_takes_the_library_path():
    cfg = tiny()
    first = build_policy(cfg).module[0]  # state tokens
    data = batch(cfg, train=False)
    out = first(data, tensordict_out=TensorDict())
    assert set(out.keys(True, True)) == {tuple(k) if isinstance(k, tuple) else k for k in first.out_keys}
    assert not any(k in data.keys(True, True) for k in first.out_keys)  # written to the given tensordict only
