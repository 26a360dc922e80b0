"""viz/fastpath.py: two real tiny image runs (fp32 and bf16 + channels-last), overlaid curves, Wilson intervals."""

from __future__ import annotations

import matplotlib.image
import pytest

from maeact.config import load_recipe
from maeact.evaluation import evaluate
from viz import fastpath

from .conftest import TINY_MODEL


def test_wilson_interval():
    assert fastpath.wilson(0, 100)[0] == 0.0 and 0.0 < fastpath.wilson(0, 100)[1] < 0.05
    lo, hi = fastpath.wilson(50, 100)
    assert lo == pytest.approx(0.404, abs=1e-3) and hi == pytest.approx(0.596, abs=1e-3)
    assert fastpath.wilson(100, 100)[1] == 1.0


def test_fastpath_figure_and_table_from_two_runs(tiny_dataset_root, tmp_path, capsys):
    from maeact.training import train

    runs = []
    for name, switches in (("fp32", ["train.amp=false", "train.channels_last=false"]),
                           ("fast", ["train.amp=true", "train.channels_last=true"])):  # fmt: skip
        recipe = load_recipe(None, [f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'cache'}",
                                    "data.tasks=[transfer_cube]", "model.observation=images", *TINY_MODEL,
                                    "train.steps=4", "train.eval_every=2", "train.eval_episodes=1",
                                    "train.eval_max_steps=4", "train.val_every=2", "train.device=cpu", *switches,
                                    f"out={tmp_path / name}"])  # fmt: skip
        run = train(recipe, progress=False)
        evaluate(run / "last.pt", episodes=2, seeds=1, max_steps=4, out=run / "eval", progress=False)
        runs.append(run)
    assert fastpath.run_label(runs[0]) == "fp32" and fastpath.run_label(runs[1]) == "bf16 + channels-last"
    out = fastpath.main([str(runs[0]), str(runs[1]), "--out", str(tmp_path / "out")])
    assert matplotlib.image.imread(out["curves"]).shape[1] > 1000
    table = out["table"].read_text()
    assert "| fp32 | transfer_cube | w/ TE |" in table and "| bf16 + channels-last | transfer_cube | w/o TE |" in table
    assert table.count("| 2 |") == 4  # two runs x two modes, two episodes each
    assert "transfer_cube w/ TE: the intervals overlap" in table  # 4-step runs: both 0/2, same interval
    assert "| fp32 | transfer_cube | w/ TE |" in capsys.readouterr().out  # the table is printed too


def test_fastpath_refuses_missing_runs(tmp_path):
    with pytest.raises(SystemExit):
        fastpath.main([str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "out")])
