"""A study manifest (``studies/<name>/study.yaml``): the question, the data, the rows, the training seeds, one
protocol and the comparisons, as data. Typed by the dataclasses below and validated before torch is imported,
with "did you mean" for a key that does not exist, like a recipe.

A row is one recipe (a multi-task policy) or several one-task recipes shown as one row (``parts``: the separate
baseline). Each recipe trained with one training seed is a *job*; its results go to ``<study>/<unit>/seed<k>/``,
``unit`` being the row's name for a ``recipe`` row and each part's file name for a ``parts`` row.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, MissingMandatoryValue, ValidationError

from maeact.analysis.runs import RowLayout
from maeact.config import RecipeError, load_recipe, resolve_recipe_path

MANIFEST_NAME = "study.yaml"
PRECISIONS = {"fp32": "false", "bf16": "true", "auto": "auto"}
"""A study's precision and the ``train.amp`` it sets (``auto`` lets the machine decide: avoid it in a study)."""
CHECKPOINTS = ("best_success", "best", "last")
TE_MODES = ("on", "off", "both")


class ManifestError(ValueError):
    """A study manifest that cannot be used; the message names the key or file and the fix."""


@dataclass
class DatasetSpec:
    """Scripted demonstrations a study's rows train on (``maeact collect``, resumable: what exists is kept)."""

    root: str = "data"
    """Folder of ``sim_<task>_scripted`` episode folders (relative to where ``maeact study`` runs)."""
    episodes: int = 50
    seed: int = 0
    """The first episode's seed (episode i has seed + i)."""
    cameras: list[str] = field(default_factory=list)
    """Rendered cameras; none for state-only rows (nothing is rendered)."""
    image_size: list[int] | None = None
    """[H, W] of the stored frames (null: the collector's default)."""
    shadows: bool = True
    multisample: int = 4
    workers: int = 1


@dataclass
class RowSpec:
    recipe: str | None = None
    """A recipe: a path relative to the study folder (``recipes/x.yaml``) or a packaged recipe name."""
    parts: list[str] = field(default_factory=list)
    """Or one-task recipes shown as one row (each part its own job and results folder)."""
    overrides: list[str] = field(default_factory=list)
    seeds: list[int] | None = None
    """Training seeds of this row (null: the study's)."""
    part_seeds: dict[str, list[int]] = field(default_factory=dict)
    """A part's own training seeds, by its unit name (a part reused from another study with more seeds)."""
    data: str | None = None
    """Which of the study's datasets (null: the first)."""
    precision: str | None = None
    """fp32 | bf16 | auto (null: the study's)."""
    checkpoints: list[str] | None = None
    """Reported checkpoints of this row (null: the protocol's)."""
    group: int | None = None
    """Lockstep group of this row's reported evaluation (null: the protocol's); a row that differs only in G is
    how a study measures what G costs or saves (studies/lockstep-timing)."""
    task_oracle: bool = False
    """Also evaluate the first reported checkpoint with the true task routing its expert queries and heads
    (``maeact eval --task-oracle``; policies whose decoder the task routes): the row ``<row>@oracle``, whose gap
    to the row is what task identification costs."""
    label: str = ""


@dataclass
class SelectionSpec:
    """Training-time selection rollouts on the selection seeds (null keeps each recipe's own setting)."""

    every: int | None = None
    episodes: int | None = None


@dataclass
class ReportSpec:
    """The reported evaluation on the evaluation seeds, disjoint from the selection ones."""

    checkpoints: list[str] = field(default_factory=lambda: ["best_success"])
    """``best_success`` (the selection's pick), ``best`` (lowest validation loss), ``last``: last.pt is evaluated
    into ``last/`` only where it is another step than the first checkpoint's."""
    episodes: int = 50
    """Episodes per evaluation seed."""
    seed_groups: int = 2
    temporal_ensemble: str = "both"
    last_temporal_ensemble: str = "on"
    oracle_temporal_ensemble: str = "on"
    """Modes of a ``task_oracle`` row's oracle evaluation (with TE: the mode the rows are compared in)."""
    workers: int = 1
    max_steps: int | None = None
    """Episode length (null: the task's 400 steps; shorter only for a smoke study)."""
    group: int = 1
    """Episodes played in lockstep through one policy call (``maeact eval --group``): G changes the episodes'
    floating-point sums, so a study states it and keeps one G; 1 is how every committed study was evaluated, 8
    plays ~2x the episodes a minute on a 2-core CPU (results/bench/eval_lockstep.txt)."""


@dataclass
class ProtocolSpec:
    selection: SelectionSpec = field(default_factory=SelectionSpec)
    report: ReportSpec = field(default_factory=ReportSpec)


@dataclass
class JobsSpec:
    """What every job runs with, stated so that a study does not inherit it from a machine."""

    precision: str = "fp32"
    threads: int = 1
    """torch threads per job (also its selection rollouts' worker processes)."""


@dataclass
class ManifestConfig:
    name: str = MISSING
    question: str = ""
    runs: str | None = None
    """Where the jobs' run folders (checkpoints) go; null: ``runs/<name>``."""
    seeds: list[int] = field(default_factory=lambda: [0])
    data: dict[str, DatasetSpec] = field(default_factory=dict)
    """The datasets by name (``state: {root: data, episodes: 50, cameras: []}``); a row names one (default the
    first)."""
    rows: dict[str, RowSpec] = MISSING
    protocol: ProtocolSpec = field(default_factory=ProtocolSpec)
    jobs: JobsSpec = field(default_factory=JobsSpec)
    comparisons: list[list[str]] = field(default_factory=list)
    """Row pairs [a, b]: b - a per task and mode with the two-level bootstrap (``<row>@last``: its last.pt;
    ``<row>@oracle``: its task-oracle evaluation)."""


@dataclass(frozen=True)
class Job:
    """One recipe x training seed of a study: where it trains, what it runs and where its results go."""

    row: str
    unit: str
    seed: int
    recipe: str
    """The recipe file (absolute path)."""
    recipe_name: str
    """The recipe as the manifest names it (what the timing record keeps)."""
    overrides: tuple[str, ...]
    """Every override ``maeact train`` gets but ``out``, ``resume`` and ``train.seed``."""
    run_dir: str
    result_dir: str
    dataset: str
    threads: int
    precision: str
    checkpoints: tuple[str, ...]
    tasks: tuple[str, ...] = ()
    """The recipe's tasks (empty when the manifest was read without loading its recipes)."""
    group: int | None = None
    """The row's own lockstep group for its reported evaluation (null: the protocol's)."""
    task_oracle: bool = False
    """Also evaluate the first reported checkpoint with ``--task-oracle`` (into ``oracle/``)."""

    @property
    def key(self) -> str:
        return f"{self.unit}/seed{self.seed}"


@dataclass(frozen=True)
class Study:
    """A validated manifest: its folder, its config and the jobs it declares, in row order."""

    folder: Path
    config: ManifestConfig
    jobs: tuple[Job, ...]
    tasks: dict[str, tuple[str, ...]]
    """Per dataset: the tasks its rows train on (what to collect)."""

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def runs_root(self) -> Path:
        return Path(self.config.runs or f"runs/{self.config.name}")

    def layout(self) -> dict[str, RowLayout]:
        """The rows as the report reads them: each row's units and seeds."""
        out: dict[str, RowLayout] = {}
        for name, row in self.config.rows.items():
            jobs = [j for j in self.jobs if j.row == name]
            units = tuple(dict.fromkeys(j.unit for j in jobs))
            out[name] = RowLayout(units, tuple(sorted({j.seed for j in jobs})), merged=bool(row.parts))
        return out

    def comparisons(self) -> list[tuple[str, str]]:
        return [(a, b) for a, b in self.config.comparisons]


def _keys(node: DictConfig, prefix: str = "") -> list[str]:
    found = []
    for key in node:
        found.append(f"{prefix}{key}")
        child = node._get_node(key)
        if isinstance(child, DictConfig):
            found += _keys(child, f"{prefix}{key}.")
    return found


def _read(path: Path) -> ManifestConfig:
    schema = OmegaConf.structured(ManifestConfig)
    try:
        node = OmegaConf.load(path)
    except FileNotFoundError:
        raise
    except Exception as e:  # yaml errors carry the line in their message
        raise ManifestError(f"{path} is not valid YAML: {str(e).splitlines()[0]}") from None
    if not isinstance(node, DictConfig):
        raise ManifestError(f"{path} must be a mapping of keys (name, rows, ...), got {type(node).__name__}")
    try:
        merged = OmegaConf.merge(schema, node)
        return OmegaConf.to_object(merged)  # type: ignore[return-value]
    except ConfigKeyError as e:
        key = str(getattr(e, "full_key", "") or e)
        generic = OmegaConf.structured(ManifestConfig)  # a row's or dataset's keys: the spec's own
        generic.rows = {"<row>": RowSpec()}
        generic.data = {"<data>": DatasetSpec()}
        names = [k.replace("<row>", key.split(".")[1]) if key.startswith("rows.") else k for k in _keys(generic)]
        names = [k.replace("<data>", key.split(".")[1]) if key.startswith("data.") else k for k in names]
        hint = difflib.get_close_matches(key, names, n=1)
        raise ManifestError(
            f"unknown key '{key}' in {path}" + (f"; did you mean '{hint[0]}'?" if hint else "")
        ) from None
    except MissingMandatoryValue as e:
        raise ManifestError(f"{path} has no '{getattr(e, 'full_key', e)}' (a study needs a name and rows)") from None
    except ValidationError as e:
        key = getattr(e, "full_key", "?")
        raise ManifestError(f"bad value for '{key}' in {path}: {str(e).splitlines()[0]}") from None


def manifest_path(folder_or_file: str | Path) -> Path:
    path = Path(folder_or_file)
    path = path / MANIFEST_NAME if path.is_dir() else path
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} does not exist; a study is a folder holding {MANIFEST_NAME} (docs/studies.md shows one)"
        )
    return path


def _choice(value: str, allowed, what: str) -> str:
    if value not in allowed:
        hint = difflib.get_close_matches(str(value), list(allowed), n=1)
        extra = f"; did you mean '{hint[0]}'?" if hint else ""
        raise ManifestError(f"{what} must be one of {'|'.join(allowed)}, got {value!r}{extra}")
    return value


def _row_jobs(study: Path, cfg: ManifestConfig, name: str, row: RowSpec, runs_root: Path, check: bool) -> list[Job]:
    if bool(row.recipe) == bool(row.parts):
        raise ManifestError(f"rows.{name} needs either 'recipe' (one policy) or 'parts' (one-task recipes), not "
                            f"{'both' if row.recipe else 'neither'}")  # fmt: skip
    dataset = row.data or next(iter(cfg.data), None)
    if dataset not in cfg.data:
        known = ", ".join(cfg.data) or "none"
        raise ManifestError(f"rows.{name}.data names no dataset of the study: {dataset!r} (datasets: {known})")
    precision = _choice(row.precision or cfg.jobs.precision, PRECISIONS, f"rows.{name}.precision")
    checkpoints = tuple(row.checkpoints or cfg.protocol.report.checkpoints)
    for c in checkpoints:
        _choice(c, CHECKPOINTS, f"rows.{name}.checkpoints")
    selection = cfg.protocol.selection
    common = [f"data.root={cfg.data[dataset].root}", f"train.num_threads={cfg.jobs.threads}",
              f"train.amp={PRECISIONS[precision]}"]  # fmt: skip
    common += [f"train.eval_every={selection.every}"] if selection.every is not None else []
    common += [f"train.eval_episodes={selection.episodes}"] if selection.episodes is not None else []
    jobs = []
    overrides = (*common, *row.overrides)
    for recipe_name in [row.recipe] if row.recipe else row.parts:
        try:
            path = resolve_recipe_path(recipe_name, study)
            recipe = load_recipe(path, list(overrides)) if check else None
        except RecipeError as e:
            raise ManifestError(f"rows.{name}: {e}") from None
        tasks = tuple(recipe.data.tasks) if recipe is not None else ()
        if row.task_oracle and recipe is not None and not recipe.model.reads_task:
            raise ManifestError(f"rows.{name}.task_oracle: {recipe_name} routes nothing by the task "
                                "(positional queries, one shared head): the oracle would change nothing")  # fmt: skip
        if row.parts and check and len(tasks) != 1:
            raise ManifestError(f"rows.{name}.parts: {recipe_name} trains {len(tasks)} tasks; a part is a one-task "
                                "recipe (use 'recipe' for a multi-task row)")  # fmt: skip
        unit = name if row.recipe else path.stem
        for seed in row.part_seeds.get(unit) or (row.seeds if row.seeds is not None else cfg.seeds):
            folder = f"{unit}/seed{seed}"
            jobs.append(Job(name, unit, int(seed), str(path), recipe_name, overrides, str(runs_root / folder),
                            str(study / folder), dataset, cfg.jobs.threads, precision, checkpoints, tasks,
                            row.group, row.task_oracle))  # fmt: skip
    return jobs


def load_study(folder_or_file: str | Path, check_recipes: bool = True) -> Study:
    """Read and validate a study manifest: every recipe found and (``check_recipes``) valid with its overrides,
    every comparison naming a row, no two jobs writing one folder. Imports no torch. ``check_recipes=False``
    (status, report, stop) only finds the recipe files: loading ~30 recipes takes seconds."""
    path = manifest_path(folder_or_file)
    cfg = _read(path)
    folder = path.parent
    if cfg.jobs.threads < 1:
        raise ManifestError(f"jobs.threads must be >= 1, got {cfg.jobs.threads}")
    report = cfg.protocol.report
    _choice(report.temporal_ensemble, TE_MODES, "protocol.report.temporal_ensemble")
    _choice(report.last_temporal_ensemble, TE_MODES, "protocol.report.last_temporal_ensemble")
    _choice(report.oracle_temporal_ensemble, TE_MODES, "protocol.report.oracle_temporal_ensemble")
    for key, low in (("episodes", 1), ("seed_groups", 1), ("workers", 1), ("group", 1)):
        if getattr(report, key) < low:
            raise ManifestError(f"protocol.report.{key} must be >= {low}, got {getattr(report, key)}")
    for name, row in (cfg.rows or {}).items():
        if row.group is not None and row.group < 1:
            raise ManifestError(f"rows.{name}.group must be >= 1 (or null: the protocol's), got {row.group}")
    if not cfg.rows:
        raise ManifestError(f"{path} declares no rows")
    if not cfg.data:
        raise ManifestError(f"{path} declares no data (e.g. data: {{state: {{root: data, cameras: []}}}})")
    runs_root = Path(cfg.runs or f"runs/{cfg.name}")
    jobs = [
        job for name, row in cfg.rows.items() for job in _row_jobs(folder, cfg, name, row, runs_root, check_recipes)
    ]
    seen: dict[str, str] = {}
    for job in jobs:
        if job.key in seen:
            raise ManifestError(f"rows {seen[job.key]} and {job.row} both write {job.key}; give one another name")
        seen[job.key] = job.row
    names = set(cfg.rows) | {f"{n}@last" for n in cfg.rows}
    names |= {f"{n}@oracle" for n, row in cfg.rows.items() if row.task_oracle}
    for pair in cfg.comparisons:
        if len(pair) != 2:
            raise ManifestError(f"a comparison is a pair [a, b], got {list(pair)}")
        for side in pair:
            if side not in names:
                hint = difflib.get_close_matches(side, sorted(names), n=1)
                extra = f"; did you mean '{hint[0]}'?" if hint else ""
                raise ManifestError(f"comparisons: {side!r} is no row of {path}{extra}")
    tasks: dict[str, tuple[str, ...]] = {}
    for job in jobs:
        tasks[job.dataset] = tuple(dict.fromkeys([*tasks.get(job.dataset, ()), *job.tasks]))
    return Study(folder, cfg, tuple(jobs), tasks)
