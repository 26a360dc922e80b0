"""Do two evaluations of one checkpoint agree? Success per task and mode with Wilson 95% intervals, whether the
intervals overlap, and episode by episode how many trajectories are identical and how many end the same way.

    python -m viz.eval_agreement results/lockstep-agreement/g8/eval.json results/lockstep-agreement/g1/eval.json

Made for lockstep evaluation (issue 58): a group of G episodes through one batched policy call sums in another
order than batch 1, so the trajectories part after a few steps (no digest agrees), while the episodes, their start
poses and the policy are the same. The question is whether the success rates agree, and whether the episodes that
succeed are the same ones. Both reports must be of the same checkpoint (its sha256) on the same episodes.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from maeact.analysis.intervals import wilson
from maeact.analysis.tables import markdown_table

EpisodeKey = tuple[str, bool, int, int]
"""(task, temporal ensemble, seed, episode index): one episode of a protocol."""


def read_report(path: Path) -> dict:
    """An eval.json, or a one-line exit naming the file."""
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise SystemExit(f"{path}: not a readable eval.json ({err}); give `maeact eval`'s eval.json files") from None


def episodes_by_key(report: dict) -> dict[EpisodeKey, dict]:
    return {(e["task"], e["temporal_ensemble"], e["seed"], e["episode"]): e for e in report["episodes"]}


def succeeded(episode: dict) -> bool:
    from maeact.evaluation.rollout import reached_goal

    return reached_goal(episode["task"], episode["max_reward"])


def agreement_rows(a: dict, b: dict) -> list[list[str]]:
    """One row per (task, mode) the two reports share: each one's success and interval, overlap, and the
    episode-level agreement."""
    ea, eb = episodes_by_key(a), episodes_by_key(b)
    shared = sorted(ea.keys() & eb.keys())
    rows = []
    for task, te in sorted({(k[0], k[1]) for k in shared}):
        keys = [k for k in shared if k[:2] == (task, te)]
        wins = [sum(succeeded(e[k]) for k in keys) for e in (ea, eb)]
        (lo_a, hi_a), (lo_b, hi_b) = (wilson(w, len(keys)) for w in wins)
        rows.append([
            task, "TE" if te else "no TE", str(len(keys)),
            f"{wins[0] / len(keys):.2f} [{lo_a:.2f}, {hi_a:.2f}]",
            f"{wins[1] / len(keys):.2f} [{lo_b:.2f}, {hi_b:.2f}]",
            "yes" if lo_a <= hi_b and lo_b <= hi_a else "no",
            str(sum(ea[k]["digest"] == eb[k]["digest"] for k in keys)),
            str(sum(succeeded(ea[k]) == succeeded(eb[k]) for k in keys)),
        ])  # fmt: skip
    return rows


def main(argv: Sequence[str] | None = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("first", type=Path, help="eval.json of the first evaluation")
    parser.add_argument("second", type=Path, help="eval.json of the second, of the same checkpoint")
    args = parser.parse_args(argv)
    a, b = read_report(args.first), read_report(args.second)
    if a.get("checkpoint_sha256") != b.get("checkpoint_sha256"):
        raise SystemExit(f"{args.first} and {args.second} evaluate different checkpoints (sha256 differs); "
                         "compare two evaluations of one checkpoint")  # fmt: skip
    rows = agreement_rows(a, b)
    if not rows:
        raise SystemExit(f"{args.first} and {args.second} share no episode (other tasks or seeds)")
    names = [f"G {r['protocol'].get('group', 1)}" for r in (a, b)]
    header = ["task", "mode", "episodes", f"success, {names[0]}", f"success, {names[1]}", "intervals overlap",
              "identical trajectories", "same outcome"]  # fmt: skip
    text = markdown_table(header, rows)
    print(text)
    return text


if __name__ == "__main__":
    main(sys.argv[1:])
