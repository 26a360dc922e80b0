"""`maeact status`: what a real run's folder says about its training, selection rollouts and evaluations."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from maeact.checkpoint import read_checkpoint
from maeact.config import load_recipe
from maeact.evaluation import SELECTION_SEED_BASE, EpisodeJob, checkpoint_hash, evaluate, run_episode
from maeact.evaluation.journal import EpisodeJournal, exclusive_folder, job_key
from maeact.status import RUN_LOCK, RunStatus, find_runs, format_status, run_status, step_times
from maeact.training import train
from maeact.training.lock import LOCK_NAME, RunFolderLock
from tests.conftest import TINY_MAE_ACT
from tests.scripts import fresh_python

TINY = [*TINY_MAE_ACT, "train.device=cpu", "train.num_threads=1", "train.log_every=1", "train.val_batches=1",
        "train.steps=4", "train.eval_every=2", "train.eval_episodes=1", "train.eval_max_steps=5",
        "train.val_every=2"]  # fmt: skip


@pytest.fixture(scope="module")
def runs(tiny_dataset_root, tmp_path_factory) -> Path:
    """A folder of runs as a study leaves it: one trained row with selection rollouts, last.pt evaluated, and
    best_success.pt's evaluation half-way (two of its three episodes journalled, as a kill leaves it)."""
    root = tmp_path_factory.mktemp("status") / "runs"
    out = root / "row" / "seed0"
    recipe = load_recipe("mini/mae_act_ukh", [*TINY, f"data.root={tiny_dataset_root}", f"out={out}",
                                f"data.cache_dir={root.parent / 'cache'}"])  # fmt: skip
    train(recipe, progress=False)
    evaluate(out / "last.pt", episodes=1, seeds=1, temporal_ensemble="on", max_steps=5, out=out / "eval_last",
             progress=False)  # fmt: skip
    ckpt = str(out / "best_success.pt")
    journal = EpisodeJournal(out / "eval", checkpoint_hash(ckpt))
    journal.open({}, total=3)
    for episode in range(2):
        job = EpisodeJob(ckpt, "insertion", SELECTION_SEED_BASE, episode, False, None, False, 5)
        journal.append(job_key(job), run_episode(job))
    journal.close(remove=False)
    return root


def test_status_reads_training_selection_and_evaluations(runs):
    [folder] = find_runs(runs)
    status = run_status(folder)
    assert (status.name, status.seed, status.step, status.steps, status.trained) == ("mini/mae_act_ukh", 0, 4, 4, True)
    assert status.best_val == pytest.approx(read_checkpoint(folder / "last.pt")["best_val_loss"])
    assert [s for s, _ in status.selection] == [2, 4] and status.selection_episodes == 1
    assert status.s_per_step > 0 and status.active()
    evaluations = {e.folder: e for e in status.evaluations}
    assert sorted(evaluations) == ["eval", "eval_last"]  # eval/step_<n>: the selection rollouts, not evaluations
    half = evaluations["eval"].progress
    assert (half.done, half.total) == (2, 3) and half.eta_s == pytest.approx(half.s_per_episode)
    report = evaluations["eval_last"].report
    text = format_status(status, runs)
    assert text.startswith("row/seed0  (mini/mae_act_ukh, seed 0; not running, updated")  # no process holds it
    assert "done: 4 steps; best val loss" in text
    assert "eval       interrupted at 2 / 3 episodes" in text and "it resumes from its journal" in text
    cube = report["summary"]["transfer_cube"]["te"]["success"]["mean"]
    assert f"last.pt (step 4): transfer_cube {cube:.2f}" in text and "(TE; 1 episodes)" in text
    rollout = json.loads((folder / "eval" / "step_4" / "eval.json").read_text())["summary"]  # the latest one
    tasks = ", ".join(f"{t} {rollout[t]['te']['success']['mean']:.2f}" for t in ("insertion", "transfer_cube"))
    assert f"at step 4 ({tasks}); best" in text


def test_a_study_job_stopped_in_its_evaluation_says_how_far_it_got(runs, tmp_path):
    """`maeact study status` of a trained job whose reported evaluation was stopped: the journal's episodes, not
    the training's last step (which a stopped training shows)."""
    from maeact.study.manifest import Job
    from maeact.study.status import job_line

    [folder] = find_runs(runs)
    job = Job("row", "row", 0, "mini/mae_act_ukh", "mini/mae_act_ukh", (), str(folder), str(tmp_path / "results"),
              "state", 1, "fp32", ("best_success",))  # fmt: skip
    assert (
        job_line(job, {})
        == "stopped    evaluating eval: 2 / 3 episodes (no process works in it: `maeact study run` resumes it)"
    )


def test_status_asks_the_locks_whether_a_process_trains_or_evaluates(runs):
    """The locks `maeact train` and `maeact eval` hold (taken here as they take them) tell a live run from a dead
    one at once; a run's files only age."""
    [folder] = find_runs(runs)
    assert RUN_LOCK == LOCK_NAME  # status names it without importing the training package (torch)
    assert run_status(folder).live is False
    with exclusive_folder(folder / "eval"):  # what a running `maeact eval --out <run>/eval` holds
        status = run_status(folder)
        assert status.live and not status.training
        text = format_status(status, runs)
        assert "; evaluating, updated" in text and "eval       running: 2 / 3 episodes" in text
    lock = RunFolderLock(folder).acquire()  # what a running `maeact train` holds
    try:
        status = run_status(folder)
        assert status.training and status.live
        assert "; training, updated" in format_status(status, runs)
    finally:
        lock.release()
    assert run_status(folder).training is False


def test_status_survives_torn_metrics_and_names_a_broken_report(runs, tmp_path):
    """A kill can tear a CSV's last line; an eval.json edited by hand is named, not hidden."""
    copy = tmp_path / "runs" / "row"
    shutil.copytree(runs / "row" / "seed0", copy, ignore=shutil.ignore_patterns("*.pt"))
    with open(copy / "metrics" / "scalars" / "train" / "total_loss.csv", "a") as f:
        f.write("5,0.1\n6")  # one more logged step, then a line torn before its value
    (copy / "eval_last" / "eval.json").write_text('{"summary": ')
    (copy / RUN_LOCK).unlink()  # as a run from before the lock: only its files' age is known
    status = run_status(copy)
    assert status.step == 5 and {e.folder for e in status.evaluations} == {"eval", "eval_last"}
    assert status.training is None and status.live is None
    text = format_status(status, tmp_path / "runs")
    assert "eval_last  eval.json is not valid JSON" in text and "; active, updated" in text
    broken = tmp_path / "runs" / "broken"
    shutil.copytree(copy, broken)
    (broken / "config.yaml").write_text("train: [unclosed")
    with pytest.raises(ValueError, match=r"config\.yaml is not a readable recipe"):
        run_status(broken)
    done = subprocess.run([sys.executable, "-m", "maeact.cli", "status", str(tmp_path / "runs")], capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2 and done.stdout.startswith("row  (mini/mae_act_ukh")  # the readable run is shown
    assert done.stderr.startswith(f"{broken}: {broken / 'config.yaml'} is not a readable recipe")
    assert done.stderr.splitlines()[-1].startswith("error: 1 run folder(s) could not be read")  # a script knows


def test_time_per_step_ignores_rollouts_and_relaunches_and_prices_the_rollouts():
    """Logs every 50 steps at 1 s a step; a 300 s selection rollout after step 500, a 40 s relaunch before 850."""
    clock, wall = [], 0.0
    for step in range(50, 1001, 50):
        wall += 50 + (300 if step == 550 else 0) + (40 if step == 850 else 0)
        clock.append((step, wall))
    rate, rollout = step_times(clock, [500, 1000])  # the rollout at the last log step is not in a span yet
    assert rate == pytest.approx(1.0) and rollout == pytest.approx(300.0)
    assert step_times(clock, [])[1] is None
    halfway = RunStatus(Path("r"), "r", 0, steps=2000, step=600, s_per_step=1.0, best_val=None, eval_every=500,
                        selection_s=300.0)  # fmt: skip
    assert halfway.train_left_s == pytest.approx(1400 + 3 * 300)  # rollouts at 1000, 1500, 2000
    assert step_times([], []) == (None, None)


def test_status_command_needs_no_torch_and_names_a_missing_folder(runs):
    """`maeact status` beside a running training: no torch import (~1 s), one-line errors, --active filters."""
    done = fresh_python(
        "import sys",
        "from maeact.cli import main",
        f"assert main(['status', {str(runs)!r}]) == 0",
        f"assert main(['status', {str(runs / 'missing')!r}]) == 2",
        "assert 'torch' not in sys.modules, 'status imported torch'",
    )
    assert done.stdout.startswith("row/seed0  (mini/mae_act_ukh") and "eval_last" in done.stdout
    assert done.stderr.strip().splitlines() == [
        f"error: {runs / 'missing'} does not exist; give the folder `maeact train` wrote runs to (out=...)"
    ]
    hour_ago = time.time() - 3600
    for path in runs.rglob("*"):
        os.utime(path, (hour_ago, hour_ago))
    quiet = subprocess.run([sys.executable, "-m", "maeact.cli", "status", "--active", str(runs)], capture_output=True,
                           text=True, timeout=120)  # fmt: skip
    assert (
        quiet.returncode == 0
        and quiet.stdout.strip() == f"{runs}: no active runs (a run folder holds config.yaml and last.pt)"
    )
    assert "not running, updated 1 h 00 min ago" in format_status(run_status(runs / "row" / "seed0"), runs)


def test_a_run_that_has_written_only_its_config_is_as_old_as_its_config(tmp_path):
    """A training's first seconds (the cache, the first steps before any metric is flushed): its age is its
    config.yaml's, not the epoch's (it read "updated 499482 h ago")."""
    run = tmp_path / "seed0"
    run.mkdir()
    (run / "config.yaml").write_text("name: study/act_unified_images\ntrain: {seed: 0, steps: 12000}\n")
    now = (run / "config.yaml").stat().st_mtime + 5
    text = format_status(run_status(run), tmp_path, now=now)
    assert "(study/act_unified_images, seed 0; active, updated 5 s ago)" in text
