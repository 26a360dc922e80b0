"""Evaluation: rollouts (jobs, the worker, results), reports (summaries, eval.json, shards, the paper's table)
and the protocol driver (`maeact eval`)."""

from maeact.evaluation.driver import evaluate, record_episode
from maeact.evaluation.report import (
    checkpoint_hash,
    confusion,
    confusion_table,
    merge_reports,
    report_markdown,
    results_table,
    summarize,
)
from maeact.evaluation.rollout import (
    EVAL_SEED_BASE,
    SEED_STRIDE,
    SELECTION_SEED_BASE,
    EpisodeJob,
    EpisodeResult,
    RolloutWorker,
    eval_seeds,
    run_episode,
)

__all__ = [
    "EVAL_SEED_BASE",
    "SEED_STRIDE",
    "SELECTION_SEED_BASE",
    "EpisodeJob",
    "EpisodeResult",
    "RolloutWorker",
    "checkpoint_hash",
    "confusion",
    "confusion_table",
    "eval_seeds",
    "evaluate",
    "merge_reports",
    "record_episode",
    "report_markdown",
    "results_table",
    "run_episode",
    "summarize",
]
