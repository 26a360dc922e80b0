"""Recipes: structured configs (dataclasses) + omegaconf loading, composition and validation.

A recipe is YAML. ``base: [other.yaml, ...]`` merges parent recipes first (paths relative to the recipe, or
names under ``recipes/``), so the paper's rows share their parts instead of copying them. ``key=value``
overrides come last. Every key is typed by the dataclasses below: an unknown key is an error that names it and
suggests the closest known one.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

from maeact.losses.config import LossConfig, validate_loss_config
from maeact.modules.config import ModelConfig

RECIPES_DIR = Path(str(resources.files("maeact") / "recipes"))
"""The shipped recipes: package data (``maeact/recipes``, also the repository's top-level ``recipes`` link), so
an installed wheel finds them from any folder."""


class RecipeError(ValueError):
    """A recipe or override that cannot be used; the message names the key or file and the fix."""


@dataclass
class DataConfig:
    """Where the demonstrations are and how they become training samples."""

    tasks: list[str] = field(default_factory=lambda: ["transfer_cube"])
    """Tasks trained on; task_id i is the i-th entry. One task = a separate policy, several = a unified one."""
    root: str = "data"
    """Folder holding ``sim_<task>_scripted`` episode folders (``maeact collect`` writes them there)."""
    cameras: list[str] = field(default_factory=lambda: ["top"])
    """Cameras loaded into the cache (image policies)."""
    image_size: list[int] | None = None
    """Resize images to [H, W] when the cache is built (CPU-size runs); null keeps the stored size."""
    max_episodes: int | None = None
    """Use only the first N episodes of each task (null: all)."""
    val_fraction: float = 0.2
    """Share of each task's episodes held out for the validation loss (split by episode, seeded)."""
    seed: int = 0
    """Seed of the train/validation split."""
    normalization: str = "pooled"
    """Action statistics: ``pooled`` over all tasks (the reference) or ``per_task`` (chosen by the label in
    training and by the policy's believed task at inference)."""
    qpos_normalization: str = "pooled"
    """qpos statistics: ``pooled`` (the reference) or ``per_task`` (label in training; at inference the task the
    prototype believes, so it needs a policy with a prototype)."""
    presence_flags: bool = False
    """State-only policies: append one presence flag per object kind to the object state (docs/design.md, D9):
    a missing object is zero after normalisation, which alone also reads as "at its mean pose". With the two
    paper tasks (disjoint objects) the flags say which objects exist, which the zeroed slots already imply."""
    cache_dir: str | None = None
    """Memmapped dataset cache; null = ``<root>/.cache``. Rebuilt when sources or chunk size change."""


@dataclass
class TrainConfig:
    """Optimisation. Steps are optimiser steps; each draws ``batch_size`` samples from every task."""

    steps: int | None = None
    """Optimiser steps; null derives them from ``epochs`` as ACT did (one sample per training episode)."""
    epochs: int = 2000
    """ACT's epochs (2000 ~ 10k steps for 40 training episodes at batch 8); used when ``steps`` is null."""
    batch_size: int = 8
    """Samples per task per step (per process under DDP)."""
    lr: float = 1e-5
    """AdamW learning rate of everything but the backbone."""
    lr_backbone: float = 1e-5
    """AdamW learning rate of the image backbone."""
    weight_decay: float = 1e-4
    grad_clip: float | None = None
    """Clip the global gradient norm (null: off, as ACT)."""
    lr_schedule: str = "constant"
    """``constant`` (ACT's) or ``cosine``: after the warm-up, cosine decay to ``lr_min_ratio`` x lr at the last step."""
    warmup_steps: int = 0
    """Linear learning-rate warm-up from lr / warmup_steps to lr over the first N steps (either schedule)."""
    lr_min_ratio: float = 0.0
    """Final learning rate of the cosine schedule, as a fraction of ``lr`` (and ``lr_backbone``)."""
    ema: float | None = None
    """Decay of an exponential moving average of the weights (e.g. 0.999; null: off). When on, the average IS
    the run's policy: validation, rollouts, ``best*.pt`` selection and ``maeact eval`` use it; ``last.pt``
    also keeps the raw weights to resume from."""
    grad_method: str = "sum"
    """How the tasks' gradients combine: ``sum`` (Eq. 17, the paper's) or ``pcgrad`` (each task's gradient
    loses its component along another task's conflicting gradient; Yu et al. 2020). ``pcgrad`` costs one
    backward pass per task plus one for cross-task terms (symKL)."""
    grad_cosine_every: int = 0
    """Log ``train/grad_cosine`` (mean pairwise cosine between the tasks' gradients) every N steps (0: off;
    every step under ``pcgrad``, where it is free). Costs one extra backward pass per task on those steps."""
    seed: int = 0
    """Seed of parameters, sampling and the CVAE noise."""
    device: str = "auto"
    """``auto`` (cuda if available), ``cpu``, ``cuda``, ``cuda:1`` ..."""
    log_every: int = 10
    val_every: int = 200
    """Validation loss every N steps (and at the end); the best one is kept as ``best.pt``."""
    ckpt_every: int = 200
    """``last.pt`` every N steps (resume point)."""
    val_batches: int = 4
    eval_every: int = 0
    """Selection rollouts every N steps and at the end (0: off): ``eval_episodes`` episodes per task with
    temporal ensemble on the SELECTION seeds (disjoint from ``maeact eval``'s reported seeds), logged as
    ``eval/success_<task>`` and ``eval/success_mean``; the best mean is kept as ``best_success.pt`` (rank 0;
    the other ranks wait)."""
    eval_episodes: int = 2
    """Selection episodes per task at each rollout evaluation."""
    eval_max_steps: int | None = None
    """Episode length of those rollouts (null: the task's 400 steps)."""
    eval_group: int | None = None
    """Episodes those rollouts play in lockstep through one policy call (null: ``maeact eval``'s default G, 8;
    1 plays each alone at batch 1, as runs did before lockstep groups)."""
    rerun: str = "file"
    """Watching a run with selection rollouts (docs/watching.md): ``file`` records each rollout's first episode per
    task, the selection success and the losses into ``<run>/rollouts.rrd`` on a ``train_step`` timeline
    (`maeact view <run>` opens it); ``serve`` also streams them over gRPC to viewers that connect (port
    ``rerun_port``); ``off``."""
    rerun_port: int = 9876
    """The gRPC port of ``rerun=serve`` (a viewer connects to rerun+http://<host>:<port>/proxy)."""
    compile: bool | str = "auto"
    """torch.compile each network of the policy: true, false or ``auto`` (on CUDA only: on a CPU it does not pay,
    see `maeact.precision.resolve_compile`). The run's config.yaml records what ``auto`` resolved to."""
    amp: bool | str = "auto"
    """bf16 autocast: true, false or ``auto`` (on for image policies and multi-task state-only ones where bf16 is
    native: CUDA with bf16, CPUs with AMX-BF16 / AVX512-BF16; one-task state-only policies stay fp32; see
    `maeact.precision`). The run's config.yaml records what ``auto`` resolved to."""
    channels_last: bool | str = "auto"
    """channels_last memory format for the image backbone: true, false or ``auto`` (on for image policies)."""
    num_threads: int | None = None
    """torch CPU threads (null: torch's default); also the selection rollouts' worker processes (one thread each;
    null: one, on the main process)."""
    deterministic: bool = True
    """torch's deterministic algorithms for the training process, so that two runs from one seed, and a killed
    run resumed, agree bit for bit at any thread count: on the CPU some kernels (``index_put_`` with
    ``accumulate=True``) sum in thread order above one thread, and two-thread runs parted in the 7th digit by
    step ~7. Measured cost at two threads: none within noise (README, Determinism)."""


@dataclass
class RecipeConfig:
    """One experiment: data, model, loss and training, plus where results go."""

    name: str = "unnamed"
    description: str = ""
    paper_row: str | None = None
    """The paper's Table 3 row this recipe reproduces (``act_separate``, ``act_unified``, ``ae_act_ukh``,
    ``mae_act_u`` ...; null: none); `viz/results.py` places its results there."""
    base: list[str] = field(default_factory=list)
    """Parent recipes merged before this one (consumed at load time)."""
    out: str | None = None
    """Run folder; null = ``runs/<name>``."""
    logger: str = "csv"
    """``csv`` or ``wandb`` (offline; CSV is always written too)."""
    resume: bool = False
    """Continue from ``<out>/last.pt``."""
    data: DataConfig = field(default_factory=DataConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    train: TrainConfig = field(default_factory=TrainConfig)


def _known_keys(node: Any, prefix: str = "") -> list[str]:
    keys = []
    if isinstance(node, DictConfig):
        for k in node:
            path = f"{prefix}{k}"
            keys.append(path)
            child = node._get_node(k)
            if isinstance(child, DictConfig):
                keys.extend(_known_keys(child, path + "."))
    return keys


def _unknown_key_error(schema: DictConfig, err: Exception, source: str) -> RecipeError:
    key = getattr(err, "full_key", None) or str(err)
    hint = difflib.get_close_matches(str(key), _known_keys(schema), n=1)
    suggestion = f"; did you mean '{hint[0]}'?" if hint else ""
    return RecipeError(f"unknown recipe key '{key}' in {source}{suggestion}")


def resolve_recipe_path(name_or_path: str | Path, relative_to: Path | None = None) -> Path:
    """A recipe by path, or by name under recipes/ (``mini/act_separate_cube`` -> recipes/mini/...yaml)."""
    text = str(name_or_path)
    candidates = [Path(text)]
    if relative_to is not None:
        candidates.insert(0, relative_to / text)
    suffixed = text if text.endswith((".yaml", ".yml")) else f"{text}.yaml"
    candidates += [Path(suffixed), RECIPES_DIR / suffixed]
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise RecipeError(f"recipe {text!r} not found (looked in {RECIPES_DIR}); `maeact train --list` shows the recipes")


def read_recipe_file(path: Path, seen: tuple[Path, ...]) -> tuple[DictConfig, list[Path]]:
    """One recipe file's own keys (``base`` removed) and its bases' paths, in merge order."""
    if path in seen:
        raise RecipeError(f"recipe {path} includes itself through 'base'")
    try:
        node = OmegaConf.load(path)
    except Exception as e:  # yaml errors carry line numbers in their message
        raise RecipeError(f"recipe {path} is not valid YAML: {e}".splitlines()[0]) from None
    if not isinstance(node, DictConfig):
        raise RecipeError(f"recipe {path} must be a mapping of keys, got {type(node).__name__}")
    parents = node.pop("base", [])
    if isinstance(parents, str):
        parents = [parents]
    names = parents if isinstance(parents, ListConfig | list) else []
    return node, [resolve_recipe_path(parent, path.parent) for parent in names]


def _load_yaml(path: Path, seen: tuple[Path, ...] = ()) -> DictConfig:
    node, parents = read_recipe_file(path, seen)
    merged = OmegaConf.create({})
    for parent in parents:
        merged = OmegaConf.merge(merged, _load_yaml(parent, (*seen, path)))
    return OmegaConf.merge(merged, node)


def load_recipe(name_or_path: str | Path | None, overrides: list[str] | tuple[str, ...] = ()) -> RecipeConfig:
    """Load, compose, override and validate a recipe; returns the typed config.

    Derived fields: ``model.num_tasks`` = number of tasks, ``model.cameras`` = ``data.cameras``, and for
    state-only models ``model.env_state_dim`` = the tasks' object slots (no dimension shared between tasks).
    """
    schema = OmegaConf.structured(RecipeConfig)
    cfg = schema
    if name_or_path is not None:
        path = resolve_recipe_path(name_or_path)
        try:
            cfg = OmegaConf.merge(schema, _load_yaml(path))
        except (ConfigKeyError, ValidationError) as e:
            raise _recipe_error(schema, e, str(path)) from None
    for item in overrides:
        if "=" not in item:
            raise RecipeError(f"override {item!r} must look like key=value (e.g. train.lr=1e-4)")
        _refuse_section_value(schema, item)
        try:
            cfg = OmegaConf.merge(cfg, OmegaConf.from_dotlist([item]))
        except (ConfigKeyError, ValidationError) as e:
            raise _recipe_error(schema, e, f"override {item!r}") from None
    _derive(cfg)
    try:
        recipe: RecipeConfig = OmegaConf.to_object(cfg)
    except ValueError as e:
        raise RecipeError(str(e)) from None
    validate(recipe)
    return recipe


def _refuse_section_value(schema: DictConfig, item: str) -> None:
    """``model=5``: a section given a value (omegaconf's own error names no key: "bad value for 'None'")."""
    key = item.split("=", 1)[0].strip()
    node = OmegaConf.select(schema, key, throw_on_missing=False) if key else None
    if isinstance(node, DictConfig):
        first = next(iter(node), "key")
        raise RecipeError(
            f"override {item!r}: '{key}' is a section of keys, not a value; set one of its keys, e.g. "
            f"{key}.{first}=<value> (`maeact train -h` lists them)"
        )


def _recipe_error(schema: DictConfig, e: Exception, source: str) -> RecipeError:
    if isinstance(e, ConfigKeyError):
        return _unknown_key_error(schema, e, source)
    key = getattr(e, "full_key", "?")
    return RecipeError(f"bad value for '{key}' in {source}: {str(e).splitlines()[0]}")


def _derive(cfg: DictConfig) -> None:
    from maeact.envs.tasks import get_task

    tasks = list(cfg.data.tasks)
    try:
        for t in tasks:
            get_task(t)
    except ValueError as e:
        raise RecipeError(f"data.tasks: {e}") from None
    cfg.model.num_tasks = len(tasks)
    cfg.model.cameras = list(cfg.data.cameras)
    if cfg.model.observation == "state":
        from maeact.envs.tasks import POSE_DIM, object_kinds

        kinds = len(object_kinds(tasks))  # one slot group per object kind (+ its presence flag)
        cfg.model.env_state_dim = POSE_DIM * kinds + (kinds if cfg.data.presence_flags else 0)


def validate(recipe: RecipeConfig) -> None:
    """Cross-section rules (each section validates its own fields)."""
    if not recipe.data.tasks:
        raise RecipeError("data.tasks must name at least one task")
    if len(set(recipe.data.tasks)) != len(recipe.data.tasks):
        raise RecipeError(f"data.tasks repeats a task: {recipe.data.tasks}")
    for name in ("normalization", "qpos_normalization"):
        value = getattr(recipe.data, name)
        if value not in ("pooled", "per_task"):
            raise RecipeError(f"data.{name} must be pooled|per_task, got {value!r}")
    for name in ("normalization", "qpos_normalization"):
        if getattr(recipe.data, name) == "per_task" and len(recipe.data.tasks) > 1 and not recipe.model.has_prototype:
            raise RecipeError(
                f"data.{name}=per_task needs a task prototype to pick the statistics at inference (a policy never "
                "reads the task label there): use model.queries expert|mixture, model.heads=task or "
                "model.prototype=true"
            )
    if recipe.data.seed < 0:
        raise RecipeError(f"data.seed must be >= 0, got {recipe.data.seed}")
    if not 0.0 < recipe.data.val_fraction < 1.0:
        raise RecipeError(f"data.val_fraction must be in (0, 1), got {recipe.data.val_fraction}")
    size = recipe.data.image_size
    if size is not None and (len(size) != 2 or min(size) < 1):
        raise RecipeError(f"data.image_size must be [H, W] of positive sizes (or null: as stored), got {size}")
    if recipe.logger not in ("csv", "wandb"):
        raise RecipeError(f"logger must be csv|wandb, got {recipe.logger!r}")
    _validate_train(recipe.train)
    try:  # the loss too, before any dataset cache is built
        validate_loss_config(recipe.loss, len(recipe.data.tasks))
    except ValueError as e:
        raise RecipeError(str(e)) from None
    if recipe.model.num_tasks < 2 and recipe.model.has_prototype:
        raise RecipeError(
            "a task prototype (model.queries expert|mixture, model.heads task or model.prototype true) needs >= 2 "
            "data.tasks"
        )


LR_SCHEDULES = ("constant", "cosine")
GRAD_METHODS = ("sum", "pcgrad")
RERUN_MODES = ("off", "file", "serve")


def _validate_train(cfg: TrainConfig) -> None:
    lower_bounds = {
        "batch_size": 1,
        "log_every": 1,
        "val_every": 1,
        "ckpt_every": 1,
        "val_batches": 0,
        "eval_every": 0,
        "eval_episodes": 1,
        "warmup_steps": 0,
        "grad_cosine_every": 0,
    }
    for name, low in lower_bounds.items():
        value = getattr(cfg, name)
        if value < low:
            raise RecipeError(f"train.{name} must be >= {low}, got {value}")
    if cfg.seed < 0:
        raise RecipeError(f"train.seed must be >= 0, got {cfg.seed}")
    if cfg.num_threads is not None and cfg.num_threads < 1:
        raise RecipeError(f"train.num_threads must be >= 1 (or null: torch's default), got {cfg.num_threads}")
    if cfg.eval_group is not None and cfg.eval_group < 1:
        raise RecipeError(f"train.eval_group must be >= 1 (or null: the default lockstep group), got {cfg.eval_group}")
    for name in ("lr", "lr_backbone", "weight_decay"):  # torch refuses a negative one only once training starts
        value = getattr(cfg, name)
        if not (math.isfinite(value) and value >= 0):
            raise RecipeError(f"train.{name} must be a finite number >= 0, got {value}")
    if cfg.grad_clip is not None and not (math.isfinite(cfg.grad_clip) and cfg.grad_clip > 0):
        raise RecipeError(f"train.grad_clip must be a finite number > 0 (or null: off), got {cfg.grad_clip}")
    if cfg.lr_schedule not in LR_SCHEDULES:
        raise RecipeError(f"train.lr_schedule must be one of {'|'.join(LR_SCHEDULES)}, got {cfg.lr_schedule!r}")
    if not 0.0 <= cfg.lr_min_ratio <= 1.0:
        raise RecipeError(f"train.lr_min_ratio must be in [0, 1], got {cfg.lr_min_ratio}")
    if cfg.ema is not None and not 0.0 < cfg.ema < 1.0:
        raise RecipeError(f"train.ema must be a decay in (0, 1) such as 0.999 (or null: off), got {cfg.ema}")
    for name in ("amp", "channels_last", "compile"):
        if getattr(cfg, name) not in (True, False, "auto"):
            raise RecipeError(f"train.{name} must be true, false or auto, got {getattr(cfg, name)!r}")
    if cfg.rerun == "False":  # YAML 1.1 reads an unquoted off as false (and on as true: refused below)
        cfg.rerun = "off"
    if cfg.rerun not in RERUN_MODES:
        raise RecipeError(f"train.rerun must be one of {'|'.join(RERUN_MODES)}, got {cfg.rerun!r}")
    if not 1 <= cfg.rerun_port <= 65535:
        raise RecipeError(f"train.rerun_port must be a port number 1-65535, got {cfg.rerun_port}")
    if cfg.grad_method not in GRAD_METHODS:
        raise RecipeError(f"train.grad_method must be one of {'|'.join(GRAD_METHODS)}, got {cfg.grad_method!r}")


def to_yaml(recipe: RecipeConfig) -> str:
    return OmegaConf.to_yaml(OmegaConf.structured(recipe))


def to_dict(recipe: RecipeConfig) -> dict:
    return OmegaConf.to_container(OmegaConf.structured(recipe), resolve=True)  # type: ignore[return-value]
