"""`maeact quickstart`: the whole main job on a small default (collect, train, evaluate, record)."""

from __future__ import annotations

from pathlib import Path

QUICKSTART_RECIPE = "mini/mae_act_ukh"


def quickstart(out: Path, *, episodes: int = 4, steps: int = 300, eval_episodes: int = 2, workers: int = 2) -> None:
    """Collect -> train -> evaluate -> record on a small default, printing where everything is."""
    from maeact.config import load_recipe
    from maeact.data.collect import collect
    from maeact.envs import TASKS
    from maeact.evaluation import evaluate, results_table
    from maeact.training import train

    data_root = out / "data"
    print(f"[1/3] collecting {episodes} scripted demonstrations per task into {data_root}")
    for task in TASKS:
        report = collect(
            task, episodes, data_root / f"sim_{task}_scripted", image_size=(120, 160), workers=workers,
            shadows=False,
        )  # fmt: skip
        print(f"  {task}: {report.summary()}")
    print(f"[2/3] training {QUICKSTART_RECIPE} for {steps} steps")
    run_dir = out / "train"
    resume = (run_dir / "last.pt").is_file()  # a second quickstart continues (or finds finished) the first
    recipe = load_recipe(
        QUICKSTART_RECIPE,
        [f"data.root={data_root}", f"out={run_dir}", f"train.steps={steps}", "train.val_every=100",
         "train.ckpt_every=100", f"resume={str(resume).lower()}"],
    )  # fmt: skip
    run = train(recipe)
    print(f"  run folder: {run} (config.yaml, metrics, best.pt, last.pt)")
    print(f"[3/3] evaluating {run / 'best.pt'} ({eval_episodes} episodes per task and mode, 1 recorded)")
    report = evaluate(run / "best.pt", episodes=eval_episodes, seeds=1, workers=workers, record=1, out=out / "eval")
    print(results_table([report]))
    print(f"results: {report['out']}/eval.json")
    print(f"recording: {report['recording']}  (open it with `rerun {report['recording']}`)")
    print("(a 300-step model on 4 demonstrations is a smoke test of the pipeline, not a trained policy)")
