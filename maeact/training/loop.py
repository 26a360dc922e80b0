"""Assemble a run from a recipe: dataset -> policy + loss -> AdamW -> ``torchrl.trainers.Trainer`` with hooks.

:func:`train` is the whole job. :func:`assemble` builds everything without training, so a benchmark (or a
notebook) can drive the same Trainer and read its feed's timings. The run folder holds ``config.yaml`` (the
resolved recipe), ``metrics/`` (torchrl ``CSVLogger`` files, one CSV per scalar: ``step,value``), ``last.pt``
(resume point) and ``best.pt`` (lowest validation loss); with ``logger=wandb`` also an offline ``wandb/`` run.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import random
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.record.loggers import CSVLogger, Logger
from torchrl.trainers import LRSchedulerHook, Trainer

from maeact.checkpoint import (
    capture_rng,
    load_model_state,
    model_field_diff,
    read_checkpoint,
    restore_rng,
    save_checkpoint,
)
from maeact.config import RecipeConfig, TrainConfig, to_dict, to_yaml
from maeact.data.atomic import sweep_temp_files, write_atomic
from maeact.data.dataset import TaskDatasets
from maeact.data.normalize import NormStats
from maeact.losses import MAEACTLoss, build_loss
from maeact.modules import build_policy
from maeact.training.dist import DistContext
from maeact.training.ema import EMAWeights
from maeact.training.feed import DatasetFeed
from maeact.training.hooks import (
    EvaluateRollouts,
    LogMetrics,
    ProgressBar,
    RunState,
    SaveCheckpoints,
    StepCounter,
    UpdateEMA,
    Validate,
    truncate_scalars,
)
from maeact.training.schedule import build_scheduler
from maeact.training.stepper import TrainStepper, build_optimizer

log = logging.getLogger(__name__)


class RunFolderError(ValueError):
    """The run folder cannot be used as asked (it holds another run and resume is off)."""


def derive_seed(seed: int, stream: str, rank: int = 0) -> int:
    """An independent seed per (stream, rank): model init, CVAE noise and dropout, batches, validation."""
    words = [seed, rank, *stream.encode()]
    return int(np.random.SeedSequence(words).generate_state(1, dtype=np.uint64)[0] >> 1)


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

    def close(self) -> None:
        if self.progress is not None:
            self.progress.close()
        for logger in self.loggers:
            logger.shutdown()
        self.loggers = []


class CheckpointWriter:
    """Write ``<out>/<name>`` from the live run (rank 0), with every rank's RNG state (a collective)."""

    def __init__(self, run: TrainingRun, stats: NormStats, extra: dict) -> None:
        self.run = run
        self.stats = stats
        self.extra = extra

    def __call__(self, name: str) -> Path | None:
        run = self.run
        rng = run.dist.gather(capture_rng(run.feed.generator))
        if not run.dist.is_main:
            return None
        return self._save(run.out / name, optimizer=run.optimizer, rng=rng)

    def snapshot(self, path: Path) -> Path:
        """An inference-only checkpoint of the run's policy now (rank 0; no optimiser, no RNG states)."""
        return self._save(path, optimizer=None, rng=None)

    def _save(self, path: Path, *, optimizer, rng) -> Path:
        run = self.run
        extra = {
            **self.extra,
            "last_val_loss": run.state.last_val_loss,
            "best_success": run.state.best_success,
            "ema_updates": run.ema.updates if run.ema is not None else 0,
        }
        return save_checkpoint(
            path,
            recipe=run.recipe,
            policy=run.policy,
            stats=self.stats,
            step=run.state.step,
            optimizer=optimizer,
            rng=rng,
            best_val_loss=run.state.best_val_loss,
            extra=extra,
            ema_model=run.ema.model_state(run.policy) if run.ema is not None else None,
        )


def train(recipe: RecipeConfig, *, progress: bool = True) -> Path:
    """Train ``recipe`` to its last step (or continue it with ``resume=true``); returns the run folder.

    Under ``torchrun`` every process calls this; rank 0 logs and writes the files.

    Examples:
        >>> from maeact.config import load_recipe
        >>> from maeact.train import train
        >>> out = train(load_recipe("mini/act_separate_transfer_cube", ["train.steps=100"]))  # doctest: +SKIP
    """
    dist = DistContext.from_env(recipe.train.device)
    try:
        run = assemble(recipe, dist=dist, progress=progress)
        try:
            if run.state.step >= run.state.steps:
                log.info("%s is already at step %d/%d: nothing to do", run.out, run.state.step, run.state.steps)
            else:
                run.trainer.train()
        finally:
            run.close()
        return run.out
    finally:
        dist.close()


def assemble(recipe: RecipeConfig, *, dist: DistContext | None = None, progress: bool = True) -> TrainingRun:
    """Build the dataset, policy, loss, optimiser, feed, loggers and Trainer; restore ``last.pt`` on resume."""
    dist = dist or DistContext()
    cfg = recipe.train
    out = run_folder(recipe)
    payload = _resume_payload(recipe, out)
    if cfg.num_threads:
        torch.set_num_threads(cfg.num_threads)
    _seed_everything(derive_seed(cfg.seed, "model"))

    dataset = _build_dataset(recipe, dist, progress)
    stats = dataset.stats
    if payload is not None:
        stats = NormStats.from_state_dict(payload["stats"])
        dataset.stats = stats  # the run keeps the normalisation it started with, even if data were added
    policy = _build_policy(recipe, dist.device)
    if payload is not None:
        load_model_state(policy, payload, out / "last.pt", fix=_resume_fix(recipe, payload, out))
    dist.broadcast_parameters(policy)
    loss = build_loss(recipe.loss, policy, num_tasks=len(dataset.tasks))
    optimizer = build_optimizer(policy, cfg, dist.device)
    if payload is not None:
        optimizer.load_state_dict(payload["optimizer"])

    steps = total_steps(cfg, dataset.num_train_episodes, len(dataset.tasks), dist.world_size)
    state = RunState(step=0, steps=steps)
    if payload is not None:
        state.step = int(payload["step"])
        state.best_val_loss = payload["best_val_loss"]
        state.last_val_loss = payload["extra"].get("last_val_loss")
        state.best_success = payload["extra"].get("best_success")
    ema = EMAWeights(policy, cfg.ema) if cfg.ema is not None else None
    if ema is not None and payload is not None:
        if payload.get("ema") is None:
            raise RunFolderError(f"{out / 'last.pt'} was trained without train.ema: resume it with train.ema=null")
        ema.load_model_state(payload["ema"], payload["extra"].get("ema_updates", 0))
    scheduler = build_scheduler(optimizer, cfg, steps, state.step)
    generator = torch.Generator().manual_seed(derive_seed(cfg.seed, "batches", dist.rank))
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

    extra: dict = {}
    loggers = _make_loggers(recipe, out, dist, payload, state.step, extra) if dist.is_main else []
    run = TrainingRun(recipe, out, dist, dataset, policy, loss, optimizer, feed, trainer, state, loggers, ema=ema)
    writer = CheckpointWriter(run, stats, extra)
    StepCounter(state).register(trainer)
    if ema is not None:
        UpdateEMA(ema).register(trainer)
    if scheduler is not None:
        LRSchedulerHook(scheduler, interval="optim").register(trainer)
    samples_per_step = feed.frames_per_batch * dist.world_size
    LogMetrics(loggers, cfg.log_every, state, feed, optimizer, samples_per_step).register(trainer)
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
        on_best=lambda: writer("best.pt"),
        weights=ema.applied if ema is not None else contextlib.nullcontext,
    ).register(trainer)
    if dist.is_main and cfg.eval_every > 0:  # before last.pt, so a resume point knows the latest best success
        EvaluateRollouts(
            state,
            cfg.eval_every,
            writer.snapshot,
            out,
            episodes=cfg.eval_episodes,
            max_steps=cfg.eval_max_steps,
            loggers=loggers,
        ).register(trainer)
    SaveCheckpoints(state, cfg.ckpt_every, writer).register(trainer)

    if payload is not None:
        rngs = payload["rng"]
        if len(rngs) == dist.world_size:
            restore_rng(rngs[dist.rank], generator)
        else:
            log.warning(
                "last.pt holds RNG states of %d processes, this job has %d: batches and noise are reseeded, "
                "so the continuation differs from an uninterrupted run",
                len(rngs),
                dist.world_size,
            )
        log.info("resumed %s at step %d/%d", out / "last.pt", state.step, steps)
    else:
        torch.manual_seed(derive_seed(cfg.seed, "noise", dist.rank))
    if dist.is_main:
        _describe(recipe, dataset, steps, dist, out)
    return run


# -- pieces ----------------------------------------------------------------------------------------------------
def _resume_payload(recipe: RecipeConfig, out: Path) -> dict | None:
    """Open the run folder: the resume checkpoint's payload, or None for a new run (which starts clean).

    Leftovers of interrupted writes are swept first. A folder whose run was killed before its first
    ``last.pt`` holds metrics but no resume point: ``resume=true`` starts it over and discards those files
    (never a mix of old and new rows); without ``resume`` it is refused. Resuming with changed optimisation
    settings is refused with the list of differences (the record must say what was trained).
    """
    removed = sweep_temp_files(out, extra=(".rollout_snapshot.pt",))
    if removed:
        log.info("removed %d leftover temporary file(s) of an interrupted write in %s", len(removed), out)
    last = out / "last.pt"
    if last.exists():
        if not recipe.resume:
            raise RunFolderError(
                f"run folder {out} already holds last.pt; continue it with resume=true, "
                "or train into another folder with out=<folder>"
            )
        payload = read_checkpoint(last)
        changed = optimisation_changes(payload["recipe"].get("train", {}), to_dict(recipe)["train"])
        if changed:
            raise RunFolderError(
                f"resume=true with changed optimisation settings ({'; '.join(changed)}): resume with the "
                f"run's own values (see {out / 'config.yaml'}), or train into a new out= folder"
            )
        return payload
    stale = [out / n for n in ("metrics", "eval", "best.pt", "best_success.pt") if (out / n).exists()]
    if stale:
        if not recipe.resume:
            raise RunFolderError(
                f"run folder {out} holds files of a run that stopped before its first checkpoint "
                f"({', '.join(p.name for p in stale)}); resume=true starts it over (discarding them), "
                "or train into another folder with out=<folder>"
            )
        log.warning("%s has no last.pt: starting the run over and discarding %s", out, [p.name for p in stale])
        for p in stale:
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    elif recipe.resume:
        log.info("resume=true but %s has no last.pt: starting a new run", out)
    return None


OPTIMISATION_FIELDS = ("lr", "lr_backbone", "weight_decay", "batch_size", "grad_clip", "lr_schedule",
                       "warmup_steps", "lr_min_ratio", "ema", "grad_method", "seed", "amp")  # fmt: skip
"""``train.*`` fields a resumed run must keep: the restored optimiser, schedule and streams embody them."""


def optimisation_changes(saved: dict, current: dict) -> list[str]:
    """``train.<field>: saved -> current`` for every optimisation setting that differs (steps too when the
    schedule depends on them: a cosine decay is laid out over the run's length)."""
    fields = list(OPTIMISATION_FIELDS)
    if current.get("lr_schedule") == "cosine":
        fields += ["steps", "epochs"]
    return [
        f"train.{name}: {saved.get(name)!r} -> {current.get(name)!r}"
        for name in fields
        if name in saved and saved.get(name) != current.get(name)
    ]


def _resume_fix(recipe: RecipeConfig, payload: dict, out: Path) -> str:
    diff = model_field_diff(payload["recipe"].get("model", {}), to_dict(recipe)["model"])
    what = f" ({'; '.join(diff[:3])})" if diff else ""
    return f"this recipe builds another model{what}: resume with the recipe of that run, or pick a new out= folder"


def _seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)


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


def _make_loggers(
    recipe: RecipeConfig, out: Path, dist: DistContext, payload: dict | None, step: int, extra: dict
) -> list[Logger]:
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "config.yaml", lambda p: p.write_text(to_yaml(recipe)))
    if payload is not None:
        truncate_scalars(out / "metrics", step)
    loggers: list[Logger] = [CSVLogger(exp_name="metrics", log_dir=str(out))]
    if recipe.logger == "wandb":
        from torchrl.record.loggers.wandb import WandbLogger

        os.environ["WANDB_MODE"] = "offline"
        run_id = (payload or {}).get("extra", {}).get("wandb_id")
        wandb = WandbLogger(
            exp_name=recipe.name.replace("/", "-"),
            offline=True,
            save_dir=str(out),
            id=run_id,
            project="maeact",
            log_env_packages=False,
        )
        wandb.log_hparams(to_dict(recipe))
        extra["wandb_id"] = wandb.experiment.id
        loggers.append(wandb)
    return loggers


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
