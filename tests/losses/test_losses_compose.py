"""The composed loss around a tiny real TensorDictSequential that writes the policy's keys (DESIGN keys table)."""

import sys
import textwrap
import types
from dataclasses import dataclass

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn
from torchrl.objectives import LossModule

import maeact.losses.compose
from maeact.losses import ExtraLossConfig, LossConfig, MAEACTLoss, build_loss

C, A, Z, N = 5, 14, 8, 2


class Posterior(nn.Module):
    """q(z | actions, qpos): mu, logvar and a reparameterised sample z."""

    def __init__(self) -> None:
        super().__init__()
        self.linear = nn.Linear(A + C * A, 2 * Z)

    def forward(self, qpos, action):
        mu, logvar = self.linear(torch.cat([qpos, action.flatten(1)], -1)).chunk(2, -1)
        return mu, logvar, mu + (0.5 * logvar).exp() * torch.randn_like(mu)


class Prototype(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.linear = nn.Linear(A + Z, N)

    def forward(self, qpos, z):
        logits = self.linear(torch.cat([qpos, z], -1))
        return logits, logits.softmax(-1)


class Head(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.linear = nn.Linear(A + Z, C * (A + 1))
        self.dropout = nn.Dropout(0.5)

    def forward(self, qpos, z):
        out = self.linear(self.dropout(torch.cat([qpos, z], -1))).unflatten(-1, (C, A + 1))
        return out[..., :A], out[..., A]


def make_policy(prototype: bool = True) -> TensorDictSequential:
    qpos = ("observation", "qpos")
    latent = [("latent", "mu"), ("latent", "logvar"), ("latent", "z")]
    modules = [TensorDictModule(Posterior(), in_keys=[qpos, "action"], out_keys=latent)]
    if prototype:
        modules.append(
            TensorDictModule(
                Prototype(), in_keys=[qpos, ("latent", "z")], out_keys=[("task", "logits"), ("task", "probs")]
            )
        )
    modules.append(TensorDictModule(Head(), in_keys=[qpos, ("latent", "z")], out_keys=["action_pred", "is_pad_pred"]))
    return TensorDictSequential(*modules)


def make_batch(per_task: int = 3) -> TensorDict:
    torch.manual_seed(0)
    b = N * per_task
    is_pad = torch.zeros(b, C, dtype=torch.bool)
    is_pad[0, 3:] = True
    return TensorDict(
        {
            ("observation", "qpos"): torch.randn(b, A),
            "action": torch.randn(b, C, A),
            "action_is_pad": is_pad,
            "task_id": torch.arange(N).repeat_interleave(per_task),
        },
        batch_size=[b],
    )


def total(out: TensorDict) -> torch.Tensor:
    return sum(v for k, v in out.items() if k.startswith("loss"))


class MyLoss(LossModule):
    """A user term: mean squared prediction, with a scale from the config."""

    @dataclass
    class _AcceptedKeys:
        action_pred: NestedKey = "action_pred"

    default_keys = _AcceptedKeys

    def __init__(self, scale: float = 1.0, num_tasks: int = 0) -> None:
        super().__init__()
        self.scale, self.num_tasks = scale, num_tasks

    def forward(self, td):
        loss = self.scale * td.get(self.tensor_keys.action_pred).pow(2).mean()
        return TensorDict(loss_mine=loss, mine_tasks=torch.tensor(float(self.num_tasks)))


MY_LOSS = f"{MyLoss.__module__}:MyLoss"


def test_defaults_are_act_plus_prototype_when_the_policy_has_one():
    assert list(build_loss(LossConfig(), make_policy(True), N).terms) == ["recon", "kl", "prototype"]
    assert list(build_loss(LossConfig(), make_policy(False), N).terms) == ["recon", "kl"]
    loss = build_loss(LossConfig(), make_policy(True), N)
    assert loss.weights == {"recon": 1.0, "kl": 10.0, "prototype": 1.0}


def test_weights_applied_and_all_metrics_returned():
    cfg = LossConfig(recon_weight=2.0, kl_weight=3.0, prototype_weight=0.5)
    loss = build_loss(cfg, make_policy(), N)
    out = loss(make_batch())
    for name, w in (("recon", 2.0), ("kl", 3.0), ("prototype", 0.5)):
        assert torch.allclose(out[f"loss_{name}"], w * out[f"unweighted_loss_{name}"])
    assert torch.allclose(out["total_loss"], total(out).detach())
    assert sorted(out.keys()) == sorted(loss.out_keys)
    assert {"l1", "l1_task0", "kl_task1", "task_accuracy", "task_accuracy_task1"} <= set(out.keys())
    assert all(not v.requires_grad for k, v in out.items() if not k.startswith("loss"))


def test_backward_reaches_the_policy_and_the_optimizer_updates_it():
    policy = make_policy()
    loss = build_loss(LossConfig(), policy, N)
    before = policy[2].module.linear.weight.detach().clone()
    opt = torch.optim.AdamW(loss.parameters(), lr=1e-2)
    total(loss(make_batch())).backward()
    assert all(p.grad is not None for p in policy.parameters())
    opt.step()
    assert not torch.equal(before, policy[2].module.linear.weight)  # the same parameters the evaluator runs


def test_policy_runs_once_in_the_loss_mode_and_keeps_its_own_mode():
    policy = make_policy()
    modes = []
    policy[2].module.register_forward_hook(lambda m, i, o: modes.append(m.dropout.training))
    loss = build_loss(LossConfig(), policy, N)
    policy.eval()  # e.g. left so by an evaluator
    batch = make_batch()
    loss(batch)
    assert modes == [True]
    assert not policy.training and not policy[2].module.dropout.training
    loss.eval()  # validation loss
    loss(batch)
    assert modes == [True, False]
    assert "action_pred" not in batch  # the caller's batch is left alone


def test_terms_on_and_off():
    assert list(build_loss(LossConfig(kl=False, prototype=False), make_policy(), N).terms) == ["recon"]
    out = build_loss(LossConfig(recon=False), make_policy(), N)(make_batch())
    assert "loss_recon" not in out and "loss_kl" in out


def test_latent_replaces_kl_and_takes_kl_weight_for_eq5():
    cfg = LossConfig(latent=True, latent_weight=2.0, symkl_weight=0.5, kl_weight=10.0, symkl_max=4.0)
    loss = build_loss(cfg, make_policy(), N)
    assert list(loss.terms) == ["recon", "latent", "prototype"]
    out = loss(make_batch())
    assert "loss_kl" not in out
    inner = -0.5 * out["symkl_bounded"] + 10.0 * out["kl_gaussian"]
    assert torch.allclose(out["unweighted_loss_latent"], inner)
    assert torch.allclose(out["loss_latent"], 2.0 * inner)
    assert out["symkl"] > 0
    with pytest.raises(ValueError, match=r"loss.latent=true replaces the plain kl term .* loss.kl=false"):
        build_loss(LossConfig(latent=True, kl=False), make_policy(), N)


def test_prototype_forced_on_without_a_prototype_is_an_error():
    with pytest.raises(ValueError, match=r"loss.prototype=true but the policy writes no \('task', 'logits'\)"):
        build_loss(LossConfig(prototype=True), make_policy(prototype=False), N)
    assert "prototype" not in build_loss(LossConfig(prototype=False), make_policy(), N).terms


def test_term_whose_keys_the_policy_does_not_write_is_an_error():
    policy = TensorDictSequential(TensorDictModule(nn.Linear(A, C * A), [("observation", "qpos")], ["flat"]))
    with pytest.raises(ValueError, match=r"loss.recon reads 'action_pred', which the policy does not write"):
        build_loss(LossConfig(), policy, N)


def test_custom_loss_by_import_path():
    cfg = OmegaConf.merge(
        OmegaConf.structured(LossConfig),
        {"kl": False, "extra": [{"target": MY_LOSS, "weight": 0.5, "kwargs": {"scale": 2.0}}]},
    )
    loss = build_loss(cfg, make_policy(), N)
    out = loss(make_batch())
    assert torch.allclose(out["loss_mine"], 0.5 * out["unweighted_loss_mine"])
    assert out["mine_tasks"].item() == N  # num_tasks passed because the constructor takes it
    total(out).backward()


@pytest.mark.parametrize(
    ("target", "message"),
    [
        ("no_such_pkg.mod:MyLoss", r"cannot import 'no_such_pkg.mod' \(No module named 'no_such_pkg'\)"),
        (f"{MyLoss.__module__}:Nope", r"has no attribute 'Nope'"),
        ("math:sqrt", r"is <built-in function sqrt>, not a torchrl LossModule subclass"),
        ("torch.nn.Linear", r"not a torchrl LossModule subclass"),
        ("MyLoss", r"is not an import path like 'my_pkg.my_mod:MyLoss'"),
    ],
)
def test_bad_import_path_has_a_one_line_error(target, message):
    with pytest.raises(ValueError, match=message) as err:
        build_loss(LossConfig(extra=[ExtraLossConfig(target=target)]), make_policy(), N)
    assert "\n" not in str(err.value)


def test_bad_custom_kwargs_and_key_collisions():
    bad = ExtraLossConfig(target=MY_LOSS, kwargs={"sclae": 2.0})
    with pytest.raises(ValueError, match="bad kwargs"):
        build_loss(LossConfig(extra=[bad]), make_policy(), N)
    twice = [ExtraLossConfig(target=MY_LOSS), ExtraLossConfig(target=MY_LOSS)]
    with pytest.raises(RuntimeError, match="writes 'loss_mine', which another term already wrote"):
        build_loss(LossConfig(extra=twice), make_policy(), N)(make_batch())


def test_docstring_custom_loss_example_works():
    doc = maeact.losses.compose.__doc__
    start = doc.index("my_pkg/smooth.py``::") + len("my_pkg/smooth.py``::")
    lines = []
    for line in doc[start:].splitlines()[1:]:
        if line.strip() and not line.startswith("    "):
            break
        lines.append(line)
    module = types.ModuleType("docstring_smooth_example")
    exec(textwrap.dedent("\n".join(lines)), module.__dict__)
    sys.modules[module.__name__] = module
    try:
        cfg = LossConfig(extra=[ExtraLossConfig(f"{module.__name__}:ActionSmoothness", 0.1, {"order": 2})])
        out = build_loss(cfg, make_policy(), N)(make_batch())
    finally:
        del sys.modules[module.__name__]
    assert torch.allclose(out["loss_smooth"], 0.1 * out["unweighted_loss_smooth"])
    assert torch.isfinite(out["smoothness"])


def test_set_keys_renames_in_every_term():
    policy = TensorDictSequential(
        TensorDictModule(Posterior(), [("observation", "qpos"), "action"], [("z", "m"), ("z", "lv"), ("z", "s")]),
        TensorDictModule(Head(), [("observation", "qpos"), ("z", "s")], ["pred", "pad_logits"]),
    )
    loss = MAEACTLoss(policy, {"kl": maeact.losses.KLLoss(N), "latent": maeact.losses.LatentDisentanglementLoss(N)})
    loss.set_keys(mu=("z", "m"), logvar=("z", "lv"))
    out = loss(make_batch())
    assert torch.allclose(out["unweighted_loss_kl"], out["kl_gaussian"])
    with pytest.raises(ValueError, match="'actoin' is not a key of any loss term"):
        loss.set_keys(actoin="a")


@pytest.mark.parametrize(
    ("cfg", "message"),
    [
        (LossConfig(kl_weight=-1.0), "loss.kl_weight must be a finite number >= 0"),
        (LossConfig(symkl_max=0.0), "loss.symkl_max must be > 0"),
        (LossConfig(recon=False, kl=False, prototype=False), "every loss term is off"),
    ],
)
def test_config_validation(cfg, message):
    with pytest.raises(ValueError, match=message):
        build_loss(cfg, make_policy(), N)
