"""scripts/phase_error.py: the error by position in the chunk, on chunks whose error is known."""

from __future__ import annotations

import numpy as np
import torch

from tests.scripts import load_script


def test_horizon_error_is_split_by_chunk_position_and_masks_padding():
    phase_error = load_script("scripts/phase_error.py")
    steps, chunk, joints = 3, 4, 14
    target = torch.zeros(steps, chunk, joints)
    pred = torch.arange(chunk, dtype=torch.float32).view(1, chunk, 1).expand(steps, chunk, joints).clone()
    valid = torch.ones(steps, chunk)
    valid[2, 3] = 0  # a padded position (past the episode's end) does not count
    pred[2, 3] = 100.0
    sums, counts = phase_error.horizon_l1(pred, target, valid, spans=2)
    np.testing.assert_allclose(counts, [6, 5])
    np.testing.assert_allclose(sums / counts, [0.5, 2.4])  # positions 0-1: (0 + 1) / 2; 2-3: (3 * 2 + 2 * 3) / 5


def test_first_chunk_trace_is_the_mean_over_episodes_and_printed_at_span_ends(capsys):
    phase_error = load_script("scripts/phase_error.py")
    chunks = [torch.zeros(4, 2), torch.ones(4, 2) * 2]
    chunks[1][3, 1] = 4.0
    trace = phase_error.mean_trace(chunks)
    assert trace == [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 2.0]]
    rows = {"a.pt": {"first_chunk_mean_pred": trace, "first_chunk_mean_demo": phase_error.mean_trace(chunks[:1])}}
    phase_error.print_trace("t", rows, [6, 13], spans=2)
    lines = capsys.readouterr().out.splitlines()
    assert lines[2] == "| checkpoint | joint | step 1 | step 3 |"
    assert lines[4] == "| a.pt | 6 | 1.00 / 0.00 | 1.00 / 0.00 |"
    assert lines[5] == "| a.pt | 13 | 1.00 / 0.00 | 2.00 / 0.00 |"
