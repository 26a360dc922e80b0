"""Our evaluation results beside the paper's: Table 1/3 in Markdown and a success-rate bar chart (PNG).

Each input is an ``eval.json`` written by ``maeact eval`` (or a folder holding one, e.g. ``runs/x/eval``). A
report is matched to its paper row by recipe name: ``mini/mae_act_ukh``, ``mini_mae_act_ukh`` and
``mae_act_ukh_images`` are all the row ``mae_act_ukh``. Separate ACT runs of one variant (``act_separate_<task>``
with the same prefix and suffix, one per task) are merged into one "ACT (Separate)" row, as in the paper.
Columns are the paper's tasks and then every other task the reports hold, in the task registry's order, so a
six-task report shows six tasks (the paper's rows read "-" where the paper has no number).

    python viz/results.py runs/*/eval/eval.json --out results/fig       # writes results.md and success.png
    python viz/results.py runs/mini/*/eval --paper matched --out results/fig
"""

from __future__ import annotations

import argparse
import json
import math
import textwrap
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure
from matplotlib.patches import Patch

from maeact.analysis.runs import row_and_tasks
from maeact.analysis.tables import table_row
from maeact.analysis.task_style import registry_order, task_color, task_label
from maeact.envs.tasks import TASKS as REGISTRY
from maeact.modules.config import ACT_ENSEMBLE_K
from viz.paper import MODES, PAPER, PAPER_EPISODES, PAPER_ROWS, PAPER_SEEDS, TABLE1, TASKS

MODE_LABELS = {"te": "w/ temporal ensemble", "no_te": "w/o temporal ensemble"}
PAPER_CHOICES = ("all", "table1", "matched", "none")
"""Which paper rows to show: Table 3 (all), Table 1's three, only those we have a run of, or none."""


class EvalFileError(ValueError):
    """An input that is not a usable eval.json (one line: which file, what is wrong, what to do)."""


@dataclass
class Row:
    """One table row / bar group member: the paper's or ours."""

    label: str
    key: str | None
    """The paper row it belongs to (``viz.paper`` name), None for a recipe the paper has no row for."""
    summary: dict[str, dict[str, Any]]
    ours: bool
    sources: list[str] = field(default_factory=list)
    protocol: str = ""
    names: list[str] = field(default_factory=list)
    """Recipe names of our reports in the row (two for a merged ACT (Separate))."""
    short: str = ""
    """Name for the chart's tick labels (a merged ACT (Separate) row is its variant, e.g. mini/act_separate)."""


# -- reading ---------------------------------------------------------------------------------------------------
def load_report(path: str | Path) -> dict[str, Any]:
    """Read one eval.json (or ``<folder>/eval.json``, ``<folder>/eval/eval.json``) and check its shape."""
    path = Path(path)
    if path.is_dir():
        found = [p for p in (path / "eval.json", path / "eval" / "eval.json") if p.is_file()]
        if not found:
            raise FileNotFoundError(f"{path} holds no eval.json; run `maeact eval --ckpt <run>/best.pt` first")
        path = found[0]
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist; run `maeact eval --ckpt <run>/best.pt` to write it")
    try:
        report = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise EvalFileError(f"{path} is not valid JSON ({e}); rerun `maeact eval` to rewrite it") from None
    if not isinstance(report, dict) or not isinstance(report.get("summary"), dict) or "name" not in report:
        raise EvalFileError(f"{path} is not a maeact eval.json (no 'name' and 'summary'); pass the eval.json files")
    if not any(isinstance(report["summary"].get(t), dict) for t in REGISTRY):
        found = ", ".join(map(str, report["summary"])) or "none"
        raise EvalFileError(f"{path} has no results for a registered task (tasks found: {found})")
    for task, modes in report["summary"].items():
        for mode, stat in (modes or {}).items():
            for metric in ("success", "return"):
                cell = (stat or {}).get(metric)
                if cell is not None and not (isinstance(cell, dict) and {"mean", "std"} <= set(cell)):
                    raise EvalFileError(f"{path}: summary.{task}.{mode}.{metric} has no mean/std; rerun `maeact eval`")
    report.setdefault("source", str(path))
    return report


def row_key(name: str) -> str | None:
    """The paper row a recipe name belongs to: the longest row name the base name starts with (``_`` bounded).

    The base name is the part after the last ``/`` with a ``mini_`` prefix dropped, so ``mini/mae_act_ukh``,
    ``mini_mae_act_ukh``, ``mae_act_ukh_seed1`` and ``mae_act_ukh@last`` are ``mae_act_ukh``;
    ``act_separate_insertion`` is ``act_separate``.
    """
    base = name.rsplit("/", 1)[-1]
    base = base.removeprefix("mini_")
    hits = [k for k in PAPER if base == k or base.startswith((k + "_", k + "@"))]
    return max(hits, key=len) if hits else None


def report_row(report: Mapping[str, Any]) -> str | None:
    """The paper row of a report: its recipe's ``paper_row`` field, else (older eval.json files) :func:`row_key`
    of its name."""
    declared = (report.get("recipe") or {}).get("paper_row")
    return declared if declared in PAPER else row_key(str(report["name"]))


def _trained_tasks(report: Mapping[str, Any]) -> list[str]:
    """The tasks a separate policy was trained on: its recipe's, else the task named in its recipe name (the
    longest registered name it holds: ``..._transfer_cube_mirror`` is transfer_cube_mirror, not transfer_cube)."""
    tasks = (report.get("recipe") or {}).get("data", {}).get("tasks")
    if tasks:
        return [t for t in tasks if t in REGISTRY]
    base = str(report["name"]).rsplit("/", 1)[-1] + "_"
    named = [t for t in REGISTRY if f"_{t}_" in base]
    return [max(named, key=len)] if named else []


def report_tasks(reports: Iterable[Mapping[str, Any]], paper: str = "all") -> list[str]:
    """The table's and chart's tasks: the paper's (unless ``paper="none"``) and every registered task a report
    holds results for, in the registry's order."""
    present = [t for rep in reports for t, v in rep["summary"].items() if isinstance(v, dict) and t in REGISTRY]
    return registry_order([*(TASKS if paper != "none" else ()), *present])


def _protocol(report: Mapping[str, Any]) -> str:
    p = report.get("protocol") or {}
    if not p:
        return "protocol unknown"
    text = f"{p.get('episodes_per_seed', '?')} episodes x {p.get('seeds', '?')} seeds"
    steps = p.get("max_steps", 400)
    text += "" if steps == 400 else f", {steps}-step episodes (the paper's are 400)"
    k = p.get("temporal_ensemble_k", ACT_ENSEMBLE_K)  # how chunks were executed, where it is not ACT's way
    text += "" if k == ACT_ENSEMBLE_K else f", TE weight k = {k:g} (ACT's {ACT_ENSEMBLE_K:g})"
    chunk = (report.get("recipe") or {}).get("model", {}).get("chunk_size")
    played = p.get("execute_steps", chunk)
    return text + ("" if played == chunk else f", w/o TE {played} of each {chunk}-step chunk played")


# -- rows ------------------------------------------------------------------------------------------------------
def our_rows(reports: Iterable[Mapping[str, Any]]) -> list[Row]:
    """Our rows in input order; separate ACT reports of the same variant are merged into one row.

    The merged row takes each task only from the report trained on it (a separate policy evaluated on the
    other task is not the paper's "ACT (Separate)" number). Two reports for the same task and variant are an
    error: which one is meant is not ours to guess.
    """
    rows: list[Row] = []
    separate: dict[str, Row] = {}
    for rep in reports:
        name, key, source = str(rep["name"]), report_row(rep), str(rep.get("source", rep["name"]))
        if key != "act_separate":
            summary = {t: dict(rep["summary"][t]) for t in REGISTRY if isinstance(rep["summary"].get(t), dict)}
            rows.append(Row(f"ours: {name}", key, summary, True, [source], _protocol(rep), [name], name))
            continue
        variant, tasks = row_and_tasks(name, {**rep, "recipe": {"data": {"tasks": _trained_tasks(rep)}}})
        row = separate.get(variant)
        if row is None:
            row = separate[variant] = Row("", key, {}, True, [], _protocol(rep), short=variant)
            rows.append(row)
        for t in tasks:
            if t not in rep["summary"]:
                continue
            if t in row.summary:
                raise EvalFileError(
                    f"two ACT (Separate) reports for {t} of {variant}: {row.sources} and {source}; pass one of them"
                )
            row.summary[t] = dict(rep["summary"][t])
        row.sources.append(source)
        row.names.append(name)
        row.label = "ours: " + " + ".join(row.names)
        if _protocol(rep) != row.protocol:
            row.protocol = "; ".join(dict.fromkeys([*row.protocol.split("; "), _protocol(rep)]))
    labels = [r.label for r in rows]
    for r in rows:  # the same recipe twice (best.pt and last.pt, say): tell the rows apart by their file
        if labels.count(r.label) > 1:
            r.label += f" [{', '.join(r.sources)}]"
    return rows


def table_rows(reports: Iterable[Mapping[str, Any]], paper: str = "all") -> list[Row]:
    """Paper rows in the paper's order, each followed by ours of the same row; ours without a paper row last."""
    if paper not in PAPER_CHOICES:
        raise ValueError(f"paper must be one of {'|'.join(PAPER_CHOICES)}, got {paper!r}")
    ours = our_rows(reports)
    out: list[Row] = []
    for prow in PAPER_ROWS:
        mine = [r for r in ours if r.key == prow["name"]]
        show = {"all": True, "table1": prow["name"] in TABLE1, "matched": bool(mine), "none": False}[paper]
        if show:
            summary = prow["summary"]
            protocol = f"{PAPER_EPISODES} episodes x {PAPER_SEEDS} seeds"
            out.append(Row(f"paper: {prow['label']}", prow["name"], summary, False, ["paper"], protocol))
        out += mine
    return out + [r for r in ours if r.key is None]


# -- the table -------------------------------------------------------------------------------------------------
def _cell(stat: Mapping[str, Any] | None, metric: str, digits: int = 2) -> str:
    cell = (stat or {}).get(metric)
    if not cell or cell.get("mean") is None or not math.isfinite(cell["mean"]):
        return "-"
    return f"{cell['mean']:.{digits}f}±{cell['std']:.{digits}f}"


def results_markdown(reports: Sequence[Mapping[str, Any]], paper: str = "all") -> str:
    """Table 1/3 in Markdown (the layout of ``maeact.evaluation.results_table``), paper and ours, with notes."""
    from maeact.evaluation import results_table

    tasks = report_tasks(reports, paper)
    lines = results_table([], tasks).splitlines()[:2]  # the same header as every eval's table.md
    rows = table_rows(reports, paper)
    for row in rows:
        cells = []
        for t in tasks:
            for mode in MODES:
                stat = row.summary.get(t, {}).get(mode)
                cells += [_cell(stat, "success"), _cell(stat, "return")]
        lines.append(table_row([row.label, *cells]))
    lines += ["", "mean ± std over evaluation seeds; Reward = the episode's summed reward (max 4 per step)."]
    lines.append(f"- paper: {PAPER_EPISODES} episodes across {PAPER_SEEDS} seeds (MAE-ACT, Table 3)")
    lines += [f"- {r.label}: {r.protocol} ({', '.join(r.sources)})" for r in rows if r.ours]
    return "\n".join(lines)


# -- the bar chart ---------------------------------------------------------------------------------------------
def _groups(rows: list[Row]) -> list[tuple[str, list[Row]]]:
    """Bar groups: one per paper row (its paper row first), one per ours row the paper has no row for."""
    groups: list[tuple[str, list[Row]]] = []
    index: dict[str, int] = {}
    for row in rows:
        if row.key is not None and row.key in index:
            groups[index[row.key]][1].append(row)
            continue
        title = PAPER[row.key]["label"] if row.key is not None else f"ours: {row.short or row.label}"
        if row.key is not None:
            index[row.key] = len(groups)
        groups.append((title, [row]))
    return groups


def plot_success(
    reports: Sequence[Mapping[str, Any]],
    out: str | Path,
    *,
    paper: str = "all",
    metric: str = "success",
    dpi: int = 100,
) -> Path:
    """Success rate (or ``metric="return"``) per row and task: w/ TE on top, w/o TE below; paper hatched.

    Error bars are the std over seeds. Bars are labelled with their mean so the figure reads without the table.
    """
    if metric not in ("success", "return"):
        raise ValueError(f"metric must be success or return, got {metric!r}")
    rows = table_rows(reports, paper)
    if not rows:
        raise ValueError("nothing to plot: no reports given and paper='none'")
    groups = _groups(rows)
    tasks = report_tasks(reports, paper)
    per_group = [len(members) * len(tasks) for _, members in groups]
    width = 0.8 / max(per_group)
    fig = Figure(figsize=(max(6.0, 1.25 * len(groups) + 1.5), 8.0), dpi=dpi)
    axes = fig.subplots(len(MODES), 1, sharex=True)
    top = 0.0
    for ax, mode in zip(axes, MODES, strict=True):
        for g, (_, members) in enumerate(groups):
            n = len(members) * len(tasks)
            for i, (t, row) in enumerate((t, r) for t in tasks for r in members):
                cell = row.summary.get(t, {}).get(mode, {}).get(metric)
                if not cell or cell.get("mean") is None:
                    continue
                x = g + (i - (n - 1) / 2) * width
                mean, std = float(cell["mean"]), float(cell["std"])
                style = {"color": task_color(t), "edgecolor": "black", "linewidth": 0.5}
                if not row.ours:
                    style.update(alpha=0.45, hatch="//")
                top = max(top, mean + std)
                ax.bar(x, mean, width, yerr=std, capsize=2, error_kw={"linewidth": 0.8}, **style)
                text = f"{mean:.2f}" if metric == "success" else f"{mean:.0f}"
                ax.text(x, mean + std, text, ha="center", va="bottom", fontsize=6, rotation=90)
        ax.set_title(MODE_LABELS[mode], fontsize=10)
        ax.set_ylabel("success rate" if metric == "success" else "reward (episode return)")
        ax.grid(axis="y", alpha=0.3)
    labels = []
    for title, members in groups:
        ours = [f"ours: {m.short or m.label}" for m in members if m.ours and m.key is not None]
        labels.append("\n".join([title, *ours]))
    axes[-1].set_xticks(range(len(groups)), labels, rotation=35, ha="right", fontsize=7)
    handles = [Patch(facecolor=task_color(t), label=task_label(t)) for t in tasks]
    handles += [
        Patch(facecolor="white", edgecolor="black", hatch="//", label="paper (Table 3)"),
        Patch(facecolor="grey", edgecolor="black", label="ours"),
    ]
    for ax in axes:  # room above the tallest error bar for its value label
        ax.set_ylim(0.0, 1.15 if metric == "success" else 1.15 * top or 1.0)
    what = "success rate" if metric == "success" else "reward"
    title = textwrap.wrap(f"{what}: ours (solid) vs the paper (hatched, Table 3); mean ± std over seeds",
                          width=int(12 * fig.get_figwidth()))  # ~12 characters an inch at 11 pt  # fmt: skip
    fig.suptitle("\n".join(title), fontsize=11)
    below_title = 0.965 - 0.025 * (len(title) - 1)
    ncol = min(len(handles), max(4, int(fig.get_figwidth() / 1.7)))  # one line where the figure is wide enough
    fig.legend(handles=handles, loc="upper center", ncol=ncol, fontsize=8, bbox_to_anchor=(0.5, below_title))
    legend_lines = math.ceil(len(handles) / ncol)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, below_title - 0.035 - 0.025 * (legend_lines - 1)))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out


# -- script ----------------------------------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> dict[str, Path]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("evals", nargs="*", type=Path, help="eval.json files (or folders holding one)")
    p.add_argument("--out", type=Path, default=Path("results/fig"), help="output folder (default results/fig)")
    p.add_argument("--paper", choices=PAPER_CHOICES, default="all", help="paper rows to show (default all)")
    args = p.parse_args(argv)
    reports = [load_report(path) for path in args.evals]
    args.out.mkdir(parents=True, exist_ok=True)
    table = results_markdown(reports, args.paper)
    written = {"table": args.out / "results.md"}
    written["table"].write_text(table + "\n")
    written["success"] = plot_success(reports, args.out / "success.png", paper=args.paper)
    written["return"] = plot_success(reports, args.out / "return.png", paper=args.paper, metric="return")
    print(table)
    for path in written.values():
        print(f"wrote {path}")
    return written


if __name__ == "__main__":
    try:
        main()
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f"error: {e}") from None
