"""The paper's reference numbers (MAE-ACT, Table 3; its ACT and MAE-ACT U+K+H rows are Table 1), as data.

One dict per row, in the paper's order, keyed like the ``summary`` of our ``eval.json``:
``summary[task]["te" | "no_te"]["success" | "return"] = {"mean", "std"}`` (mean ± std over 15 seeds of 50
episodes each; "return" is the paper's "Reward", the sum of per-step rewards over an episode). ``name`` is our
recipe name of the row (``act_separate`` is the pair ``act_separate_transfer_cube`` + ``act_separate_insertion``).
Transcribed from /work/shared/paper/mae-act.md; the test suite checks a few cells against the text.
"""

from __future__ import annotations

from typing import Any

PAPER_EPISODES = 50
PAPER_SEEDS = 15
TASKS = ("insertion", "transfer_cube")
MODES = ("te", "no_te")


def _row(name: str, label: str, insertion: tuple[float, ...], transfer_cube: tuple[float, ...]) -> dict[str, Any]:
    """Row from the paper's column order: per task (TE success, TE reward, no-TE success, no-TE reward), each ±."""

    def task(cells: tuple[float, ...]) -> dict[str, dict[str, dict[str, float]]]:
        s, ds, r, dr, s2, ds2, r2, dr2 = cells
        return {
            "te": {"success": {"mean": s, "std": ds}, "return": {"mean": r, "std": dr}},
            "no_te": {"success": {"mean": s2, "std": ds2}, "return": {"mean": r2, "std": dr2}},
        }

    summary = {"insertion": task(insertion), "transfer_cube": task(transfer_cube)}
    return {"name": name, "label": label, "summary": summary}


# fmt: off
PAPER_ROWS: list[dict[str, Any]] = [
    #      recipe           paper label             Peg Insertion: TE succ, TE reward, no-TE succ, no-TE reward
    #                                               Transfer Cube: same order
    _row("act_separate", "ACT (Separate)",
         (0.54, 0.11, 387.30, 10.38, 0.54, 0.11, 365.23, 18.46),
         (0.97, 0.03, 652.28, 20.36, 0.92, 0.04, 581.87, 27.23)),
    _row("act_unified", "ACT (Unified)",
         (0.17, 0.11, 379.22, 19.16, 0.25, 0.12, 354.89, 30.48),
         (0.92, 0.05, 602.25, 33.39, 0.79, 0.07, 439.46, 68.34)),
    _row("ae_act_u", "AE-ACT (Unified)",
         (0.45, 0.10, 408.76, 17.01, 0.47, 0.08, 368.15, 30.76),
         (0.91, 0.06, 635.82, 50.79, 0.83, 0.07, 510.90, 44.87)),
    _row("ae_act_uk", "AE-ACT (U+K)",
         (0.41, 0.09, 403.02, 11.46, 0.43, 0.07, 352.21, 18.23),
         (0.92, 0.04, 652.66, 38.14, 0.86, 0.07, 540.41, 64.45)),
    _row("ae_act_uh", "AE-ACT (U+H)",
         (0.51, 0.16, 408.63, 19.73, 0.43, 0.07, 336.20, 20.01),
         (0.99, 0.02, 618.11, 77.28, 0.86, 0.06, 556.59, 37.00)),
    _row("ae_act_ukh", "AE-ACT (U+K+H)",
         (0.65, 0.11, 427.35, 14.65, 0.55, 0.08, 363.48, 18.26),
         (0.99, 0.01, 612.38, 77.97, 0.91, 0.06, 570.01, 30.93)),
    _row("mae_act_u", "MAE-ACT (Unified)",
         (0.46, 0.13, 411.88, 9.16, 0.50, 0.08, 369.85, 18.40),
         (0.89, 0.07, 626.13, 60.70, 0.80, 0.11, 533.12, 59.88)),
    _row("mae_act_uk", "MAE-ACT (U+K)",
         (0.42, 0.15, 398.70, 15.92, 0.46, 0.09, 371.35, 15.71),
         (0.88, 0.06, 618.09, 39.57, 0.80, 0.08, 547.25, 57.78)),
    _row("mae_act_uh", "MAE-ACT (U+H)",
         (0.66, 0.11, 413.88, 19.29, 0.51, 0.10, 365.17, 20.51),
         (0.97, 0.03, 644.47, 51.50, 0.81, 0.08, 526.96, 55.94)),
    _row("mae_act_ukh", "MAE-ACT (U+K+H)",
         (0.67, 0.10, 418.81, 15.87, 0.56, 0.09, 365.53, 12.72),
         (0.98, 0.02, 650.11, 42.65, 0.83, 0.07, 537.15, 44.79)),
]
# fmt: on

TABLE1 = ("act_separate", "act_unified", "mae_act_ukh")
"""The rows of the paper's Table 1 (MAE-ACT (Ours) there is the U+K+H row)."""

PAPER: dict[str, dict[str, Any]] = {row["name"]: row for row in PAPER_ROWS}
