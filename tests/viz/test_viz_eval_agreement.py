"""viz/eval_agreement.py on the committed lockstep agreement check (one checkpoint, 200 episodes at G 8 and G 1)."""

from __future__ import annotations

import json

import pytest

from tests.scripts import ROOT
from viz import eval_agreement

CHECK = ROOT / "results" / "lockstep-agreement"


def test_the_committed_check_agrees_episode_by_episode_though_no_trajectory_is_identical(capsys):
    table = eval_agreement.main([str(CHECK / "g8" / "eval.json"), str(CHECK / "g1" / "eval.json")])
    assert "| insertion | TE | 200 | 0.51 [0.44, 0.58] | 0.51 [0.44, 0.58] | yes | 0 | 200 |" in table
    assert table == (CHECK / "agreement.md").read_text().strip()
    # a report against itself: every trajectory identical
    same = eval_agreement.main([str(CHECK / "g8" / "eval.json"), str(CHECK / "g8" / "eval.json")])
    assert "| 200 | 200 |" in same


def test_reports_of_other_checkpoints_or_unreadable_files_are_refused(tmp_path):
    other = json.loads((CHECK / "g1" / "eval.json").read_text())
    other["checkpoint_sha256"] = "0" * 64
    (tmp_path / "other.json").write_text(json.dumps(other))
    with pytest.raises(SystemExit, match="different checkpoints"):
        eval_agreement.main([str(CHECK / "g8" / "eval.json"), str(tmp_path / "other.json")])
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(SystemExit, match=r"not a readable eval\.json"):
        eval_agreement.main([str(tmp_path / "broken.json"), str(CHECK / "g1" / "eval.json")])
