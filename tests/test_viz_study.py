"""viz/study.py: rows over training seeds, the separate-row merge, mean ± std, curves and bars."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image

from viz import study


def _mode(success: float, episodes: int = 100) -> dict:
    stat = {"mean": success, "std": 0.0, "per_seed": [success]}
    return {"episodes": episodes, "seeds": 2, "success": stat, **{f"stage_{k}": stat for k in (1, 2, 3, 4)}}


def _run(folder: Path, row: str, seed: int, success: dict[str, float], curve: dict[str, list[float]]) -> None:
    run = folder / row / f"seed{seed}"
    (run / "metrics" / "eval").mkdir(parents=True)
    summary = {t: {"te": _mode(v), "no_te": _mode(v / 2)} for t, v in success.items()}
    (run / "eval.json").write_text(json.dumps({"summary": summary, "checkpoint_step": 500 * (seed + 1)}))
    for task, values in curve.items():
        rows = "".join(f"{500 * (i + 1)},{v}\n" for i, v in enumerate(values))
        (run / "metrics" / "eval" / f"success_{task}.csv").write_text(rows)


def test_study_rows_merge_the_separate_halves_and_average_over_seeds(tmp_path):
    for seed, (ins, cube) in enumerate([(0.4, 0.9), (0.6, 1.0)]):
        _run(tmp_path, "act_separate_insertion_d256", seed, {"insertion": ins}, {"insertion": [0.1, ins]})
        _run(tmp_path, "act_separate_transfer_cube_d256", seed, {"transfer_cube": cube}, {"transfer_cube": [cube]})
        _run(tmp_path, "act_unified_d256", seed, {"insertion": ins / 2, "transfer_cube": cube},
             {"insertion": [0.0, ins / 2], "transfer_cube": [0.5, cube]})  # fmt: skip
    rows = study.load_study(tmp_path)
    assert sorted(rows) == ["act_separate_d256", "act_unified_d256"]
    assert sorted(rows["act_separate_d256"].runs) == ["insertion", "transfer_cube"]
    table = study.study_table(rows, ["insertion", "transfer_cube"])
    separate = next(line for line in table.splitlines() if line.startswith("| act_separate_d256"))
    assert "**0.50 ± 0.10** (0.40, 0.60; 100 ep)" in separate  # insertion w/ TE over the two seeds
    assert "**0.95 ± 0.05**" in separate and "| 0 (500), 1 (1000) |" in separate
    study.main([str(tmp_path), "--out", str(tmp_path / "fig")])
    for name in ("curves.png", "success.png"):
        assert matplotlib.image.imread(tmp_path / "fig" / name).shape[0] > 100
    assert "stage 4" in (tmp_path / "fig" / "study.md").read_text()
