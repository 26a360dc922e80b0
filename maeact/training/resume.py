"""Continuing a run: open its folder, check the recipe against the checkpoint, restore every piece exactly.

:func:`open_run_folder` decides between a new run and a resume (and cleans what a killed run left behind);
:func:`restore_run` puts the checkpoint's processor, weights, optimiser, EMA, counters and random streams back
into a freshly assembled run, so the continuation equals an uninterrupted run bit for bit.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import torch

from maeact.checkpoint import load_model_state, model_field_diff, read_checkpoint, restore_rng
from maeact.config import RecipeConfig, to_dict
from maeact.data.atomic import sweep_temp_files
from maeact.processor import PolicyProcessor

log = logging.getLogger(__name__)


class RunFolderError(ValueError):
    """The run folder cannot be used as asked (it holds another run and resume is off)."""


def open_run_folder(recipe: RecipeConfig, out: Path) -> dict | None:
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
    stale = [out / n for n in ("metrics", "eval", "best.pt", "best_success.pt", "rollouts.rrd") if (out / n).exists()]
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


def _architecture_fix(recipe: RecipeConfig, payload: dict, out: Path) -> str:
    diff = model_field_diff(payload["recipe"].get("model", {}), to_dict(recipe)["model"])
    what = f" ({'; '.join(diff[:3])})" if diff else ""
    return f"this recipe builds another model{what}: resume with the recipe of that run, or pick a new out= folder"


def restore_run(run, payload: dict, generator: torch.Generator) -> None:
    """Put ``last.pt``'s state into the assembled ``run`` (a :class:`~maeact.training.loop.TrainingRun`)."""
    out, recipe = run.out, run.recipe
    # the run keeps the conversions it started with, even if data were added since
    run.dataset.processor = PolicyProcessor.from_state_dict(payload["processor"])
    load_model_state(run.policy, payload, out / "last.pt", fix=_architecture_fix(recipe, payload, out))
    run.optimizer.load_state_dict(payload["optimizer"])
    state, extra = run.state, payload["extra"]
    state.step = int(payload["step"])
    state.best_val_loss = payload["best_val_loss"]
    state.last_val_loss = extra.get("last_val_loss")
    state.best_success = extra.get("best_success")
    state.pending_rollout = extra.get("pending_rollout")
    if "wall_s" in extra:
        state.wall_s_before, state.clock_from_step = float(extra["wall_s"]), int(extra.get("wall_s_from_step", 0))
    else:  # a checkpoint written before runs kept a clock: it counts from here
        state.wall_s_before, state.clock_from_step = 0.0, state.step
    if run.ema is not None:
        if payload.get("ema") is None:
            raise RunFolderError(f"{out / 'last.pt'} was trained without train.ema: resume it with train.ema=null")
        run.ema.load_model_state(payload["ema"], extra.get("ema_updates", 0))
    rngs = payload["rng"]
    if len(rngs) == run.dist.world_size:
        restore_rng(rngs[run.dist.rank], generator)
    else:
        log.warning(
            "last.pt holds RNG states of %d processes, this job has %d: batches and noise are reseeded, "
            "so the continuation differs from an uninterrupted run",
            len(rngs),
            run.dist.world_size,
        )
