"""Every recipe loads; the paper's rows carry the ablation of DESIGN.md; the mini ones build their policy."""

from __future__ import annotations

import pytest
import yaml

from maeact.cli import run_train_cli
from maeact.config import RECIPES_DIR, load_recipe
from maeact.losses import build_loss
from maeact.modules import build_policy
from maeact.recipe_list import format_recipe_list, list_recipes, recipe_description, study_recipes
from tests.scripts import fresh_python

BOTH = ["transfer_cube", "insertion"]
# paper row -> (data.tasks, model.queries, model.heads, loss.latent); DESIGN.md "The ablation space"
ROWS = {
    "act_separate_transfer_cube": (["transfer_cube"], "positional", "shared", False),
    "act_separate_insertion": (["insertion"], "positional", "shared", False),
    "act_unified": (BOTH, "positional", "shared", False),
    "ae_act_u": (BOTH, "expert", "shared", False),
    "ae_act_uk": (BOTH, "expert", "shared", True),
    "ae_act_uh": (BOTH, "expert", "task", False),
    "ae_act_ukh": (BOTH, "expert", "task", True),
    "mae_act_u": (BOTH, "mixture", "shared", False),
    "mae_act_uk": (BOTH, "mixture", "shared", True),
    "mae_act_uh": (BOTH, "mixture", "task", False),
    "mae_act_ukh": (BOTH, "mixture", "task", True),
}
NAMES = [name for name, _ in list_recipes()]
LISTED = dict(list_recipes())
MINI = [name for name in NAMES if name.startswith("mini/") and not name.endswith("_six")]
"""The paper's rows at CPU scale (the six-task recipes, ``mini/*_six``, are tests/envs/test_six_tasks.py's)."""


def ablation(name: str) -> tuple:
    r = load_recipe(name)
    return r.data.tasks, r.model.queries, r.model.heads, r.loss.latent


def test_every_paper_row_has_a_reference_and_a_mini_recipe():
    assert set(ROWS) | {f"mini/{row}" for row in ROWS} <= set(NAMES)
    assert "mini/act_separate_transfer_cube_images" in NAMES


@pytest.mark.parametrize("name", NAMES)
def test_recipe_loads_with_its_own_name_and_a_one_line_description(name):
    recipe = load_recipe(name)
    assert recipe.name == name  # runs/<name> never collides
    assert recipe.description and "\n" not in recipe.description
    assert LISTED[name] == recipe.description  # `--list` reads it without composing the recipe


@pytest.mark.parametrize("row", sorted(ROWS))
def test_reference_rows_are_the_paper_configuration(row):
    r = load_recipe(row)
    assert ablation(row) == ROWS[row]
    assert r.model.has_prototype == (r.model.queries != "positional" or r.model.heads == "task")
    assert (r.model.observation, r.data.cameras, r.data.image_size) == ("images", ["top"], None)
    m, t = r.model, r.train
    assert (m.hidden_dim, m.ff_dim, m.nheads, m.enc_layers, m.cvae_layers, m.chunk_size) == (512, 3200, 8, 4, 4, 100)
    assert (m.latent_dim, m.dropout, r.loss.kl_weight) == (32, 0.1, 10.0)
    assert (t.steps, t.epochs, t.batch_size, t.lr, t.lr_backbone, t.weight_decay) == (None, 2000, 8, 1e-5, 1e-5, 1e-4)
    assert t.compile == t.amp == t.channels_last == "auto"  # maeact.precision: what the hardware and policy gain


@pytest.mark.parametrize("name", MINI)
def test_mini_recipes_keep_their_row_and_build(name):
    r = load_recipe(name)
    row = name.removeprefix("mini/").removesuffix("_images")
    assert ablation(name) == ROWS[row]
    m, t = r.model, r.train
    assert (m.enc_layers, m.cvae_layers, m.decoder_layers, m.chunk_size) == (2, 2, 1, 100)
    assert (t.batch_size, t.lr) == (8, 1e-4) and 2000 <= t.steps <= 4000
    if name.endswith("_images"):
        assert m.observation == "images" and r.data.image_size == [60, 80]
    else:
        assert (m.observation, m.hidden_dim, m.ff_dim) == ("state", 256, 1024)  # the study's capacity
        assert m.env_state_dim == {1: 7 if r.data.tasks == ["transfer_cube"] else 14, 2: 21}[len(r.data.tasks)]
    policy = build_policy(m)
    loss = build_loss(r.loss, policy, num_tasks=len(r.data.tasks))
    assert ("prototype" in loss.terms) == m.has_prototype
    assert ("latent" in loss.terms) == r.loss.latent


def test_recipes_compose_parts_instead_of_copying_them():
    """A listed recipe says only which parts it takes (and, for a separate row, its task)."""
    for path in RECIPES_DIR.rglob("*.yaml"):
        rel = path.relative_to(RECIPES_DIR)
        if any(part.startswith("_") for part in rel.parts):
            continue
        raw = yaml.safe_load(path.read_text())
        assert raw.get("base"), rel
        assert set(raw) <= {"base", "name", "description", "paper_row", "data"}, rel
        assert set(raw.get("data", {})) <= {"tasks"}, rel


def test_list_prints_every_recipe_but_not_the_parts(capsys):
    assert run_train_cli(["--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == NAMES + [name for name, _ in study_recipes()]
    assert not any(name.startswith("_") or "/_" in name for name in NAMES)
    described = dict(list_recipes()) | dict(study_recipes())
    for line in lines:
        name = line.split()[0]
        assert line.endswith(described[name])
    assert format_recipe_list().splitlines() == lines


def test_a_bad_recipe_is_reported_before_torch_is_imported():
    """Recipe validation needs no torch, so `maeact train` with a typo fails in about a second, not ~9."""
    done = fresh_python(
        "import sys",
        "from maeact.cli import main",
        "rc = main(['train', 'recipe=mini/act_unified', 'train.bach_size=4'])",
        "assert rc == 2, rc",
        "assert 'torch' not in sys.modules, 'recipe validation imported torch'",
    )
    assert "did you mean 'train.batch_size'" in done.stderr


def test_listed_description_follows_the_merge_without_composing(tmp_path):
    """Own description first, else the LAST base that sets one (later bases override earlier ones), else none."""
    (tmp_path / "a.yaml").write_text("description: from a\n")
    (tmp_path / "b.yaml").write_text("base: [a.yaml]\ntrain: {lr: 1.0e-4}\n")  # inherits a's
    (tmp_path / "c.yaml").write_text("description: ''\n")  # explicitly empty is set, too
    (tmp_path / "d.yaml").write_text("base: [b.yaml, c.yaml]\n")
    (tmp_path / "e.yaml").write_text("base: [c.yaml, b.yaml]\ndata: {tasks: [insertion]}\n")
    for name in "bde":
        assert recipe_description(tmp_path / f"{name}.yaml") == load_recipe(tmp_path / f"{name}.yaml").description
    assert recipe_description(tmp_path / "e.yaml") == "from a" and recipe_description(tmp_path / "d.yaml") == ""
