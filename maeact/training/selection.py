"""Selection rollouts during training: success per task on the selection seeds every ``train.eval_every`` steps,
``best_success.pt``, and the snapshot a rollout cut short by a stop signal keeps for the resumed run's redo."""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import torch
from torchrl.record.loggers import Logger

from maeact.training.loggers import log_scalars
from maeact.training.state import RunState, _Hook
from maeact.training.watch import record_selection, wants_episodes

log = logging.getLogger(__name__)


def stage_scalars(summary: Mapping[str, Mapping]) -> dict[str, float]:
    """``eval/stage_<k>_<task>`` (share of episodes reaching reward stage k) and ``eval/task_accuracy_<task>``
    (the prototype's share of right control steps, where it has one) of a report's per-task summaries: the
    curve of where a policy's episodes stop (first contact, lift, ...) and of its task inference, kept in the
    run's metrics beside success, so a study's results hold them once its run folder is gone."""
    out: dict[str, float] = {}
    for task, s in summary.items():
        for key, value in s.items():
            if key.startswith("stage_") or key == "task_accuracy":
                out[f"eval/{key}_{task}"] = float(value["mean"])
    return out


class EvaluateRollouts(_Hook):
    """Selection rollouts every ``every`` steps and at the end: success per task on the selection seeds.

    The seeds are disjoint from the ones ``maeact eval`` reports (``maeact.evaluation.SELECTION_SEED_BASE``), so
    picking a checkpoint by these rollouts does not bias the reported figures. Logs ``eval/success_<task>``,
    ``eval/episodes_<task>``, ``eval/success_mean`` and the reward-stage shares and prototype accuracy per task
    (:func:`stage_scalars`); writes ``eval/step_<n>/eval.json``; keeps the checkpoint
    with the highest mean success over tasks as ``best_success.pt`` (ties go to the later step: the longer
    trained of equally scored policies). The snapshot evaluated is a temporary file, removed afterwards (a
    rollout cut short by a stop signal keeps it for the resumed run's redo, which so continues from the episodes
    already journalled instead of starting over: :func:`pending_snapshot`). Runs
    from the main process, inside ``torch.random.fork_rng``, so the training run's random streams are untouched;
    with ``workers`` > 1 its episodes go to that many one-thread processes (the same episodes for any number:
    training waits for the rollouts, so the cores it trains on can run them).
    """

    stage = "post_steps"

    def __init__(
        self,
        state: RunState,
        every: int,
        snapshot: Callable[[Path], Path],
        out: Path,
        *,
        episodes: int,
        max_steps: int | None,
        group: int | None = None,
        loggers: Sequence[Logger],
        workers: int = 1,
        task_names: Sequence[str] = (),
    ) -> None:
        self.state = state
        self.task_names = list(task_names)
        """The policy's tasks in its order (a recording names the prototype's probabilities by them)."""
        self.every = every
        self.snapshot = snapshot
        self.out = out
        self.loggers = list(loggers)
        self.workers = workers
        # The evaluation code now, not at the first rollout hours later: a checkout changed under a long run
        # (a merge between two rollouts) would be imported half-new beside the modules loaded at the start, and
        # an import error would end the run. (Rollout worker processes still import from disk.)
        import maeact.evaluation.driver  # noqa: F401
        from maeact.evaluation import SELECTION_SEED_BASE, EvalProtocol

        lockstep = {} if group is None else {"group": group}
        self.protocol = EvalProtocol(episodes=episodes, seeds=1, seed_base=SELECTION_SEED_BASE,
                                     temporal_ensemble="on", max_steps=max_steps, **lockstep)  # fmt: skip
        """The selection protocol: lockstep groups of G (the reported protocol's default unless the run's
        ``train.eval_group`` says), on the selection seeds, with TE."""

    def __call__(self) -> None:
        if self.every > 0 and self.state.due(self.every):
            self.rollout()

    def redo_pending(self) -> None:
        """The rollout a stop signal cut short at this step in an earlier launch (the restored weights: the same
        episodes and figures as had it not been cut), continued from the episodes it had finished."""
        if self.state.pending_rollout == self.state.step:
            log.info("step %d: redoing the selection rollout a stop signal cut short", self.state.step)
            self.rollout()
        discard_pending_snapshots(self.out, keep=self.state.pending_rollout)  # none, or this step's if cut again

    def rollout(self) -> None:
        """Roll out the policy as it is now; a stop signal between its episodes leaves it pending instead."""
        from maeact.evaluation import EvaluationStopped, evaluate

        folder = self.out / "eval" / f"step_{self.state.step}"
        tmp = self.out / ".rollout_snapshot.pt"
        pending = pending_snapshot(self.out, self.state.step)
        self.state.pending_rollout = None
        try:
            with torch.random.fork_rng(devices=[]):
                ckpt = pending if pending.is_file() else self.snapshot(tmp)
                # the first episode per task, recorded (read, never changed); not in a redo, whose episodes
                # come from the cut rollout's journal, which holds no frames (a recorded group is always replayed)
                watched = wants_episodes(self.loggers) and not pending.is_file()
                recorded: list = []
                try:
                    report = evaluate(
                        ckpt,
                        self.protocol,
                        workers=self.workers,
                        out=folder,
                        progress=False,
                        stop=lambda: self.state.stop_signal is not None,
                        record=1 if watched else 0,
                        record_frames=False,  # an image policy's frames are recorded; a state-only one renders none
                        on_recorded=recorded.extend if watched else None,
                    )
                except EvaluationStopped as stopped:
                    self.state.pending_rollout = self.state.step
                    os.replace(ckpt, pending)  # kept for the redo (a no-op when it is the kept one already)
                    log.warning("step %d: selection rollout cut short by a stop signal after %d of %d episodes; "
                                "the resumed run redoes it", self.state.step, stopped.done, stopped.total)  # fmt: skip
                    return
            summary = {task: s["te"] for task, s in report["summary"].items()}
            metrics = {f"eval/success_{task}": s["success"]["mean"] for task, s in summary.items()}
            metrics |= {f"eval/episodes_{task}": float(s["episodes"]) for task, s in summary.items()}
            metrics |= stage_scalars(summary)
            mean = sum(s["success"]["mean"] for s in summary.values()) / len(summary)
            metrics["eval/success_mean"] = mean
            log_scalars(self.loggers, metrics, self.state.step)
            if recorded:  # after the figures, so the recording's segment holds this point's success too
                tasks = self.task_names or [r.task for r in recorded]
                record_selection(self.loggers, self.state.step, recorded, tasks, folder)
            best = self.state.best_success
            if best is None or mean >= best:
                self.state.best_success = mean
                os.replace(ckpt, self.out / "best_success.pt")
            pending.unlink(missing_ok=True)
            log.info(
                "step %d/%d: selection success %.3f (best %.3f) %s",
                self.state.step,
                self.state.steps,
                mean,
                self.state.best_success,
                {k: v for k, v in metrics.items() if "success_" in k},
            )
        finally:
            tmp.unlink(missing_ok=True)


def pending_snapshot(out: Path, step: int) -> Path:
    """Where a selection rollout cut short at ``step`` keeps the snapshot it evaluated, for the redo: the same
    file, so the redo's evaluation resumes from the cut one's episode journal (which names the checkpoint's
    hash; a new snapshot of the same weights differs in its bookkeeping, e.g. the run's clock)."""
    return out / f".pending_rollout_step{step}.pt"


def discard_pending_snapshots(out: Path, keep: int | None = None) -> None:
    """Remove the kept snapshots of cut rollouts, but the one of step ``keep`` (a rollout still pending)."""
    for path in out.glob(".pending_rollout_step*.pt"):
        if keep is None or path != pending_snapshot(out, keep):
            path.unlink(missing_ok=True)
