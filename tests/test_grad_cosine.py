"""scripts/grad_cosine.py: per-task gradient alignment on gradients whose geometry is known."""

from __future__ import annotations

import math

import torch

from maeact.training.stepper import mean_pairwise_cosine
from tests.scripts import load_script


def test_alignment_says_which_task_the_others_oppose_and_which_the_sum_serves():
    grad_cosine = load_script("scripts/grad_cosine.py")
    grads = [torch.tensor([1.0, 0.0]), torch.tensor([0.0, 2.0]), torch.tensor([-1.0, 0.0])]
    out = grad_cosine.alignment(grads)
    torch.testing.assert_close(out["pairwise"], torch.tensor([[1.0, 0.0, -1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 1.0]]))
    torch.testing.assert_close(out["grad_norm"], torch.tensor([1.0, 2.0, 1.0]))
    # task 0's others sum to (-1, 2) and task 2's to (1, 2): both opposed; task 1's to (0, 0), read as 0
    torch.testing.assert_close(out["cosine_with_others"], torch.tensor([-1 / math.sqrt(5), 0.0, -1 / math.sqrt(5)]))
    # the sum (0, 2) is task 1's direction and orthogonal to the two that cancel
    torch.testing.assert_close(out["cosine_with_sum"], torch.tensor([0.0, 1.0, 0.0]))
    assert mean_pairwise_cosine(grads) == out["pairwise"].triu(1).sum() / 3
