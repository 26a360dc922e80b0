"""Where does the prototype's belief come from: the demonstrations, or the policy's own closed loop?

    .venv/bin/python scripts/prototype_probe.py demos <ckpt> [--batches 20] [--out <file>.json]
    .venv/bin/python scripts/prototype_probe.py beliefs <rollouts.rrd> [--out <file>.json]

``demos``: the prototype's accuracy per task on the validation episodes (eval mode, fixed batches), once with the
CVAE posterior z (as the training-time validation logs it) and once with z = 0 (as at inference). Right on the
demonstrations and wrong in rollouts (the report's ``task_accuracy``) means the closed loop, not the classifier
or the latent, is what misleads it.

``beliefs``: for every episode of a recording (`maeact eval --record K`), the belief (argmax psi) as runs of
control steps ``[task, first, last]`` and psi at step 0: a belief that flips after the first steps and stays
is one the policy's own motion confirms.
"""

from __future__ import annotations

import argparse
import json
from itertools import groupby
from pathlib import Path

import numpy as np
import torch

from maeact.data.atomic import write_json


def demo_accuracy(ckpt: str, batches: int, batch_size: int = 64) -> dict:
    """Per task: the share of validation samples whose argmax psi is their task, posterior z and z = 0."""
    from maeact.checkpoint import load_policy
    from maeact.data.dataset import TaskDatasets
    from maeact.keys import ACTION, ACTION_IS_PAD, TASK_ID, TASK_PROBS

    policy, recipe, _ = load_policy(ckpt, "cpu")
    if not recipe.model.has_prototype:
        raise SystemExit(f"error: {ckpt} has no task prototype; nothing to probe")
    policy.eval()
    model = recipe.model
    data = TaskDatasets.build(recipe.data, chunk_size=model.chunk_size, observation=model.observation, progress=False)
    tasks = list(recipe.data.tasks)
    torch.manual_seed(0)  # the posterior's z sample and the replay buffers' draws: the same batches every run
    hits = {"posterior_z": np.zeros(len(tasks)), "z0": np.zeros(len(tasks))}
    counts = np.zeros(len(tasks))
    generator = torch.Generator().manual_seed(0)
    for i, batch in enumerate(data.batches("val", batch_size, generator=generator)):
        if i >= batches:
            break
        truth = batch[TASK_ID].reshape(-1).numpy()
        with torch.no_grad():
            believed = {
                "posterior_z": policy(batch.clone())[TASK_PROBS].argmax(-1).numpy(),
                "z0": policy(batch.clone().exclude(ACTION, ACTION_IS_PAD))[TASK_PROBS].argmax(-1).numpy(),
            }
        for t in range(len(tasks)):
            own = truth == t
            counts[t] += own.sum()
            for mode, argmax in believed.items():
                hits[mode][t] += (argmax[own] == t).sum()
    return {
        "ckpt": ckpt,
        "samples_per_task": dict(zip(tasks, counts.astype(int).tolist(), strict=True)),
        **{mode: {t: round(float(h[j] / counts[j]), 4) for j, t in enumerate(tasks)} for mode, h in hits.items()},
    }


def belief_runs(recording: str) -> dict:
    """Per recorded episode: psi at step 0 and the belief's runs ``[task, first step, last step]``."""
    from maeact.recording import Recording

    rec = Recording(recording)
    episodes = {}
    for episode in rec.episodes():
        _, probs = rec.task_probs(episode)
        if not probs:
            raise SystemExit(f"error: episode {episode} of {recording} has no task probabilities (no prototype)")
        names = list(probs)
        argmax = np.stack([probs[n] for n in names], axis=1).argmax(axis=1)
        runs = []
        for believed, steps in groupby(range(len(argmax)), key=lambda step: argmax[step]):
            steps = list(steps)
            runs.append([names[believed], steps[0], steps[-1]])
        episodes[str(episode)] = {"step0": {n: round(float(probs[n][0]), 3) for n in names}, "runs": runs}
    return {"recording": recording, "episodes": episodes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    demos = sub.add_parser("demos", help="prototype accuracy on the validation episodes, posterior z vs z = 0")
    demos.add_argument("ckpt")
    demos.add_argument("--batches", type=int, default=20, help="validation batches of 64 per task (default 20)")
    demos.add_argument("--out", type=Path)
    beliefs = sub.add_parser("beliefs", help="the belief's runs over the steps of recorded episodes")
    beliefs.add_argument("recording")
    beliefs.add_argument("--out", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.what == "demos":
        if not Path(args.ckpt).is_file():
            raise SystemExit(f"error: checkpoint {args.ckpt} does not exist")
        result = demo_accuracy(args.ckpt, args.batches)
    else:
        if not Path(args.recording).is_file():
            raise SystemExit(f"error: recording {args.recording} does not exist; make one: `maeact eval --record K`")
        result = belief_runs(args.recording)
    print(json.dumps(result, indent=2))
    if args.out:
        write_json(args.out, result)


if __name__ == "__main__":
    main()
