"""viz/precision_pairs.py: real tiny image runs (fp32 and bf16 + channels-last, two training seeds), overlaid curves,
Wilson intervals, the mean over seeds."""

from __future__ import annotations

import matplotlib.image
import pytest

from maeact.config import load_recipe
from maeact.evaluation import evaluate
from tests.conftest import TINY_MODEL
from viz import precision_pairs


def test_wilson_interval():
    assert precision_pairs.wilson(0, 100)[0] == 0.0 and 0.0 < precision_pairs.wilson(0, 100)[1] < 0.05
    lo, hi = precision_pairs.wilson(50, 100)
    assert lo == pytest.approx(0.404, abs=1e-3) and hi == pytest.approx(0.596, abs=1e-3)
    assert precision_pairs.wilson(100, 100)[1] == 1.0


def test_precision_pairs_figure_and_tables_from_runs_of_two_training_seeds(tiny_dataset_root, tmp_path, capsys):
    from maeact.training import train

    runs = {}
    for seed in (0, 1):
        for name, switches in (("fp32", ["train.amp=false", "train.channels_last=false"]),
                               ("bf16", ["train.amp=true", "train.channels_last=true"])):  # fmt: skip
            recipe = load_recipe(
                None,
                [
                    f"data.root={tiny_dataset_root}",
                    f"data.cache_dir={tmp_path / 'cache'}",
                    "data.tasks=[transfer_cube]",
                    "model.observation=images",
                    *TINY_MODEL,
                    "train.steps=4",
                    "train.eval_every=4",  # one selection rollout: a curve's point is enough to draw
                    "train.eval_episodes=1",
                    "train.eval_max_steps=4",
                    "train.val_every=2",
                    "train.device=cpu",
                    f"train.seed={seed}",
                    *switches,
                    f"out={tmp_path / f'{name}{seed}'}",
                ],
            )
            run = runs[name, seed] = train(recipe, progress=False)
            evaluate(run / "last.pt", episodes=2, seeds=1, max_steps=4, out=run / "eval", progress=False)
    assert precision_pairs.run_label(runs["fp32", 0]) == "fp32"
    assert (
        precision_pairs.run_label(runs["bf16", 0]) == "bf16 + channels-last"
        and precision_pairs.training_seed(runs["bf16", 1]) == 1
    )

    one_pair = precision_pairs.main([str(runs["fp32", 0]), str(runs["bf16", 0]), "--out", str(tmp_path / "pair")])
    assert matplotlib.image.imread(one_pair["curves"]).shape[1] > 1000
    table = one_pair["table"].read_text()
    assert (
        "| fp32 | 0 | transfer_cube | w/ TE |" in table
        and "| bf16 + channels-last | 0 | transfer_cube | w/o TE |" in table
    )
    assert table.count("| 2 |") == 4  # two runs x two modes, two episodes each
    assert "seed 0, transfer_cube w/ TE: the intervals overlap" in table  # 4-step runs: both 0/2, same interval
    assert "training seeds" not in table  # one pair: no mean over seeds
    assert "- a seed's two precisions: " in table and "two training seeds of one precision" not in table
    assert "| fp32 | 0 | transfer_cube | w/ TE |" in capsys.readouterr().out  # the table is printed too

    seeds = precision_pairs.main(["--fp32", str(runs["fp32", 0]), str(runs["fp32", 1]), "--bf16", str(runs["bf16", 0]),
                           str(runs["bf16", 1]), "--out", str(tmp_path / "seeds")])  # fmt: skip
    table = seeds["table"].read_text()
    assert table.count("| 2 |") == 8 and "| bf16 | bf16 - fp32 |" in table
    assert "seed 1, transfer_cube w/o TE: the intervals overlap" in table
    assert "- two training seeds of one precision: " in table  # the validation losses of steps 2 and 4
    untrained = "| transfer_cube | w/ TE | 0.00 ± 0.00 | 0.00 ± 0.00 | +0.00 | [+0.00, +0.00] | 0.00 |"
    assert untrained in table  # every episode fails: no difference, and the bootstrap has nothing to resample


def test_precision_pairs_refuses_missing_runs_and_unpaired_seeds(tmp_path):
    with pytest.raises(SystemExit):
        precision_pairs.main([str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "out")])
    with pytest.raises(SystemExit):
        precision_pairs.main(["--fp32", str(tmp_path / "a"), "--bf16", str(tmp_path / "b"), str(tmp_path / "c"),
                       "--out", str(tmp_path / "out")])  # fmt: skip


def test_validation_gaps_compare_a_pairs_precisions_with_two_seeds(tmp_path):
    def run(name: str, losses: list[float]):
        folder = tmp_path / name / "metrics" / "val"
        folder.mkdir(parents=True)
        (folder / "total_loss.csv").write_text("".join(f"{(i + 1) * 100},{v}\n" for i, v in enumerate(losses)))
        return tmp_path / name

    pairs = [
        (run("fp32", [1.0, 0.5]), run("bf16", [1.1, 0.5])),
        (run("fp32_1", [0.8, 0.25]), run("bf16_1", [0.8, 0.3])),
    ]
    text = precision_pairs.validation_gaps(pairs)
    # within: 0.1, 0.0, 0.0, 0.2 -> 7.5%, max 20%; between: fp32 0.2, 0.5; fast 0.3/1.1, 0.2/0.5 -> 34.3%, max 50%
    assert "precisions: 7.5% on average, at most 20.0%" in text
    assert "one precision: 34.3% on average, at most 50.0%" in text
