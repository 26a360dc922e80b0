"""Training options of the study (issue 9): LR schedule, weight EMA, selection rollouts, gradient methods."""

from __future__ import annotations

import csv
import itertools
import json
import math
from pathlib import Path

import pytest
import torch
from torch import nn

from maeact.analysis.metrics import write_metrics_file
from maeact.checkpoint import load_policy, read_checkpoint
from maeact.config import RecipeError, load_recipe
from maeact.evaluation import EVAL_SEED_BASE, SELECTION_SEED_BASE, eval_seeds
from maeact.training import train
from maeact.training.ema import EMAWeights
from maeact.training.hooks import SaveCheckpoints
from maeact.training.schedule import lr_factor
from maeact.training.stepper import pcgrad
from tests.conftest import TINY_MAE_ACT

TINY = [*TINY_MAE_ACT, "loss.latent=true", "train.lr=1e-3", "train.lr_backbone=1e-3", "train.device=cpu",
        "train.num_threads=1", "train.log_every=1", "train.val_batches=1"]  # fmt: skip


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("cache")


def tiny(root: Path, cache: Path, out: Path, *overrides: str):
    return load_recipe(None, [*TINY, f"data.root={root}", f"data.cache_dir={cache}", f"out={out}", *overrides])


def scalars(out: Path, name: str) -> list[tuple[int, float]]:
    with open(out / "metrics" / "scalars" / f"{name}.csv") as f:
        return [(int(step), float(value)) for step, value in csv.reader(f)]


# -- schedule --------------------------------------------------------------------------------------------------
def test_warmup_then_cosine_reaches_the_floor_at_the_last_step():
    f = [lr_factor(s, schedule="cosine", warmup=10, steps=110, min_ratio=0.1) for s in range(110)]
    assert f[0] == pytest.approx(0.1) and f[9] == pytest.approx(1.0)  # linear warm-up to the full rate
    assert f[10] == pytest.approx(1.0) and f[60] == pytest.approx(0.55)  # cosine midpoint
    assert all(a >= b for a, b in itertools.pairwise(f[10:]))
    assert lr_factor(110, schedule="cosine", warmup=10, steps=110, min_ratio=0.1) == pytest.approx(0.1)
    assert lr_factor(50, schedule="constant", warmup=10, steps=110, min_ratio=0.1) == 1.0


def test_trained_learning_rate_follows_the_schedule(tiny_dataset_root, cache_dir, tmp_path):
    recipe = tiny(tiny_dataset_root, cache_dir, tmp_path / "run", "train.steps=8", "train.lr_schedule=cosine",
                  "train.warmup_steps=2", "train.val_every=8", "train.ckpt_every=8")  # fmt: skip
    out = train(recipe, progress=False)
    logged = [v for _, v in scalars(out, "train/lr_rest")]
    # logged after step s: the rate that step s + 1 will use
    expected = [1e-3 * lr_factor(s, schedule="cosine", warmup=2, steps=8, min_ratio=0.0) for s in range(1, 9)]
    assert logged == pytest.approx(expected)


# -- EMA -------------------------------------------------------------------------------------------------------
def test_ema_follows_the_moving_average_and_swaps_back():
    net = nn.Linear(2, 1, bias=False)
    with torch.no_grad():
        net.weight.fill_(0.0)
    ema = EMAWeights(net, decay=0.5)
    with torch.no_grad():
        net.weight.fill_(1.0)
    ema.update()  # warm-up decay min(0.5, 1/10) = 0.1: shadow = 0.1 * 0 + 0.9 * 1
    assert ema.shadow[0].flatten().tolist() == pytest.approx([0.9, 0.9])
    with ema.applied():
        assert net.weight.flatten().tolist() == pytest.approx([0.9, 0.9])
    assert net.weight.flatten().tolist() == [1.0, 1.0]
    assert ema.model_state(net)["weight"].flatten().tolist() == pytest.approx([0.9, 0.9])


def test_ema_run_resumes_exactly_and_evaluates_the_average(tiny_dataset_root, cache_dir, tmp_path, monkeypatch):
    common = ("train.steps=6", "train.val_every=3", "train.ckpt_every=3", "train.ema=0.9",
              "train.lr_schedule=cosine", "train.warmup_steps=2")  # fmt: skip
    whole = train(tiny(tiny_dataset_root, cache_dir, tmp_path / "whole", *common), progress=False)

    class Interrupted(Exception):
        pass

    original = SaveCheckpoints.__call__

    def save_then_stop(self):
        original(self)
        if self.state.step == 3:
            raise Interrupted

    split = tmp_path / "split"
    monkeypatch.setattr(SaveCheckpoints, "__call__", save_then_stop)
    with pytest.raises(Interrupted):
        train(tiny(tiny_dataset_root, cache_dir, split, *common), progress=False)
    monkeypatch.setattr(SaveCheckpoints, "__call__", original)
    train(tiny(tiny_dataset_root, cache_dir, split, *common, "resume=true"), progress=False)
    a, b = read_checkpoint(whole / "last.pt"), read_checkpoint(split / "last.pt")
    for part in ("model", "ema"):
        for key in a[part]:
            assert torch.equal(a[part][key], b[part][key]), (part, key)
    assert scalars(whole, "train/lr_rest") == scalars(split, "train/lr_rest")
    assert scalars(whole, "val/total_loss") == scalars(split, "val/total_loss")
    # the run's policy is the average; the raw weights stay available
    averaged, _, _ = load_policy(whole / "last.pt")
    raw, _, _ = load_policy(whole / "last.pt", ema=False)
    name = next(k for k in a["ema"] if not torch.equal(a["ema"][k], a["model"][k]))
    assert torch.equal(averaged.state_dict()[name], a["ema"][name])
    assert torch.equal(raw.state_dict()[name], a["model"][name])


# -- selection rollouts ----------------------------------------------------------------------------------------
def test_selection_seeds_are_disjoint_from_the_reported_ones():
    episodes = 1000
    reported = {s + i for s in eval_seeds(5) for i in range(episodes)}
    selection = {s + i for s in eval_seeds(5, SELECTION_SEED_BASE) for i in range(episodes)}
    assert not reported & selection
    assert eval_seeds(2) == [EVAL_SEED_BASE, 2 * EVAL_SEED_BASE]  # the reported seeds did not move


def test_selection_rollouts_keep_best_success_and_no_snapshot(tiny_dataset_root, cache_dir, tmp_path):
    overrides = ["train.steps=4", "train.eval_every=2", "train.eval_episodes=2", "train.eval_max_steps=5",
                 "train.val_every=2", "train.eval_group=1"]  # fmt: skip
    out = train(tiny(tiny_dataset_root, cache_dir, tmp_path / "run", *overrides), progress=False)
    for step in (2, 4):
        folder = out / "eval" / f"step_{step}"
        report = json.loads((folder / "eval.json").read_text())
        assert {e["seed"] for e in report["episodes"]} == {SELECTION_SEED_BASE}
        assert report["protocol"]["group"] == 1  # train.eval_group (null: the default G)
        assert sorted(p.name for p in folder.iterdir()) == ["eval.json", "table.md"]  # no checkpoint left behind
    assert not list(out.glob(".*snapshot*"))
    assert [s for s, _ in scalars(out, "eval/success_mean")] == [2, 4]
    assert [v for _, v in scalars(out, "eval/episodes_insertion")] == [2.0, 2.0]
    for step, value in scalars(out, "eval/stage_1_insertion"):  # where episodes stop, kept beside success
        report = json.loads((out / "eval" / f"step_{step}" / "eval.json").read_text())
        assert value == pytest.approx(report["summary"]["insertion"]["te"]["stage_1"]["mean"])
    # viz/selection_curve.py reads the same curve from the run's reports and from a study's metrics.csv
    from viz.selection_curve import selection_curve as curve

    copy = tmp_path / "study" / "row" / "seed0"
    write_metrics_file(out, copy)  # as a study job keeps a run's curves
    from_reports, from_copy = curve(out), curve(copy)
    assert list(from_reports["steps"]) == [2, 4] and from_reports["tasks"] == ["insertion", "transfer_cube"]
    flat = [(step, task, key, value) for step, row in from_reports["steps"].items() for task, cell in row.items()
            if task != "mean" for key, value in cell.items()]  # fmt: skip
    assert any(key == "stage" and value is not None for *_, key, value in flat)
    for step, task, key, value in flat:
        copied = from_copy["steps"][step][task][key]
        assert copied == value if value is None else copied == pytest.approx(value)
    best = read_checkpoint(out / "best_success.pt")
    assert best["step"] == 4  # all-zero successes at this size: ties go to the later step
    assert read_checkpoint(out / "last.pt")["extra"]["best_success"] == 0.0


# -- gradient methods ------------------------------------------------------------------------------------------
def test_pcgrad_removes_only_the_conflicting_component():
    a, b = torch.tensor([1.0, 0.0]), torch.tensor([-1.0, 1.0])
    combined = pcgrad([a, b])
    # a loses its component along b: a - (-1/2) b = [0.5, 0.5]; b loses its component along a: [0, 1]
    assert combined.tolist() == pytest.approx([0.5, 1.5])
    c = torch.tensor([0.0, 2.0])
    assert pcgrad([a, c]).tolist() == [1.0, 2.0]  # no conflict: the plain sum


def test_task_losses_split_the_total_except_the_cross_task_term(tiny_dataset_root, cache_dir):
    from maeact.data.dataset import TaskDatasets
    from maeact.losses import build_loss
    from maeact.modules import build_policy

    recipe = tiny(tiny_dataset_root, cache_dir, Path("unused"))
    data = TaskDatasets.build(recipe.data, chunk_size=recipe.model.chunk_size, observation="state", progress=False)
    batch = next(data.batches("train", 4, generator=torch.Generator().manual_seed(0)))
    torch.manual_seed(0)  # the weights too: not whatever the tests before left in the global generator
    loss = build_loss(recipe.loss, build_policy(recipe.model), num_tasks=2)
    loss.per_task = True
    out = loss(batch)
    total = sum(v for k, v in out.items() if k.startswith("loss"))
    cross = total - out["task_losses"].sum()
    symkl = out["loss_latent"] - loss.weights["latent"] * loss.terms["latent"].kl_gaussian_weight * sum(
        out[f"kl_gaussian_task{t}"] for t in range(2)
    )
    assert out["task_losses"].shape == (2,) and out["task_losses"].requires_grad
    # a difference of fp32 sums of the total's size (~130 here, where one ulp is 1.5e-5): tolerance relative to it
    tolerance = 1e-6 * (1.0 + float(total.detach().abs()))
    assert float(cross.detach()) == pytest.approx(float(symkl.detach()), abs=tolerance)


@pytest.mark.parametrize("method", ["sum", "pcgrad"])
def test_gradient_cosine_is_logged_and_pcgrad_trains(tiny_dataset_root, cache_dir, tmp_path, method):
    out = train(tiny(tiny_dataset_root, cache_dir, tmp_path / method, "train.steps=12", "train.val_every=12",
                     f"train.grad_method={method}", "train.grad_cosine_every=3"), progress=False)  # fmt: skip
    cosine = scalars(out, "train/grad_cosine")
    assert [s for s, _ in cosine] == ([3, 6, 9, 12] if method == "sum" else list(range(1, 13)))
    assert all(-1.0 <= v <= 1.0 and math.isfinite(v) for _, v in cosine)
    losses = [v for _, v in scalars(out, "train/total_loss")]
    assert losses[-1] < losses[0]


# -- validation ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("train.lr_schedule=step", "train.lr_schedule must be one of constant|cosine"),
        ("train.ema=1.5", "train.ema must be a decay in"),
        ("train.grad_method=nash", "train.grad_method must be one of sum|pcgrad"),
        ("train.ckpt_every=0", "train.ckpt_every must be >= 1"),
        ("train.eval_episodes=0", "train.eval_episodes must be >= 1"),
        ("train.lr_min_ratio=2", "train.lr_min_ratio must be in"),
    ],
)
def test_bad_training_options_are_one_line(override, message):
    with pytest.raises(RecipeError, match=message):
        load_recipe("mini/act_unified", [override])


# -- the K variant ---------------------------------------------------------------------------------------------
def test_free_bits_leave_small_kl_unpenalised():
    from maeact.losses.kl import task_kl

    mu = torch.tensor([[0.1, 1.0], [0.1, 1.0], [0.0, 0.0]], requires_grad=True)
    logvar = torch.zeros(3, 2)
    task_id = torch.tensor([0, 0, 1])
    plain, _ = task_kl(mu, logvar, task_id, 2)
    free, _ = task_kl(mu, logvar, task_id, 2, free_bits=0.1)
    assert plain.tolist() == pytest.approx([0.005 + 0.5, 0.0])
    assert free.tolist() == pytest.approx([0.1 + 0.5, 0.2])  # each dim counts >= 0.1 nats
    free[0].backward()
    assert mu.grad[:, 0].tolist() == [0.0, 0.0, 0.0]  # dim 0 is inside its free bits: no pull to the prior
    assert mu.grad[0, 1].item() == pytest.approx(0.5)


# -- presence flags --------------------------------------------------------------------------------------------
def test_presence_flags_mark_which_objects_exist_in_training_and_deployment(tiny_dataset_root, cache_dir, tmp_path):
    from maeact.checkpoint import load_policy
    from maeact.data.dataset import TaskDatasets
    from maeact.deploy import DeployedPolicy
    from maeact.envs.aloha import AlohaEnv

    recipe = tiny(tiny_dataset_root, cache_dir, tmp_path / "run", "data.presence_flags=true", "train.steps=2",
                  "train.val_every=2")  # fmt: skip
    assert recipe.model.env_state_dim == 3 * 7 + 3  # cube, peg, socket slots + one flag per object kind
    data = TaskDatasets.build(recipe.data, chunk_size=recipe.model.chunk_size, observation="state", progress=False)
    batch = next(data.batches("train", 3, generator=torch.Generator().manual_seed(0)))
    state, task = batch["observation", "env_state"], batch["task_id"]
    assert state.shape[-1] == 24
    expected = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])[task]  # cube | peg, socket
    assert torch.equal(state[:, -3:], expected)
    assert torch.all(state[task == 0, 7:21] == 0) and torch.all(state[task == 1, :7] == 0)

    out = train(recipe, progress=False)
    policy, saved, processor = load_policy(out / "last.pt")
    assert processor.presence_flags
    env = AlohaEnv("insertion", cameras=(), max_steps=3)
    deployed = DeployedPolicy(policy, saved, processor, "insertion", temporal_ensemble=True)
    obs = deployed.policy_input(env.reset())["observation", "env_state"][0]
    assert obs[-3:].tolist() == [0.0, 1.0, 1.0] and torch.all(obs[:7] == 0)
