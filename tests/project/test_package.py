"""An installed wheel (not the editable checkout) ships the recipes and the model files, and finds them from any
folder."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from tests.scripts import ROOT


@pytest.mark.slow
def test_wheel_ships_the_recipes_and_models(tmp_path):
    source = tmp_path / "source"  # a copy: the build writes build/ and *.egg-info into the source tree
    keep = ["pyproject.toml", "README.md", "maeact"]
    for name in keep:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, source / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(src, source / name)
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "--no-build-isolation", "-q",
                    "-w", str(wheels)], check=True, capture_output=True, cwd=tmp_path)  # fmt: skip
    (wheel,) = wheels.glob("maeact-*.whl")
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                   check=True, capture_output=True)  # fmt: skip
    code = (
        "import maeact, maeact.config as c; from maeact.recipe_list import list_recipes; "
        "print(maeact.__file__); print(c.RECIPES_DIR); print(len(list_recipes())); "
        "print(c.load_recipe('mini/mae_act_ukh_six').model.hidden_dim); "
        "import importlib.resources as r; "
        "print(sum(p.name.endswith('.xml') for p in (r.files('maeact.envs') / 'models').iterdir()))"
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=elsewhere,
                         env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"})  # fmt: skip
    package, recipes, count, hidden, models = out.stdout.split()
    assert package.startswith(str(target)) and recipes.startswith(str(target))
    shipped = [p for p in (ROOT / "recipes").rglob("*.yaml") if not any(s.startswith("_") for s in p.parts[-2:])]
    assert int(count) == len(shipped) and hidden == "256"
    assert int(models) == len(list((ROOT / "maeact" / "envs" / "models").glob("*.xml"))) > 0
