"""A study's runs gathered into rows: each ``<unit>/seed<k>/`` result folder (its ``eval.json`` and metrics) is
one training run, and a row is one unit (a multi-task recipe) or several one-task units shown together (the
separate baseline). A study manifest names each row's units (``maeact.study``); without one, a one-task unit
named after its task (``act_separate_<task>[_suffix]``) joins the row named without it, as the paper merges
its separate ACT policies. ``<unit>/seed<k>/last/eval.json`` (the run's last.pt) is the row ``<row>@last``, and
``<unit>/seed<k>/oracle/eval.json`` (its selected checkpoint with the true task routing, ``--task-oracle``) the row
``<row>@oracle``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from maeact.analysis.metrics import load_metrics

MODES = {"te": "w/ TE", "no_te": "w/o TE"}
VARIANTS = {"": "", "@last": "last", "@oracle": "oracle"}
"""Row-name suffix -> the subfolder of ``<unit>/seed<k>/`` holding that evaluation (the selected checkpoint's is
the folder's own ``eval.json``)."""


def is_variant(row_name: str) -> bool:
    """``<row>@last`` / ``<row>@oracle``: another evaluation of a row's runs, not runs of their own."""
    return "@" in row_name


@dataclass
class Run:
    """One training run (row x seed): its reported evaluation and its selection curves."""

    seed: int
    summary: dict  # task -> mode -> summary of eval.json
    curves: dict[str, list[tuple[int, float]]]  # task -> [(step, success)]
    step: int | None = None
    """Step of the evaluated (selected) checkpoint."""
    confusion: dict | None = None
    """The eval.json's prototype confusion matrix (policies with a task prototype)."""
    final_step: int | None = None
    """The run's last training step (its recipe's ``train.steps``; None in a report without the recipe)."""
    curve_episodes: dict[str, dict[int, float]] = field(default_factory=dict)
    """task -> {step: episodes behind that selection point} (``eval/episodes_<task>.csv``)."""
    path: Path | None = None
    """The run's folder (``<row>/seed<k>``: its metrics and eval.json)."""
    trained: list[str] = field(default_factory=list)
    """The tasks it was trained on, in its recipe's order (the ``<i>`` of its ``l1_task<i>`` curves)."""


@dataclass
class Row:
    name: str
    runs: dict[str, list[Run]] = field(default_factory=dict)
    """task -> runs (a merged separate row has different runs per task)."""


def trained_tasks(report: Mapping) -> list[str]:
    """The tasks a run was trained on: its recipe's ``data.tasks``, else the ones it was evaluated on."""
    return (report.get("recipe") or {}).get("data", {}).get("tasks") or list(report["summary"])


def row_and_tasks(name: str, report: Mapping) -> tuple[str, list[str]]:
    """The row a run belongs to and the tasks it reports for it.

    A run trained on one task (its recipe's ``data.tasks``; else the one task it was evaluated on) whose name
    holds that task (``act_separate_stack_cube_six``) is that task's part of the row named without it
    (``act_separate_six``); any other run is its own row, for every task it was evaluated on.
    """
    evaluated = list(report["summary"])
    trained = trained_tasks(report)
    if len(trained) == 1 and trained[0] in evaluated:
        row = re.sub(rf"_{re.escape(trained[0])}(?=_|$)", "", name, count=1)
        if row != name:
            return row, [trained[0]]
    return name, evaluated


@dataclass(frozen=True)
class RowLayout:
    """Which result folders a row is made of: its units (``<unit>/seed<k>/``; several one-task units for a
    separate baseline) and, if given, the training seeds it holds (others on disk are left out)."""

    units: tuple[str, ...]
    seeds: tuple[int, ...] | None = None
    merged: bool = False
    """The units are one-task policies (a separate baseline): each gives the row only the task it learned."""


def _legacy_layout(folder: Path) -> dict[str, RowLayout]:
    """Rows by name (:func:`row_and_tasks`), for a results folder without a manifest."""
    units: dict[str, list[str]] = {}
    for report_path in sorted(folder.glob("*/seed*/eval.json")):
        unit = report_path.parent.parent.name
        row, _ = row_and_tasks(unit, json.loads(report_path.read_text()))
        units.setdefault(row, [])
        if unit not in units[row]:
            units[row].append(unit)
    return {row: RowLayout(tuple(names), merged=names != [row]) for row, names in units.items()}


def _seed_folders(folder: Path, unit: str, seeds: Sequence[int] | None) -> list[Path]:
    found = sorted((folder / unit).glob("seed*"), key=lambda p: (len(p.name), p.name))
    runs = [p for p in found if p.name.removeprefix("seed").isdigit() and (p / "eval.json").is_file()]
    return [p for p in runs if seeds is None or int(p.name.removeprefix("seed")) in seeds]


def _load_run(run_dir: Path, report: dict, own: list[str], with_curves: bool) -> Run:
    curves, episodes = {}, {}
    metrics = load_metrics(run_dir) if with_curves else {}  # an @last / @oracle run's curves are the selected run's
    for task in own:
        curves[task] = metrics.get(f"eval/success_{task}", [])
        episodes[task] = dict(metrics.get(f"eval/episodes_{task}", []))
    summary = {t: report["summary"][t] for t in own}
    final = ((report.get("recipe") or {}).get("train") or {}).get("steps")
    seed = int(run_dir.name.removeprefix("seed"))
    return Run(seed, summary, curves, report.get("checkpoint_step"), report.get("confusion"), final, episodes,
               run_dir, trained_tasks(report))  # fmt: skip


def load_study(folder: Path, layout: Mapping[str, RowLayout] | None = None) -> dict[str, Row]:
    """The rows of a study folder: each row's ``<unit>/seed<k>/eval.json`` (the selected checkpoint), then, as
    the rows ``<row>@last`` and ``<row>@oracle``, each ``<unit>/seed<k>/last/eval.json`` (the run's last.pt) and
    ``oracle/eval.json`` (the selected checkpoint with ``--task-oracle``). ``layout`` (a
    manifest's rows) names each row's units; without it the rows come from the units' names. A row of several
    units takes from each the task it was trained on; a row of one unit every task it was evaluated on."""
    folder = Path(folder)
    layout = _legacy_layout(folder) if layout is None else layout
    rows: dict[str, Row] = {}
    for suffix, sub in VARIANTS.items():
        for name, spec in layout.items():
            for unit in spec.units:
                for run_dir in _seed_folders(folder, unit, spec.seeds):
                    report_path = run_dir / sub / "eval.json"
                    if not report_path.is_file():
                        continue
                    report = json.loads(report_path.read_text())
                    evaluated, trained = list(report["summary"]), trained_tasks(report)
                    own = [t for t in trained if t in evaluated] if spec.merged else evaluated
                    run = _load_run(run_dir, report, own, with_curves=not sub)
                    row = rows.setdefault(name + suffix, Row(name + suffix))
                    for task in own:
                        row.runs.setdefault(task, []).append(run)
    _selected_at_the_end_is_last(rows)
    return rows


def _selected_at_the_end_is_last(rows: dict[str, Row]) -> None:
    """A seed whose selection picked the final step has no ``last/`` evaluation (a study skips it): its
    selected evaluation IS its last one, so it joins ``<row>@last`` (TE, as the other last evaluations), and the
    @last row averages over every seed of the row, not only those that selected earlier. This holds for every
    task of the row, also one whose runs all selected their final step (the cube half of a separate row), so a
    run's final step is its recipe's ``train.steps``, else the step of the row's last evaluations."""
    for name, last_row in [(n, r) for n, r in rows.items() if n.endswith("@last")]:
        selected = rows.get(name.removesuffix("@last"))
        if selected is None:
            continue
        last_steps = [r.step for runs in last_row.runs.values() for r in runs if r.step is not None]
        fallback = max(last_steps, default=None)
        joined: dict[int, Run] = {}  # one @last run per training run, shared by its tasks (as loaded runs are)
        for task, runs in selected.runs.items():
            last_runs = last_row.runs.get(task, [])
            seeds = {r.seed for r in last_runs}
            for run in runs:
                final = run.final_step or fallback
                if final is not None and run.step == final and run.seed not in seeds:
                    if id(run) not in joined:
                        te = {t: {"te": modes["te"]} for t, modes in run.summary.items() if "te" in modes}
                        joined[id(run)] = Run(run.seed, te, {t: [] for t in run.curves}, run.step, run.confusion,
                                              final, path=run.path, trained=run.trained)  # fmt: skip
                    last_runs.append(joined[id(run)])
            if last_runs:
                last_row.runs[task] = sorted(last_runs, key=lambda r: r.seed)
