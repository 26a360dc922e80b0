"""A study's report from its result folders alone: the tables (``results.md``) and the figures."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from maeact.analysis.runs import Row, RowLayout, load_study
from maeact.analysis.study_figures import curves_figure, success_figure
from maeact.analysis.study_tables import study_markdown
from maeact.analysis.task_style import registry_order
from maeact.data.atomic import write_atomic


@dataclass(frozen=True)
class StudyReport:
    text: str
    written: tuple[Path, ...]


def split_pairs(rows: Mapping[str, Row], pairs: Sequence[tuple[str, str]]) -> tuple[list, list]:
    """The comparisons both of whose rows have results, and those still waiting for one (pending)."""
    ready = [tuple(p) for p in pairs if set(p) <= set(rows)]
    return ready, [tuple(p) for p in pairs if not set(p) <= set(rows)]


def write_study_report(
    folder: Path,
    *,
    layout: Mapping[str, RowLayout] | None = None,
    pairs: Sequence[tuple[str, str]] = (),
    tables: Path,
    figures: Path | None,
    header: str = "",
) -> StudyReport:
    """Write the study's tables to ``tables`` (Markdown) and ``curves.png`` / ``success.png`` into ``figures``
    (None: the tables alone). A comparison whose row has no results yet is listed as pending, not dropped."""
    rows = load_study(Path(folder), layout)
    if not rows:
        raise FileNotFoundError(f"no <unit>/seed<k>/eval.json under {folder}: nothing to report yet")
    ready, pending = split_pairs(rows, pairs)
    tasks = registry_order(t for row in rows.values() for t in row.runs)
    text = (header + "\n\n" if header else "") + study_markdown(rows, tasks, ready, pending) + "\n"
    write_atomic(tables, lambda p: p.write_text(text))
    written = [tables]
    if figures is None:
        return StudyReport(text, tuple(written))
    figures.mkdir(parents=True, exist_ok=True)
    for name, figure in (("curves.png", curves_figure(rows, tasks)), ("success.png", success_figure(rows, tasks))):
        figure.savefig(figures / name, dpi=120)
        written.append(figures / name)
    return StudyReport(text, tuple(written))
