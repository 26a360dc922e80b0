"""Loss terms against hand computations on tiny tensors (reference formulas written here, apart from the code)."""

import doctest
import math

import pytest
import torch
from tensordict import TensorDict
from torch import nn

import maeact.losses.compose
import maeact.losses.config
import maeact.losses.kl
import maeact.losses.latent
import maeact.losses.prototype
import maeact.losses.recon
from maeact.losses import KLLoss, LatentDisentanglementLoss, PrototypeLoss, ReconstructionLoss
from maeact.losses.latent import task_moments


def recon_batch(pred, target, is_pad, task_id):
    return TensorDict(
        action=target, action_pred=pred, action_is_pad=is_pad, task_id=torch.tensor(task_id), batch_size=[len(task_id)]
    )


def latent_batch(mu, logvar, task_id):
    return TensorDict(
        {("latent", "mu"): mu, ("latent", "logvar"): logvar, "task_id": torch.tensor(task_id)},
        batch_size=[len(task_id)],
    )


# ---------------------------------------------------------------- reconstruction (Eq. 1)


def test_recon_masked_l1_divides_by_valid_entries():
    target = torch.zeros(2, 3, 2)
    pred = torch.tensor([[[1.0, -2.0], [3.0, 0.0], [50.0, 50.0]], [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]])
    is_pad = torch.tensor([[False, False, True], [False, False, False]])
    out = ReconstructionLoss(num_tasks=1)(recon_batch(pred, target, is_pad, [0, 0]))
    # valid entries: sample 0 -> 2 steps x 2 dims = 4 (|1|+|-2|+|3|+|0| = 6); sample 1 -> 6 entries summing to 6
    assert out["loss_recon"].item() == pytest.approx(12 / 10)
    assert out["l1"].item() == pytest.approx(12 / 10)
    assert out["l1_task0"].item() == pytest.approx(12 / 10)


def test_recon_pads_affect_neither_value_nor_gradient():
    target = torch.randn(2, 4, 3)
    is_pad = torch.tensor([[False, False, True, True], [False, False, False, True]])
    pred = torch.randn(2, 4, 3)
    loss = ReconstructionLoss(num_tasks=1)
    base = loss(recon_batch(pred, target, is_pad, [0, 0]))["loss_recon"]
    wild = pred.clone()
    wild[is_pad] = torch.tensor([1e30, float("nan"), float("inf")])
    wild.requires_grad_(True)
    out = loss(recon_batch(wild, target, is_pad, [0, 0]))["loss_recon"]
    assert out.item() == pytest.approx(base.item())
    out.backward()
    assert torch.isfinite(wild.grad).all()
    assert (wild.grad[is_pad] == 0).all()
    assert (wild.grad[~is_pad] != 0).all()


def test_recon_sums_per_task_means_not_the_pooled_mean():
    # task 0: one sample with 1 valid step, error 1 per entry; task 1: two samples with 3 valid steps, error 3
    target = torch.zeros(3, 3, 2)
    pred = torch.tensor([1.0, 3.0, 3.0]).reshape(3, 1, 1).expand(3, 3, 2).clone()
    is_pad = torch.tensor([[False, True, True], [False, False, False], [False, False, False]])
    out = ReconstructionLoss(num_tasks=2)(recon_batch(pred, target, is_pad, [0, 1, 1]))
    assert out["l1_task0"].item() == pytest.approx(1.0)
    assert out["l1_task1"].item() == pytest.approx(3.0)
    assert out["loss_recon"].item() == pytest.approx(1.0 + 3.0)
    pooled = (1 * 2 * 1.0 + 6 * 2 * 3.0) / (2 + 12)
    assert out["l1"].item() == pytest.approx(pooled)


def test_recon_task_absent_from_batch():
    target = torch.zeros(2, 2, 1)
    pred = torch.tensor([[[1.0], [1.0]], [[2.0], [2.0]]])
    is_pad = torch.zeros(2, 2, dtype=torch.bool)
    out = ReconstructionLoss(num_tasks=3)(recon_batch(pred, target, is_pad, [0, 2]))
    assert out["loss_recon"].item() == pytest.approx(3.0)
    assert math.isnan(out["l1_task1"].item())
    assert sorted(out.keys()) == sorted(ReconstructionLoss(num_tasks=3).out_keys)


# ---------------------------------------------------------------- KL (Eq. 2)


def reference_kl(mu, logvar):
    """Closed form, elementwise: KL(N(m, s^2) || N(0, 1)) = log(1/s) + (s^2 + m^2) / 2 - 1/2, summed."""
    total = []
    for b in range(mu.shape[0]):
        acc = 0.0
        for d in range(mu.shape[1]):
            m, s = mu[b, d].item(), math.exp(0.5 * logvar[b, d].item())
            acc += math.log(1 / s) + (s**2 + m**2) / 2 - 0.5
        total.append(acc)
    return total


def test_kl_matches_closed_form_per_task():
    torch.manual_seed(0)
    mu, logvar = torch.randn(5, 3), torch.randn(5, 3)
    task_id = [0, 1, 1, 0, 1]
    out = KLLoss(num_tasks=2)(latent_batch(mu, logvar, task_id))
    kl = reference_kl(mu, logvar)
    kl0 = sum(kl[b] for b in (0, 3)) / 2
    kl1 = sum(kl[b] for b in (1, 2, 4)) / 3
    assert out["kl_task0"].item() == pytest.approx(kl0, rel=1e-5)
    assert out["kl_task1"].item() == pytest.approx(kl1, rel=1e-5)
    assert out["loss_kl"].item() == pytest.approx(kl0 + kl1, rel=1e-5)
    assert out["kl"].item() == pytest.approx(sum(kl) / 5, rel=1e-5)


def test_kl_with_one_task_is_act_kl():
    torch.manual_seed(1)
    mu, logvar = torch.randn(4, 32), torch.randn(4, 32)
    out = KLLoss(num_tasks=1)(latent_batch(mu, logvar, [0, 0, 0, 0]))
    act = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean()
    assert out["loss_kl"].item() == pytest.approx(act.item(), rel=1e-6)


# ---------------------------------------------------------------- latent disentanglement (Eqs. 4, 5, 15)


def reference_moments(mu, logvar, task_id, task):
    """Mixture moments by loops, in the form mean(var + mu^2) - mean^2."""
    rows = [b for b, t in enumerate(task_id) if t == task]
    mean, var = [], []
    for d in range(mu.shape[1]):
        m = sum(mu[b, d].item() for b in rows) / len(rows)
        second = sum(math.exp(logvar[b, d].item()) + mu[b, d].item() ** 2 for b in rows) / len(rows)
        mean.append(m)
        var.append(second - m**2)
    return mean, var


def reference_gauss_kl(m1, v1, m2, v2):
    """KL(N(m1, v1) || N(m2, v2)) for diagonal Gaussians, with its log terms, dim by dim."""
    return sum(
        0.5 * (math.log(b_var / a_var) + (a_var + (a - b) ** 2) / b_var - 1)
        for a, a_var, b, b_var in zip(m1, v1, m2, v2, strict=True)
    )


def reference_symkl(mu, logvar, task_id, tasks):
    moments = {t: reference_moments(mu, logvar, task_id, t) for t in tasks}
    k = len(tasks)
    total = 0.0
    for i in tasks:
        for j in tasks:
            if i != j:
                mi, vi = moments[i]
                mj, vj = moments[j]
                total += 0.5 * (reference_gauss_kl(mi, vi, mj, vj) + reference_gauss_kl(mj, vj, mi, vi))
    return total / (k * (k - 1))


def test_moment_matching():
    torch.manual_seed(2)
    mu, logvar = torch.randn(7, 3), torch.randn(7, 3)
    task_id = [0, 1, 0, 2, 1, 0, 2]
    mean, var, counts = task_moments(mu, logvar, torch.tensor(task_id), 4)
    assert counts.tolist() == [3, 2, 2, 0]
    for t in range(3):
        ref_mean, ref_var = reference_moments(mu, logvar, task_id, t)
        assert mean[t].tolist() == pytest.approx(ref_mean, rel=1e-5, abs=1e-6)
        assert var[t].tolist() == pytest.approx(ref_var, rel=1e-5)


@pytest.mark.parametrize(("num_tasks", "task_id"), [(2, [0, 1, 1, 0, 0]), (3, [0, 1, 2, 2, 1, 0, 2])])
def test_symkl_matches_hand_computation(num_tasks, task_id):
    torch.manual_seed(num_tasks)
    mu, logvar = torch.randn(len(task_id), 4), 0.5 * torch.randn(len(task_id), 4)
    loss = LatentDisentanglementLoss(num_tasks, symkl_max=None)
    out = loss(latent_batch(mu, logvar, task_id))
    ref = reference_symkl(mu, logvar, task_id, list(range(num_tasks)))
    assert out["symkl"].item() == pytest.approx(ref, rel=1e-5)
    assert out["symkl_bounded"].item() == pytest.approx(ref, rel=1e-5)
    kl = reference_kl(mu, logvar)
    kl_gaussian = sum(
        sum(kl[b] for b in range(len(task_id)) if task_id[b] == t) / task_id.count(t) for t in range(num_tasks)
    )
    assert out["kl_gaussian"].item() == pytest.approx(kl_gaussian, rel=1e-5)
    assert out["loss_latent"].item() == pytest.approx(-ref + kl_gaussian, rel=1e-5)


def test_latent_weights_and_kl_gaussian_is_the_per_task_kl():
    torch.manual_seed(3)
    mu, logvar = torch.randn(6, 4), torch.randn(6, 4)
    task_id = [0, 0, 1, 1, 1, 0]
    td = latent_batch(mu, logvar, task_id)
    out = LatentDisentanglementLoss(2, symkl_weight=0.3, kl_gaussian_weight=10.0, symkl_max=5.0)(td)
    kl = KLLoss(num_tasks=2)(td)
    assert out["kl_gaussian"].item() == pytest.approx(kl["loss_kl"].item(), rel=1e-6)
    expected = -0.3 * out["symkl_bounded"] + 10.0 * out["kl_gaussian"]
    assert out["loss_latent"].item() == pytest.approx(expected.item(), rel=1e-6)
    assert out["symkl_bounded"].item() == pytest.approx(5.0 * math.tanh(out["symkl"].item() / 5.0), rel=1e-5)


def test_symkl_counts_only_tasks_present():
    torch.manual_seed(4)
    mu, logvar = torch.randn(5, 3), torch.randn(5, 3)
    three = LatentDisentanglementLoss(3, symkl_max=None)(latent_batch(mu, logvar, [0, 2, 2, 0, 0]))
    ref = reference_symkl(mu, logvar, [0, 2, 2, 0, 0], [0, 2])
    assert three["symkl"].item() == pytest.approx(ref, rel=1e-5)
    assert math.isnan(three["kl_gaussian_task1"].item())
    one = LatentDisentanglementLoss(3)(latent_batch(mu, logvar, [1, 1, 1, 1, 1]))
    assert one["symkl"].item() == 0.0
    assert one["loss_latent"].item() == pytest.approx(one["kl_gaussian"].item())


def test_symkl_bound_far_apart_tasks_stays_finite_and_bounded():
    mu = torch.zeros(4, 32)
    mu[:2], mu[2:] = 1e6, -1e6
    mu.requires_grad_(True)
    logvar = torch.full((4, 32), -80.0, requires_grad=True)  # exp underflows towards 0
    td = latent_batch(mu, logvar, [0, 0, 1, 1])
    raw = LatentDisentanglementLoss(2, symkl_max=None, kl_gaussian_weight=0.0)(td)
    assert raw["loss_latent"].item() < -1e20  # what the bound protects against
    out = LatentDisentanglementLoss(2, symkl_max=10.0, kl_gaussian_weight=0.0)(td)
    assert torch.isfinite(out["loss_latent"])
    assert -10.0 - 1e-4 <= out["loss_latent"].item() <= -9.99
    out["loss_latent"].backward()
    assert torch.isfinite(mu.grad).all() and torch.isfinite(logvar.grad).all()
    assert mu.grad.abs().max() < 1e-3  # saturated: no further push apart
    mu.grad, logvar.grad = None, None
    full = LatentDisentanglementLoss(2, kl_gaussian_weight=10.0)(td)["loss_latent"]
    full.backward()
    assert torch.isfinite(full) and torch.isfinite(mu.grad).all() and torch.isfinite(logvar.grad).all()


def minimise_latent_loss(symkl_max, steps=100):
    torch.manual_seed(0)
    x = torch.randn(16, 8)
    task_id = torch.arange(16) % 2
    x[task_id == 1] += 1.0
    net = nn.Linear(8, 2 * 4)
    loss = LatentDisentanglementLoss(2, symkl_max=symkl_max, kl_gaussian_weight=1.0)
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    history = []
    for _ in range(steps):
        mu, logvar = net(x).chunk(2, dim=-1)
        out = loss(TensorDict({("latent", "mu"): mu, ("latent", "logvar"): logvar, "task_id": task_id}, [16]))
        opt.zero_grad()
        out["loss_latent"].backward()
        opt.step()
        history.append(out["loss_latent"].item())
    return history, mu.detach(), logvar.detach()


def test_symkl_bound_keeps_optimisation_stable():
    history, mu, logvar = minimise_latent_loss(symkl_max=10.0)
    assert all(math.isfinite(v) for v in history)
    assert min(history) >= -10.0  # bounded below by -symkl_weight * symkl_max
    assert abs(history[-1] - history[-10]) < 0.1  # settled, not drifting
    assert mu.abs().max() < 10 and logvar.min() > -10
    unbounded, _, _ = minimise_latent_loss(symkl_max=None)
    assert not (min(unbounded) > -1e3)  # the raw objective runs away (or to NaN) under the same optimiser


# ---------------------------------------------------------------- prototype (Eq. 16)


def test_prototype_cross_entropy_and_accuracy():
    logits = torch.tensor([[2.0, 0.0, 1.0], [0.0, 3.0, 0.0], [1.0, 1.0, 4.0], [0.0, 0.0, 0.0]])
    task_id = [0, 0, 2, 2]
    td = TensorDict({("task", "logits"): logits, "task_id": torch.tensor(task_id)}, [4])
    out = PrototypeLoss(num_tasks=3)(td)

    def ce(row, label):
        return -math.log(math.exp(row[label]) / sum(math.exp(v) for v in row))

    rows = logits.tolist()
    ce0 = (ce(rows[0], 0) + ce(rows[1], 0)) / 2
    ce2 = (ce(rows[2], 2) + ce(rows[3], 2)) / 2
    assert out["loss_prototype"].item() == pytest.approx(ce0 + ce2, rel=1e-6)
    assert out["task_ce_task0"].item() == pytest.approx(ce0, rel=1e-6)
    assert out["task_accuracy"].item() == pytest.approx(2 / 4)  # rows 0 and 2 right; row 3 argmax = 0
    assert out["task_accuracy_task0"].item() == pytest.approx(0.5)
    assert out["task_accuracy_task2"].item() == pytest.approx(0.5)
    assert math.isnan(out["task_accuracy_task1"].item())
    with pytest.raises(ValueError, match="3 classes but num_tasks=2"):
        PrototypeLoss(num_tasks=2)(td)


# ---------------------------------------------------------------- keys and docs


def test_set_keys_renames_what_a_term_reads():
    target, pred = torch.zeros(1, 2, 1), torch.ones(1, 2, 1)
    td = TensorDict(
        {"target": target, ("out", "pred"): pred, "mask": torch.zeros(1, 2, dtype=torch.bool), "t": torch.tensor([0])},
        [1],
    )
    loss = ReconstructionLoss(num_tasks=1)
    loss.set_keys(action="target", action_pred=("out", "pred"), action_is_pad="mask", task_id="t")
    assert loss(td)["loss_recon"].item() == pytest.approx(1.0)
    assert loss.in_keys == ["target", ("out", "pred"), "mask", "t"]
    with pytest.raises(ValueError, match="not an accepted tensordict key"):
        loss.set_keys(actions="target")


def test_outputs_are_detached_except_the_loss():
    mu = torch.randn(4, 3, requires_grad=True)
    out = LatentDisentanglementLoss(2)(latent_batch(mu, torch.zeros(4, 3), [0, 1, 0, 1]))
    assert out["loss_latent"].requires_grad
    assert not any(v.requires_grad for k, v in out.items() if k != "loss_latent")


@pytest.mark.parametrize(
    "module",
    [
        maeact.losses.recon,
        maeact.losses.kl,
        maeact.losses.latent,
        maeact.losses.prototype,
        maeact.losses.compose,
        maeact.losses.config,
    ],
)
def test_docstring_examples_run(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
