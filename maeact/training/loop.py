"""Assemble a run from a recipe: dataset -> policy + loss -> AdamW -> ``torchrl.trainers.Trainer`` with hooks.

:func:`train` is the whole job. :func:`assemble` builds everything without training, so a benchmark (or a
notebook) can drive the same Trainer and read its feed's timings. The run folder holds ``config.yaml`` (the
resolved recipe), ``metrics/`` (torchrl ``CSVLogger`` files, one CSV per scalar: ``step,value``), ``last.pt``
(resume point) and ``best.pt`` (lowest validation loss, weights only); with ``logger=wandb`` also an offline
``wandb/`` run.
"""

from __future__ import annotations

import contextlib
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.record.loggers import Logger
from torchrl.trainers import LRSchedulerHook, Trainer

from maeact.config import RecipeConfig, TrainConfig
from maeact.data.dataset import TaskDatasets
from maeact.folders import check_run_folder
from maeact.losses import MAEACTLoss, build_loss
from maeact.modules import build_policy
from maeact.precision import resolve_training_precision
from maeact.training.checkpoint_writer import CheckpointWriter
from maeact.training.dist import DistContext
from maeact.training.ema import EMAWeights
from maeact.training.feed import DatasetFeed
from maeact.training.hooks import LogMetrics, ProgressBar, SaveCheckpoints, StepCounter, UpdateEMA, Validate
from maeact.training.lock import RunFolderLock
from maeact.training.loggers import make_loggers
from maeact.training.preempt import StopOnSignal, TrainingStopped, stop_on_signals
from maeact.training.resume import open_run_folder, restore_run
from maeact.training.schedule import build_scheduler
from maeact.training.seeding import derive_seed, seed_everything, set_determinism
from maeact.training.selection import EvaluateRollouts, discard_pending_snapshots
from maeact.training.state import RunState
from maeact.training.stepper import TrainStepper, build_optimizer
from maeact.training.watch import rerun_logger

log = logging.getLogger(__name__)


def run_folder(recipe: RecipeConfig) -> Path:
    return Path(recipe.out) if recipe.out else Path("runs") / recipe.name


def total_steps(cfg: TrainConfig, num_train_episodes: int, num_tasks: int, world_size: int = 1) -> int:
    """``train.steps``, or ACT's epochs as optimiser steps: one epoch = one sample per training episode.

    A step draws ``batch_size`` samples of every task on every process, so with one task and one process this is
    ``ceil(epochs * episodes / batch_size)`` (2000 epochs of 40 episodes at batch 8 = 10k steps, ACT's figure).
    """
    if cfg.steps is not None:
        if cfg.steps < 1:
            raise ValueError(f"train.steps must be >= 1 (or null to derive it from train.epochs), got {cfg.steps}")
        return cfg.steps
    if cfg.epochs < 1:
        raise ValueError(f"train.epochs must be >= 1 when train.steps is null, got {cfg.epochs}")
    samples_per_step = cfg.batch_size * num_tasks * world_size
    return math.ceil(cfg.epochs * num_train_episodes / samples_per_step)


@dataclass
class TrainingRun:
    """Everything one process trains with; ``trainer.train()`` runs it."""

    recipe: RecipeConfig
    out: Path
    dist: DistContext
    dataset: TaskDatasets
    policy: TensorDictSequential
    loss: MAEACTLoss
    optimizer: torch.optim.Optimizer
    feed: DatasetFeed
    trainer: Trainer
    state: RunState
    loggers: list[Logger] = field(default_factory=list)
    progress: ProgressBar | None = None
    ema: EMAWeights | None = None
    lock: RunFolderLock | None = None
    """Rank 0's hold on the run folder (`maeact.training.lock`), released by :meth:`close`."""
    writer: CheckpointWriter | None = None
    rollouts: EvaluateRollouts | None = None
    """Rank 0's selection rollouts (``train.eval_every`` > 0); None elsewhere."""
    metrics: LogMetrics | None = None

    def close(self) -> None:
        if self.progress is not None:
            self.progress.close()
        for logger in self.loggers:
            logger.shutdown()
        self.loggers = []
        if self.lock is not None:
            self.lock.release()
            self.lock = None


def train(recipe: RecipeConfig, *, progress: bool = True) -> Path:
    """Train ``recipe`` to its last step (or continue it with ``resume=true``); returns the run folder.

    A SIGTERM or SIGINT stops it at the end of the current step with ``last.pt`` written there, and raises
    :class:`~maeact.training.preempt.TrainingStopped` (a second signal acts at once).

    Under ``torchrun`` every process calls this; rank 0 logs and writes the files.

    Examples:
        >>> from maeact.config import load_recipe
        >>> from maeact.training import train
        >>> out = train(load_recipe("mini/act_separate_transfer_cube", ["train.steps=100"]))  # doctest: +SKIP
    """
    dist = DistContext.from_env(recipe.train.device)
    try:
        run = assemble(recipe, dist=dist, progress=progress)
        state = run.state
        try:
            with stop_on_signals(state):
                if state.pending_rollout is not None:
                    _redo_pending_rollout(run)
                if state.pending_rollout is None:  # (a redo cut short again trains no further)
                    if state.step >= state.steps:
                        log.info("%s is already at step %d/%d: nothing to do", run.out, state.step, state.steps)
                    else:
                        run.trainer.train()
            if state.pending_rollout is not None:  # a rollout (the redo, or the last step's) was cut short
                state.stopped_at = state.step
        finally:
            run.close()
        if run.state.stopped_at is not None:
            raise TrainingStopped(run.state.stop_signal, run.state.stopped_at, run.state.steps, run.out)
        return run.out
    finally:
        dist.close()


def _redo_pending_rollout(run: TrainingRun) -> None:
    """Before training on: the selection rollout a stop signal cut short at the restored step (rank 0), then
    ``last.pt`` again (a collective), so that it says the rollout is done, or still pending if cut short again.
    Every rank takes rank 0's outcome: had the redo been cut again, a rank that trained on would wait in its first
    gradient all-reduce for rank 0, which stops."""
    if run.rollouts is not None:
        run.rollouts.redo_pending()
    else:  # other ranks (rank 0 rolls out), or a resume with train.eval_every=0
        run.state.pending_rollout = None
        if run.dist.is_main:  # the cut rollout's snapshot will not be needed
            discard_pending_snapshots(run.out)
    run.state.pending_rollout = run.dist.gather(run.state.pending_rollout)[0]
    assert run.writer is not None
    run.writer("last.pt")


def assemble(recipe: RecipeConfig, *, dist: DistContext | None = None, progress: bool = True) -> TrainingRun:
    """Build the dataset, policy, loss, optimiser, feed, loggers and Trainer; restore ``last.pt`` on resume.

    Rank 0 holds the run folder's lock (`maeact.training.lock`) from before anything in it is touched until
    :meth:`TrainingRun.close`; a second process training into the same folder gets a one-line error instead.
    """
    dist = dist or DistContext()
    check_run_folder(run_folder(recipe), resume=recipe.resume)  # before the lock creates the folder
    lock = RunFolderLock(run_folder(recipe)).acquire() if dist.is_main else None
    try:
        run = _assemble(recipe, dist, progress)
    except BaseException:
        if lock is not None:
            lock.release()
        raise
    run.lock = lock
    return run


def _assemble(recipe: RecipeConfig, dist: DistContext, progress: bool) -> TrainingRun:
    cfg = resolve_training_precision(recipe, dist.device).train  # before anything records or compares the recipe
    out = run_folder(recipe)
    payload = open_run_folder(recipe, out)
    if cfg.num_threads:
        torch.set_num_threads(cfg.num_threads)
    set_determinism(cfg.deterministic, dist.device)
    seed_everything(derive_seed(cfg.seed, "model"))

    dataset = _build_dataset(recipe, dist, progress)
    policy = _build_policy(recipe, dist.device)
    loss = build_loss(recipe.loss, policy, num_tasks=len(dataset.tasks))
    optimizer = build_optimizer(policy, cfg, dist.device)
    steps = total_steps(cfg, dataset.num_train_episodes, len(dataset.tasks), dist.world_size)
    state = RunState(step=0, steps=steps)
    ema = EMAWeights(policy, cfg.ema) if cfg.ema is not None else None
    generator = torch.Generator().manual_seed(derive_seed(cfg.seed, "batches", dist.rank))
    extra: dict = {}
    run = TrainingRun(recipe, out, dist, dataset, policy, loss, optimizer, None, None, state, ema=ema)  # type: ignore[arg-type]
    if payload is not None:
        restore_run(run, payload, generator)
        log.info("resumed %s at step %d/%d", out / "last.pt", state.step, steps)
    else:
        torch.manual_seed(derive_seed(cfg.seed, "noise", dist.rank))
    dist.broadcast_parameters(policy)
    scheduler = build_scheduler(optimizer, cfg, steps, state.step)
    feed = DatasetFeed(
        dataset,
        cfg.batch_size,
        steps=steps,
        generator=generator,
        device=dist.device,
        channels_last=cfg.channels_last,
        step=state.step,
    )
    stepper = TrainStepper(
        optimizer,
        device=dist.device,
        amp=cfg.amp,
        grad_clip=cfg.grad_clip,
        dist=dist,
        grad_method=cfg.grad_method,
        cosine_every=cfg.grad_cosine_every,
    )
    trainer = Trainer(
        collector=feed,  # type: ignore[arg-type]  # the Trainer duck-types its collector
        total_frames=steps * feed.frames_per_batch,
        frame_skip=1,
        optim_steps_per_batch=1,
        loss_module=loss,
        optimizer=optimizer,
        optimization_stepper=stepper,
        progress_bar=False,  # ours counts optimiser steps, not frames
        auto_log_optim_steps=False,  # LogMetrics logs against optimiser steps
    )
    trainer.collected_frames = state.step * feed.frames_per_batch
    trainer._optim_count = state.step  # the Trainer has no public setter for its counters

    run.feed, run.trainer = feed, trainer
    run.loggers = make_loggers(recipe, out, dist, payload, state.step, extra) if dist.is_main else []
    if dist.is_main and cfg.eval_every > 0 and cfg.rerun != "off":  # watching: docs/watching.md
        run.loggers.append(rerun_logger(out, steps, cfg.rerun, cfg.rerun_port))
    loggers = run.loggers
    writer = run.writer = CheckpointWriter(run, extra)
    StepCounter(state).register(trainer)
    if ema is not None:
        UpdateEMA(ema).register(trainer)
    if scheduler is not None:
        LRSchedulerHook(scheduler, interval="optim").register(trainer)
    samples_per_step = feed.frames_per_batch * dist.world_size
    run.metrics = LogMetrics(loggers, cfg.log_every, state, feed, optimizer, samples_per_step)
    if payload is not None:  # the steps since the last log before the stop count in the next log's means
        run.metrics.restore_window(payload["extra"].get("log_window"))
    run.metrics.register(trainer)
    if dist.is_main and progress:
        run.progress = ProgressBar(state, cfg.log_every, desc=recipe.name)
        run.progress.register(trainer)
    Validate(
        dataset,
        loss,
        state=state,
        every=cfg.val_every,
        batch_size=cfg.batch_size,
        batches=cfg.val_batches,
        seed=derive_seed(cfg.seed, "validation", dist.rank),
        feed=feed,
        dist=dist,
        loggers=loggers,
        amp=cfg.amp,
        on_best=lambda: writer.snapshot(out / "best.pt") if dist.is_main else None,  # weights only: a third of
        # an image row's full checkpoint (no optimiser moments), written at every improvement; last.pt resumes
        weights=ema.applied if ema is not None else contextlib.nullcontext,
    ).register(trainer)
    if dist.is_main and cfg.eval_every > 0:  # before last.pt, so a resume point knows the latest best success
        run.rollouts = EvaluateRollouts(
            state,
            cfg.eval_every,
            writer.snapshot,
            out,
            episodes=cfg.eval_episodes,
            max_steps=cfg.eval_max_steps,
            group=cfg.eval_group,
            loggers=loggers,
            workers=cfg.num_threads or 1,  # the cores the run trains on, one rollout worker each
            task_names=dataset.tasks,
        )
        run.rollouts.register(trainer)
    SaveCheckpoints(state, cfg.ckpt_every, writer).register(trainer)
    StopOnSignal(state, cfg.ckpt_every, writer, trainer, dist).register(trainer)  # last: after the step's save

    if dist.is_main:
        _describe(recipe, dataset, steps, dist, out)
    return run


# -- pieces ----------------------------------------------------------------------------------------------------
def _build_dataset(recipe: RecipeConfig, dist: DistContext, progress: bool) -> TaskDatasets:
    """Rank 0 builds the memmap cache first; the other ranks then open the finished cache."""

    def build() -> TaskDatasets:
        return TaskDatasets.build(
            recipe.data,
            chunk_size=recipe.model.chunk_size,
            observation=recipe.model.observation,
            progress=progress and dist.is_main,
        )

    if not dist.distributed:
        return build()
    import torch.distributed as torch_dist

    dataset = build() if dist.is_main else None
    torch_dist.barrier()
    return dataset if dataset is not None else build()


def _build_policy(recipe: RecipeConfig, device: torch.device) -> TensorDictSequential:
    cfg = recipe.train
    policy = build_policy(recipe.model).to(device)
    if cfg.channels_last:
        policy = policy.to(memory_format=torch.channels_last)
    if cfg.compile:
        for module in policy.modules():
            if isinstance(module, TensorDictModule):
                module.module.compile()  # in place: parameter names and the state_dict stay as they are
    return policy.train()


def _describe(recipe: RecipeConfig, dataset: TaskDatasets, steps: int, dist: DistContext, out: Path) -> None:
    cfg = recipe.train
    how = (
        f"train.steps={cfg.steps}"
        if cfg.steps is not None
        else (
            f"{cfg.epochs} epochs x {dataset.num_train_episodes} training episodes / "
            f"({cfg.batch_size} x {len(dataset.tasks)} tasks x {dist.world_size} processes)"
        )
    )
    log.info("training %s: %d steps (%s) on %s x%d -> %s", recipe.name, steps, how, dist.device, dist.world_size, out)
