"""The six-task recipes (issue 14): they take N from the registry, build, compute a loss, train and evaluate."""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from maeact.config import load_recipe, to_dict
from maeact.data.collect import collect
from maeact.envs.tasks import TASKS, get_task
from maeact.losses import build_loss
from maeact.modules import build_policy
from maeact.modules.oracle import with_task_oracle
from maeact.modules.summary import parameter_table
from maeact.processor import POSE_DIM, object_kinds
from tests.conftest import TINY, TINY_MODEL
from tests.scripts import ROOT

SIX = list(TASKS)
SIX_STUDY = "studies/six-tasks/recipes/"
"""The six-task study's own hypothesis recipes (its baselines ship with the package, mini/*_six)."""
UNIFIED = ["mini/act_unified_six", "mini/mae_act_ukh_six"] + [SIX_STUDY + name for name in (
    "mae_act_u_six", "act_unified_proto_six", "mae_act_ukh_detach_six", "mae_act_ukh_objects_six",
    "mae_act_ukh_start_six", "mae_act_ukh_start_presence_six")]  # fmt: skip
SEPARATE = [f"mini/act_separate_{t}_six" for t in SIX]


def test_six_task_registry_and_object_kinds():
    assert len(SIX) == 6
    # one slot group per object KIND: the four new tasks add only the blue cube and the bin
    assert len(object_kinds(SIX)) == len(object_kinds(["insertion", "transfer_cube"])) + 2


# Where a task may be named in code outside envs/: the default of an unset ``data.tasks``, and the paper's
# reference numbers (data about its two tasks, not behaviour).
TASK_NAME_ALLOWED = {
    ("maeact/config.py", "transfer_cube"),
    # a diagnostic of the insertion task itself (its probe reads the peg in the socket's frame), named after it
    ("maeact/diagnose/insertion_endpoint.py", "insertion"),
    ("maeact/diagnose/registry.py", "insertion"),
    ("viz/paper.py", "insertion"),
    ("viz/paper.py", "transfer_cube"),
}


def _code_strings(path: Path) -> set[str]:
    """The string constants of a Python file, docstrings excluded (examples there are documentation)."""
    tree = ast.parse(path.read_text())
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }
    return {
        node.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings
    }


def test_no_task_is_named_in_code_outside_the_registry():
    """Adding a task is one ``register(...)`` in envs/: the framework (package, viz) never branches on a name."""
    root = ROOT
    files = [
        f
        for folder in ("maeact", "viz")
        for f in sorted((root / folder).rglob("*.py"))
        if not f.relative_to(root).as_posix().startswith(("maeact/envs/", "maeact/recipes/"))
    ]
    assert len(files) > 20
    named = {
        (f.relative_to(root).as_posix(), task)
        for f in files
        for text in _code_strings(f)
        for task in SIX
        if re.search(rf"(?<![a-z]){task}(?![a-z])", text)
    }
    assert named <= TASK_NAME_ALLOWED, f"task names in code outside maeact/envs/: {sorted(named - TASK_NAME_ALLOWED)}"


def same_name(declared: str, path: str) -> bool:
    """A recipe names itself after its file (a study's recipes keep the name their runs recorded, mini/<file>)."""
    return declared.rsplit("/", 1)[-1] == path.rsplit("/", 1)[-1]


@pytest.mark.parametrize("name", UNIFIED + SEPARATE)
def test_six_task_recipes_are_the_study_scale_on_the_registry(name):
    r = load_recipe(name)
    m, t = r.model, r.train
    assert same_name(r.name, name) and r.description
    assert r.data.tasks == (SIX if name in UNIFIED else [name.removeprefix("mini/act_separate_").removesuffix("_six")])
    assert m.num_tasks == len(r.data.tasks)
    assert (m.observation, m.hidden_dim, m.ff_dim, m.enc_layers, m.cvae_layers, m.chunk_size) == (
        "state", 256, 1024, 2, 2, 100
    )  # fmt: skip
    kinds = len(object_kinds(r.data.tasks))
    assert m.env_state_dim == POSE_DIM * kinds + (kinds if r.data.presence_flags else 0)
    assert r.data.presence_flags == name.endswith("_presence_six")
    assert (t.lr_schedule, t.ema, t.eval_every, t.steps, t.batch_size, t.lr) == ("cosine", 0.998, 500, 3000, 8, 1e-4)
    row = {"mini/act_unified_six": ("act_unified", "positional", "shared", False),
           "mini/mae_act_ukh_six": ("mae_act_ukh", "mixture", "task", True),
           SIX_STUDY + "mae_act_u_six": ("mae_act_u", "mixture", "shared", False),
           SIX_STUDY + "act_unified_proto_six": ("act_unified", "positional", "shared", False),
           SIX_STUDY + "mae_act_ukh_detach_six": ("mae_act_ukh", "mixture", "task", True),
           SIX_STUDY + "mae_act_ukh_objects_six": ("mae_act_ukh", "mixture", "task", True),
           SIX_STUDY + "mae_act_ukh_start_six": ("mae_act_ukh", "mixture", "task", True),
           SIX_STUDY + "mae_act_ukh_start_presence_six": ("mae_act_ukh", "mixture", "task", True),
           }.get(name)  # fmt: skip
    expected = row or ("act_separate", "positional", "shared", False)
    assert (r.paper_row, m.queries, m.heads, r.loss.latent) == expected
    assert m.has_prototype == (name != "mini/act_unified_six" and name in UNIFIED)


# A row's prepared scale variants: the row itself with one base on top (the keys it changes, nothing else).
SCALE_VARIANTS = {
    SIX_STUDY + "mae_act_ukh_detach_d512_six": (SIX_STUDY + "mae_act_ukh_detach_six",
                                               ["model.hidden_dim=512", "model.ff_dim=2048"]),
    SIX_STUDY + "mae_act_ukh_detach_long_six": (SIX_STUDY + "mae_act_ukh_detach_six",
                                               ["train.steps=12000", "train.eval_every=1000"]),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(SCALE_VARIANTS))
def test_six_task_scale_variants_change_only_their_scale(name):
    row, overrides = SCALE_VARIANTS[name]
    variant, expected = to_dict(load_recipe(name)), to_dict(load_recipe(row, overrides))
    assert same_name(variant.pop("name"), name) and variant.pop("description")
    expected.pop("name"), expected.pop("description")
    assert variant == expected


def test_six_task_mae_act_banks_take_n_from_the_tasks():
    """Parameter counts of the six-task MAE-ACT: prototype Linear(D, 6), six expert query sets, six heads."""
    r = load_recipe("mini/mae_act_ukh_six")
    d, c, n = r.model.hidden_dim, r.model.chunk_size, len(SIX)
    counts = dict(parameter_table(build_policy(r.model)))
    assert counts["prototype"] == d * n + n
    assert counts["queries"] == n * (c * 2 * d + 2 * d * d + d)  # phi_i [C, 2D] + its projection 2D -> D
    assert counts["heads"] == n * (d * 14 + 14) + d + 1  # one action head per task + the shared is_pad head
    unified = dict(parameter_table(build_policy(load_recipe("mini/act_unified_six").model)))
    assert unified["prototype"] == 0 and unified["queries"] == c * d


def _synthetic_batch(recipe, b: int, is_pad: torch.Tensor | None = None) -> TensorDict:
    """A training batch of random observations and chunks, the tasks in turn (task_id = i mod N)."""
    chunk = recipe.model.chunk_size
    return TensorDict(
        {
            "observation": {
                "qpos": torch.randn(b, 14),
                "env_state": torch.randn(b, recipe.model.env_state_dim),
                "env_state_start": torch.randn(b, recipe.model.env_state_dim),
            },
            "action": torch.randn(b, chunk, 14),
            "action_is_pad": torch.zeros(b, chunk, dtype=torch.bool) if is_pad is None else is_pad,
            "task_id": torch.arange(b) % len(SIX),
        },
        batch_size=[b],
    )


def _moved(module: torch.nn.Module, part: str) -> bool:
    """Whether the last backward gave a nonzero gradient to any parameter whose name contains ``part``."""
    return any(p.grad is not None and p.grad.abs().sum() > 0 for name, p in module.named_parameters() if part in name)


def test_six_task_policy_forward_and_loss_on_a_synthetic_batch():
    r = load_recipe("mini/mae_act_ukh_six", TINY_MODEL)
    n, b, chunk = len(SIX), 12, r.model.chunk_size
    torch.manual_seed(0)
    policy = build_policy(r.model)
    loss = build_loss(r.loss, policy, num_tasks=n)
    is_pad = torch.zeros(b, chunk, dtype=torch.bool)
    is_pad[0, chunk // 2 :] = True
    batch = _synthetic_batch(r, b, is_pad)  # every task twice
    out = loss(batch)
    assert {"prototype", "latent"} <= set(loss.terms)
    total = sum(value for key, value in out.items() if key.startswith("loss"))  # as the trainer sums them
    assert torch.isfinite(total) and {"loss_prototype", "loss_latent", "symkl"} <= set(out.keys())
    total.backward()
    phi = [p for name, p in loss.named_parameters() if name.endswith("phi")]
    assert len(phi) == 1 and phi[0].shape[0] == n
    assert all(phi[0].grad[i].abs().sum() > 0 for i in range(n))  # psi-weighted mixture: every expert learns
    with torch.no_grad():
        probs = policy(batch.clone())["task", "probs"]
    assert probs.shape == (b, n) and torch.allclose(probs.sum(-1), torch.ones(b))


def test_task_classifier_row_trains_the_encoder_through_the_prototype_loss_alone():
    """``model.prototype=true`` on ACT: psi and its CE exist, the CE moves the shared encoder, nothing reads psi."""
    r = load_recipe(SIX_STUDY + "act_unified_proto_six", TINY_MODEL)
    n, b = len(SIX), 6
    torch.manual_seed(0)
    policy = build_policy(r.model)
    loss = build_loss(r.loss, policy, num_tasks=n)
    assert "prototype" in loss.terms and "latent" not in loss.terms
    batch = _synthetic_batch(r, b)
    loss(batch)["loss_prototype"].backward()
    assert _moved(policy, "encoder")
    grads = {name: p.grad for name, p in policy.named_parameters()}
    assert all(g is None or not g.any() for name, g in grads.items() if "query_embed" in name or "head" in name)
    with torch.no_grad():  # the actions do not depend on psi: the same with the classifier's weights zeroed
        policy.eval()
        before = policy(batch.exclude("action", "action_is_pad", "task_id"))["action_pred"]
        next(m for m in policy.modules() if type(m).__name__ == "TaskPrototype").classifier.weight.zero_()
        after = policy(batch.exclude("action", "action_is_pad", "task_id"))["action_pred"]
    torch.testing.assert_close(before, after)


def test_detached_prototype_learns_from_the_memory_without_moving_the_encoder():
    """``model.prototype_detach``: the same psi and actions, but its CE trains only its Linear, not the encoder."""
    r = load_recipe(SIX_STUDY + "mae_act_ukh_detach_six", TINY_MODEL)
    paper = load_recipe("mini/mae_act_ukh_six", TINY_MODEL)
    assert r.model.prototype_detach and not paper.model.prototype_detach
    n, b = len(SIX), 6
    batch = _synthetic_batch(r, b)
    outputs, encoder_grads = [], []
    for recipe in (paper, r):
        torch.manual_seed(0)
        policy = build_policy(recipe.model)
        loss = build_loss(recipe.loss, policy, num_tasks=n)
        torch.manual_seed(1)
        out = loss(batch.clone())
        out["loss_prototype"].backward()
        assert _moved(policy, "classifier")
        encoder_grads.append(_moved(policy, "encoder"))
        outputs.append(out["loss_prototype"].detach())
    assert encoder_grads == [True, False]  # the paper's CE moves the encoder, the detached one does not
    torch.testing.assert_close(outputs[0], outputs[1])  # the same values: only the gradient's path differs
    with pytest.raises(ValueError, match="prototype_detach=true, but this model has no task prototype"):
        load_recipe("mini/act_unified_six", [*TINY_MODEL, "model.prototype_detach=true"])


def _object_mlp_prototype(r, b: int = 6):
    """A policy whose prototype is the two-layer object MLP: its size, one CE step that moves only that MLP, and
    a batch of observations for the belief checks."""
    n, s, d = len(SIX), r.model.env_state_dim, r.model.hidden_dim
    torch.manual_seed(0)
    policy = build_policy(r.model)
    assert dict(parameter_table(policy))["prototype"] == s * d + d + d * n + n
    loss = build_loss(r.loss, policy, num_tasks=n)
    batch = _synthetic_batch(r, b)
    loss(batch.clone())["loss_prototype"].backward()
    assert _moved(policy, "classifier") and not _moved(policy, "encoder")
    return policy.eval(), batch.exclude("action", "action_is_pad", "task_id")


def test_object_prototype_reads_the_scene_and_never_the_encoder():
    """``model.prototype_input=objects``: psi is an MLP on the object state alone; its CE trains only that MLP,
    and it names the same task whatever the arms do."""
    r = load_recipe(SIX_STUDY + "mae_act_ukh_objects_six", TINY_MODEL)
    b = 6
    policy, observation = _object_mlp_prototype(r, b)
    moved_arms = observation.clone()
    moved_arms["observation", "qpos"] = torch.randn(b, 14)
    with torch.no_grad():
        probs, probs_moved = (policy(td)["task", "probs"] for td in (observation, moved_arms))
        actions = [policy(td)["action_pred"] for td in (observation, moved_arms)]
    torch.testing.assert_close(probs, probs_moved)  # the belief: the scene's, not the arms'
    with torch.no_grad():  # the task oracle finds this prototype too, and routes past it
        told = with_task_oracle(policy, 1)(observation.clone())
    assert torch.equal(told["task", "probs"].argmax(-1), torch.ones(b, dtype=torch.long))
    torch.testing.assert_close(told["task", "prototype_probs"], probs)
    assert not torch.allclose(actions[0], actions[1])  # the actions still read the arms
    with pytest.raises(ValueError, match="which an image policy does not have"):
        load_recipe(SIX_STUDY + "mae_act_ukh_objects_six", [*TINY_MODEL, "model.observation=images"])
    with pytest.raises(ValueError, match="the objects input never touches the encoder"):
        load_recipe(SIX_STUDY + "mae_act_ukh_objects_six", [*TINY_MODEL, "model.prototype_detach=true"])
    with pytest.raises(ValueError, match="prototype_input"):
        load_recipe("mini/mae_act_ukh_six", [*TINY_MODEL, "model.prototype_input=scene"])


def test_start_prototype_reads_the_first_scene_only():
    """``model.prototype_input=start``: psi is the object MLP on the episode's first object state; what the
    objects or the arms do later never moves the belief, and its CE trains only that MLP."""
    r = load_recipe(SIX_STUDY + "mae_act_ukh_start_six", TINY_MODEL)
    b, s = 6, r.model.env_state_dim
    policy, observation = _object_mlp_prototype(r, b)
    later = observation.clone()  # the same episode later on: the arms and the objects have moved
    later["observation", "qpos"] = torch.randn(b, 14)
    later["observation", "env_state"] = torch.randn(b, s)
    other_start = observation.clone()
    other_start["observation", "env_state_start"] = torch.randn(b, s)
    with torch.no_grad():
        probs, probs_later, probs_other = (policy(td)["task", "probs"] for td in (observation, later, other_start))
    torch.testing.assert_close(probs, probs_later)  # one belief per episode
    assert not torch.allclose(probs, probs_other)  # and it is the start scene's
    with pytest.raises(ValueError, match="prototype_input=start reads the object state"):
        load_recipe(SIX_STUDY + "mae_act_ukh_start_six", [*TINY_MODEL, "model.observation=images"])
    with pytest.raises(ValueError, match="the start input never touches the encoder"):
        load_recipe(SIX_STUDY + "mae_act_ukh_start_six", [*TINY_MODEL, "model.prototype_detach=true"])


@pytest.fixture(scope="module")
def six_task_root(tiny_dataset_root, tmp_path_factory):
    """Two tiny scripted episodes of every task: the conftest's two, plus the four new ones (no cameras)."""
    root = tmp_path_factory.mktemp("six")
    for task in SIX:
        folder = f"sim_{task}_scripted"
        if (tiny_dataset_root / folder).is_dir():
            (root / folder).symlink_to(tiny_dataset_root / folder)
        else:
            collect(task, 2, root / folder, seed=0, **{**TINY, "cameras": ()})
    return root


@pytest.mark.parametrize("name", ["mini/mae_act_ukh_six", SIX_STUDY + "mae_act_ukh_start_six"])
def test_six_task_mae_act_trains_and_evaluates(six_task_root, tmp_path, name):
    """A few steps of the six-task recipe, then its evaluation on every task, with the 6 x 6 confusion; the
    start-scene prototype holds one belief for the whole episode."""
    from maeact.evaluation import evaluate
    from maeact.training import train

    recipe = load_recipe(name, [f"data.root={six_task_root}", f"data.cache_dir={tmp_path / 'c'}",
                                                  *TINY_MODEL, "train.steps=2", "train.eval_every=0",
                                                  "train.val_every=2", "train.ckpt_every=2", "train.warmup_steps=1",
                                                  "train.device=cpu", f"out={tmp_path / 'run'}"])  # fmt: skip
    run = train(recipe, progress=False)
    report = evaluate(run / "last.pt", episodes=1, seeds=1, max_steps=6, temporal_ensemble="on",
                      out=tmp_path / "eval", progress=False)  # fmt: skip
    assert list(report["summary"]) == SIX and len(report["episodes"]) == len(SIX)
    conf = json.loads((tmp_path / "eval" / "eval.json").read_text())["confusion"]
    assert conf["believed"] == conf["te"]["true"] == SIX and "no_te" not in conf
    assert [sum(row) for row in conf["te"]["steps"]] == [6] * len(SIX)
    table = (tmp_path / "eval" / "table.md").read_text().splitlines()
    assert all(f"{get_task(t).label} w/ TE Success" in table[0] for t in SIX)
    assert "| true / believed | " + " | ".join(get_task(t).label for t in SIX) + " | steps |" in table
    if recipe.model.prototype_input == "start":
        assert all(sorted(ep["beliefs"])[:-1] == [0] * (len(SIX) - 1) for ep in report["episodes"])
