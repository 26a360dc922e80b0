"""Does an episode's trajectory depend on which episodes share its lockstep group, or on its place in it?

    .venv/bin/python -m bench.lockstep_composition [--recipe mini/mae_act_ukh_six] [--group 8] [--steps 60]

Plays one episode (the first of the recipe's first task, each mode) in lockstep groups of G laid out four ways
(first with episodes 1..G-1, last with others, in the middle, alone with throw-away rows) and at batch 1, on an
UNTRAINED checkpoint of the recipe (real network, statistics from the real episodes), and prints its qpos
digests. One distinct digest over the layouts: only the batch shape G changes the floating-point sums. The
evaluation does not rely on it (groups are fixed by index, `maeact.evaluation.plan`); it tells whether it could.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import torch

from bench.eval import untrained_checkpoint
from maeact.evaluation.driver import load_checked
from maeact.evaluation.lockstep import play_group
from maeact.evaluation.plan import EpisodeGroup, plan_jobs
from maeact.evaluation.protocol import EvalProtocol


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--recipe", default="mini/mae_act_ukh_six")
    parser.add_argument("--group", type=int, default=8)
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--data-root", default="data")
    args = parser.parse_args()
    torch.set_num_threads(1)
    g = args.group
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = str(untrained_checkpoint(args.recipe, args.data_root, Path(tmp))[0])
        _, recipe, processor = load_checked(ckpt)
        for te in ("on", "off"):
            protocol = EvalProtocol(episodes=2 * g, seeds=1, temporal_ensemble=te, max_steps=args.steps, group=g)
            protocol = protocol.resolved(recipe)
            jobs = [j for j in plan_jobs(ckpt, protocol, processor) if j.task == protocol.tasks[0]]
            a = jobs[0]
            layouts = {
                "first": [a, *jobs[1:g]],
                "last": [*jobs[g : 2 * g - 1], a],
                "middle": [*jobs[g + 1 : g + 1 + g // 2], a, *jobs[2 : 2 + g - 1 - g // 2]][:g],
                "alone + throw-away rows": [a],
            }
            digests = {}
            for name, members in layouts.items():
                results = play_group(EpisodeGroup(tuple(members), g))
                digests[name] = results[members.index(a)].digest[:12]
            single = play_group(EpisodeGroup((a,), 1))[0].digest[:12]
            distinct = len(set(digests.values()))
            print(f"{args.recipe} {protocol.tasks[0]} TE {te} G {g}, {args.steps} steps: {distinct} distinct "
                  f"digest(s) over the layouts {digests}; batch 1: {single}")  # fmt: skip


if __name__ == "__main__":
    main()
