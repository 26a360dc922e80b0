"""The study's row script on a fresh machine: committed results are not trained again."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _row(tmp_path: Path, recipe: str = "study/act_unified_d256", **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["bash", str(ROOT / "scripts/study_row.sh"), recipe, "0"],
        env={**os.environ, "OUT": str(tmp_path / "results"), "RUNS": str(tmp_path / "runs"), **env},
        capture_output=True,
        text=True,
        timeout=120,
    )


def _commit_results(dest: Path) -> None:
    """What a finished row leaves in git: its eval.json and timing.txt."""
    dest.mkdir(parents=True)
    (dest / "eval.json").write_text("{}")
    (dest / "timing.txt").write_text("train_s 1\n")


def test_a_row_with_committed_results_and_no_run_folder_is_skipped(tmp_path):
    _commit_results(tmp_path / "results/act_unified_d256/seed0")
    proc = _row(tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "done (results in" in proc.stdout and "FORCE=1 reruns it" in proc.stdout
    assert not (tmp_path / "runs").exists()  # nothing was trained


def test_force_reruns_a_row_with_committed_results(tmp_path):
    _commit_results(tmp_path / "results/no_such_row/seed0")
    proc = _row(tmp_path, recipe="study/no_such_row", FORCE="1")  # goes on to train: fails fast on the name
    assert "done (results in" not in proc.stdout
    assert proc.returncode != 0 and "no_such_row" in proc.stderr
