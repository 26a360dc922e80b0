"""The committed studies' reports regenerate from their eval.json and metrics.csv files alone, with the numbers
their READMEs quote: every "mean ± std (each seed's value, ...)" cell of a study's README, the verdict's row
differences, and the committed results.md itself."""

from __future__ import annotations

import re

import pytest

from maeact.analysis.report import write_study_report
from maeact.study.manifest import load_study
from tests.scripts import ROOT

NUM = r"\d\.\d\d"
VERDICTS = {
    "cpu-study-2": [
        # MAE-ACT U+K+H minus separate ACT, insertion w/ TE, 12000 steps: level (the verdict)
        ("act_separate_d256_long", "mae_act_ukh_d256_long", "Peg Insertion", "w/ TE", "+0.02 | [-0.15, +0.18]"),
        # MAE-ACT minus unified ACT, selected and at step 12000
        ("act_unified_d256_long", "mae_act_ukh_d256_long", "Peg Insertion", "w/ TE", "+0.34 | [+0.12, +0.56]"),
        ("act_unified_d256_long@last", "mae_act_ukh_d256_long@last", "Peg Insertion", "w/ TE",
         "+0.41 | [+0.24, +0.56]"),
    ],
    "six-tasks": [
        ("act_separate_six", "mae_act_ukh_six", "**mean over the 6 tasks**", "w/ TE", "-0.33 | [-0.39, -0.26]"),
        ("act_separate_six", "act_unified_six", "**mean over the 6 tasks**", "w/ TE", "-0.42 | [-0.49, -0.35]"),
        ("act_unified_six", "mae_act_ukh_six", "**mean over the 6 tasks**", "w/ TE", "+0.09 | [+0.05, +0.13]"),
        ("act_separate_six", "mae_act_ukh_detach_six", "**mean over the 6 tasks**", "w/ TE", "-0.11 | [-0.19, -0.03]"),
        ("act_separate_six", "mae_act_ukh_start_six", "**mean over the 6 tasks**", "w/ TE", "-0.12 | [-0.20, -0.05]"),
        ("act_separate_six", "mae_act_ukh_start_presence_six", "**mean over the 6 tasks**", "w/ TE",
         "-0.11 | [-0.19, -0.04]"),
    ],
}  # fmt: skip


def readme_cells(text: str) -> set[tuple[str, str, tuple[str, ...]]]:
    """Every ``m ± s (v1, v2, ...)`` the README quotes (also ``m ± s / x (stage; v1, v2)``): (mean, std, values)."""
    found = set()
    for m in re.finditer(rf"({NUM}) ± ({NUM})\*{{0,2}} (?:/ [^()|]*?)?\(([^()]*)\)", text):
        inside = m.group(3).split(";")[-1]
        if re.fullmatch(rf"\s*{NUM}(, {NUM})+\s*", inside):
            found.add((m.group(1), m.group(2), tuple(re.findall(NUM, inside))))
    return found


def report_cells(text: str) -> set[tuple[str, str, tuple[str, ...]]]:
    """Every ``**m ± s** (v1, v2; N ep)`` cell of a generated report."""
    return {(m.group(1), m.group(2), tuple(re.findall(NUM, m.group(3).split(";")[0])))
            for m in re.finditer(rf"\*\*({NUM}) ± ({NUM})\*\* \(([^()]*)\)", text)}  # fmt: skip


@pytest.fixture(scope="module", params=sorted(VERDICTS))
def regenerated(request, tmp_path_factory) -> tuple[str, str]:
    name = request.param
    study = load_study(ROOT / "studies" / name, check_recipes=False)
    out = tmp_path_factory.mktemp(name)
    from maeact.study.report import report_header

    report = write_study_report(study.folder, layout=study.layout(), pairs=study.comparisons(),
                                tables=out / "results.md", figures=None, header=report_header(study))  # fmt: skip
    return name, report.text


def test_the_committed_report_is_the_regenerated_one(regenerated):
    name, text = regenerated
    committed = (ROOT / "studies" / name / "results.md").read_text()
    assert committed.split("## Success rate", 1)[1] == text.split("## Success rate", 1)[1]


def test_every_cell_the_readme_quotes_is_in_the_report(regenerated):
    name, text = regenerated
    quoted = readme_cells((ROOT / "studies" / name / "README.md").read_text())
    assert len(quoted) > 30  # the parser finds the README's tables
    assert quoted <= report_cells(text), sorted(quoted - report_cells(text))


def test_the_verdict_differences_are_the_reports(regenerated):
    name, text = regenerated
    for a, b, task, mode, cells in VERDICTS[name]:
        assert f"| {a} | {b} | {task} | {mode} |" in text
        line = next(line for line in text.splitlines() if line.startswith(f"| {a} | {b} | {task} | {mode} |"))
        assert cells in line, line
