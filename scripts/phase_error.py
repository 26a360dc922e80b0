"""Where in an episode a policy's predictions leave the demonstrations: held-out L1 by episode phase.

    .venv/bin/python scripts/phase_error.py runs/cpu-study-2/<row>/seed2/best_success.pt [...] \
        [--data-root data] [--phases 8] [--out results/cpu-study-2/diagnostics/phase_error.json]

For every checkpoint and every task it was trained on: the run's own VALIDATION episodes (the same seeded split
as its training), each time step's observation through the policy as at inference (no action chunk: z = 0, the
prior), and the L1 between the predicted chunk and the demonstration's next actions (normalised units, padded
steps masked), averaged over the episodes in each phase of the episode (``--phases`` equal spans of its 400
steps) and over the first action of each chunk (what the chunk executor acts on first). Prints a table per task
and writes JSON. A unified policy that fits the held-out demonstrations as well as a separate one everywhere but
in the last phase has a closed-loop problem where the precise work happens, not an overall fitting one.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

import maeact  # noqa: F401  (before tensordict: preloads triton ahead of EGL)
from maeact.checkpoint import load_policy
from maeact.data.dataset import _episode_rows, find_sources
from maeact.processor import object_slots


def phase_errors(ckpt: Path, data_root: Path, phases: int) -> dict[str, dict]:
    policy, recipe, processor = load_policy(ckpt)
    tasks = list(recipe.data.tasks)
    slots = object_slots(tasks)
    chunk = recipe.model.chunk_size
    out = {}
    for task_id, source in enumerate(find_sources(recipe.data, data_root)):
        sums, first_sums, counts = np.zeros(phases), np.zeros(phases), np.zeros(phases)
        for k, path in enumerate(source.val):
            raw = _episode_rows(path, task_id, k, slots, [], None, chunk)
            batch = processor.training_batch(raw)
            inputs = batch.select("observation", "task_id")
            with torch.no_grad():
                pred = policy(inputs)["action_pred"]
            valid = (~batch["action_is_pad"]).float()
            err = ((pred - batch["action"]).abs().mean(-1) * valid).sum(-1) / valid.sum(-1).clamp(min=1)
            first = (pred[:, 0] - batch["action"][:, 0]).abs().mean(-1)
            phase = np.minimum((np.arange(len(err)) * phases) // len(err), phases - 1)
            np.add.at(sums, phase, err.numpy())
            np.add.at(first_sums, phase, first.numpy())
            np.add.at(counts, phase, 1)
        out[source.task] = {
            "val_episodes": len(source.val),
            "chunk_l1_by_phase": (sums / counts).tolist(),
            "first_action_l1_by_phase": (first_sums / counts).tolist(),
            "chunk_l1": float(sums.sum() / counts.sum()),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ckpts", type=Path, nargs="+")
    parser.add_argument("--data-root", type=Path, default=Path("data"))
    parser.add_argument("--phases", type=int, default=8)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    report = {str(c): phase_errors(c, args.data_root, args.phases) for c in args.ckpts}
    for task in dict.fromkeys(t for r in report.values() for t in r):
        print(f"\n{task}: held-out chunk L1 (normalised) by episode phase ({args.phases} equal spans), z = 0")
        print("| checkpoint | all | " + " | ".join(f"p{i + 1}" for i in range(args.phases)) + " |")
        print("| --- | --- |" + " --- |" * args.phases)
        for ckpt, rows in report.items():
            if task in rows:
                r = rows[task]
                cells = " | ".join(f"{v:.3f}" for v in r["chunk_l1_by_phase"])
                print(f"| {ckpt} | {r['chunk_l1']:.3f} | {cells} |")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"phases": args.phases, "checkpoints": report}, indent=2) + "\n")


if __name__ == "__main__":
    main()
