"""The study scripts: committed results are not trained again, and runs another study made are reused, not copied."""

from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import time
from pathlib import Path

import h5py

from .scripts import load_script

ROOT = Path(__file__).resolve().parents[1]
reuse_script = load_script("scripts/reuse_runs.py")


def _row(tmp_path: Path, recipe: str = "study/act_unified_d256", **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["bash", str(ROOT / "scripts/study_row.sh"), recipe, "0"],
        env={**os.environ, "OUT": str(tmp_path / "results"), "RUNS": str(tmp_path / "runs"), **env},
        capture_output=True,
        text=True,
        timeout=120,
    )


def _commit_results(dest: Path) -> None:
    """What a finished row leaves in git: its eval.json and timing.txt."""
    dest.mkdir(parents=True)
    (dest / "eval.json").write_text("{}")
    (dest / "timing.txt").write_text("train_s 1\n")


def test_a_row_with_committed_results_and_no_run_folder_is_skipped(tmp_path):
    _commit_results(tmp_path / "results/act_unified_d256/seed0")
    proc = _row(tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "done (results in" in proc.stdout and "FORCE=1 reruns it" in proc.stdout
    assert not (tmp_path / "runs").exists()  # nothing was trained


def test_force_reruns_a_row_with_committed_results(tmp_path):
    _commit_results(tmp_path / "results/no_such_row/seed0")
    proc = _row(tmp_path, recipe="study/no_such_row", FORCE="1")  # goes on to train: fails fast on the name
    assert "done (results in" not in proc.stdout
    assert proc.returncode != 0 and "no_such_row" in proc.stderr


def _finished_run(root: Path, row: str, recipe: str, seed: int, *overrides: str) -> Path:
    """A finished run of ``recipe`` as another study committed it: the config.yaml training wrote, eval.json, timing."""
    from maeact.config import load_recipe, to_yaml

    run = root / row / f"seed{seed}"
    run.mkdir(parents=True)
    run_keys = [f"train.seed={seed}", "train.num_threads=1", f"out=runs/{row}/seed{seed}"]
    config = load_recipe(recipe, [*run_keys, *overrides])
    (run / "config.yaml").write_text(to_yaml(config))
    (run / "eval.json").write_text("{}")
    (run / "timing.txt").write_text("train_s 1\n")
    return run


def _reuse(recipe: str, root: Path, into: Path, *more: str) -> subprocess.CompletedProcess:
    """scripts/reuse_runs.py's command line, run in this process (its torch import is paid once, not per call)."""
    args = [recipe, *more, str(root), "--into", str(into)]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = reuse_script.main(args)
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def test_reuse_links_only_runs_of_the_same_configuration(tmp_path):
    other = tmp_path / "cpu-study-2"
    same = [_finished_run(other, "act_separate_insertion_d256", "study/act_separate_insertion_d256", s) for s in (0, 2)]
    _finished_run(other, "act_separate_insertion_d128", "study/act_separate_insertion_d128", 1)  # another capacity
    _finished_run(other, "act_separate_insertion_bf16", "study/act_separate_insertion_d256", 1, "train.amp=true")
    (other / "act_separate_insertion_d256/seed1").mkdir()  # a row that never finished: no results to reuse
    into = tmp_path / "six-tasks"
    proc = _reuse("mini/act_separate_insertion_six", other, into)
    assert proc.returncode == 0, proc.stderr
    links = sorted((into / "act_separate_insertion_six").iterdir())
    assert [p.name for p in links] == ["seed0", "seed2"]
    assert all(p.is_symlink() and not Path(os.readlink(p)).is_absolute() for p in links)  # moves with the repo
    assert [p.resolve() for p in links] == [r.resolve() for r in same]
    assert proc.stdout.count("reused") == 2
    again = _reuse("mini/act_separate_insertion_six", other, into)  # idempotent: nothing new, nothing replaced
    assert again.returncode == 0 and again.stdout == ""
    assert _reuse("mini/act_separate_stack_cube_six", other, into).stdout == ""  # another task: nothing matches
    both = _reuse("mini/act_separate_stack_cube_six", other, tmp_path / "fresh", "mini/act_separate_insertion_six")
    assert both.returncode == 0 and both.stdout.count("reused") == 2  # several recipes, one read of the runs


def test_a_reused_row_is_done_and_force_refuses_to_write_through_the_link(tmp_path):
    other = tmp_path / "other"
    _finished_run(other, "act_separate_insertion_d256", "study/act_separate_insertion_d256", 0)
    assert _reuse("mini/act_separate_insertion_six", other, tmp_path / "results").returncode == 0
    skipped = _row(tmp_path, recipe="mini/act_separate_insertion_six")
    assert skipped.returncode == 0 and "done (results in" in skipped.stdout
    forced = _row(tmp_path, recipe="mini/act_separate_insertion_six", FORCE="1")
    assert forced.returncode == 2 and "links to another study's run" in forced.stderr
    assert sorted(p.name for p in (other / "act_separate_insertion_d256/seed0").iterdir()) == [
        "config.yaml", "eval.json", "timing.txt"
    ]  # fmt: skip


STATES = ("done", "evaluating", "training", "stopped", "queued")


def test_the_plan_says_which_rows_are_done_evaluating_training_stopped_or_queued(tmp_path):
    """`scripts/study_plan.sh status`: results in OUT (eval.json and timing.txt, study_row.sh's test) mean done; an
    episode journal without its eval.json evaluating while `maeact eval` holds the folder's lock (the last.pt
    evaluation after the copy too), stopped otherwise; a run folder whose lock `maeact train` holds training
    (selection rollouts' folders under eval/ included), stopped otherwise (a row that died: the queue moved on);
    else queued."""
    runs, results = tmp_path / "runs", tmp_path / "results"
    _commit_results(results / "act_unified_images/seed0")
    training = runs / "mae_act_ukh_images/seed0"
    (training / "eval/step_2000").mkdir(parents=True)  # selection rollouts done, still training
    (training / ".lock").write_text("1\n")
    (runs / "act_unified_h_d256_long/seed0").mkdir(parents=True)  # no one holds it: stopped
    evaluating = runs / "act_separate_transfer_cube_images/seed0/eval"
    evaluating.mkdir(parents=True)
    (evaluating / "episodes.journal.jsonl").write_text("{}\n")
    _commit_results(results / "act_separate_insertion_images/seed0")  # eval.json copied, last.pt evaluated...
    interrupted = runs / "act_separate_insertion_images/seed0/eval_last"
    interrupted.mkdir(parents=True)
    (interrupted / "episodes.journal.jsonl").write_text("{}\n")  # ...by nobody: interrupted
    copied_only = results / "mae_act_ukh_d256_presence_long/seed2"  # no timing.txt: not finished
    copied_only.mkdir(parents=True)
    (copied_only / "eval.json").write_text("{}")
    holders = [subprocess.Popen(["flock", str(path), "sleep", "60"]) for path in (training / ".lock", evaluating)]
    try:
        for path in (training / ".lock", evaluating):
            while subprocess.run(["flock", "-n", str(path), "true"]).returncode == 0:
                time.sleep(0.05)
        proc = subprocess.run(
            ["bash", str(ROOT / "scripts/study_plan.sh"), "status"],
            env={**os.environ, "OUT": str(results), "RUNS": str(runs)},
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        for holder in holders:
            holder.kill()
            holder.wait()
    assert proc.returncode == 0, proc.stderr
    lines = [line.split() for line in proc.stdout.splitlines()]
    states = {(w[1], w[2]): w[0] for w in lines if len(w) >= 3 and w[0] in STATES}
    assert states[("study/act_unified_images", "0")] == "done"
    assert states[("study/mae_act_ukh_images", "0")] == "training"
    assert states[("study/act_unified_h_d256_long", "0")] == "stopped"
    assert states[("study/act_separate_transfer_cube_images", "0")] == "evaluating"
    assert states[("study/act_separate_insertion_images", "0")] == "stopped"
    assert states[("study/mae_act_ukh_d256_presence_long", "2")] == "queued"
    assert proc.stdout.splitlines()[:1] == ["queue A:"] and "queue B:" in proc.stdout
    assert "resumed from its journal when its queue reaches it" in proc.stdout
    assert f"{runs}: no active runs" in proc.stdout  # then `maeact status --active` of RUNS (none is real)


def test_a_queue_retries_a_failed_row_once_goes_on_and_stops_at_a_stopped_one(tmp_path):
    """`scripts/study_queue.sh`: a row that fails runs once more (a transient failure then costs nothing), is
    reported if it fails again, and the next one runs; a row stopped by a signal (its training got SIGTERM:
    last.pt written) stops the queue instead of starting the next row. The rows here are a stand-in that records
    its call and exits as told (ROW=); "flaky" fails on its first call only."""
    calls = tmp_path / "calls.txt"
    row = tmp_path / "row.sh"
    flaky = f'[ "$(grep -c flaky {calls})" -gt 1 ] || exit 1'  # fails while this is its first call
    row.write_text(f'echo "$1 $2" >> {calls}\ncase $1 in fail) exit 1 ;; stop) exit 143 ;; flaky) {flaky} ;; esac\n')

    def queue(*items: str) -> subprocess.CompletedProcess:
        calls.write_text("")
        return subprocess.run(["bash", str(ROOT / "scripts/study_queue.sh"), *items], capture_output=True, text=True,
                              env={**os.environ, "ROW": str(row)}, timeout=60)  # fmt: skip

    went_on = queue("ok 0", "fail 0", "flaky 0", "ok 1")
    assert went_on.returncode == 0
    assert calls.read_text().splitlines() == ["ok 0", "fail 0", "fail 0", "flaky 0", "flaky 0", "ok 1"]
    assert "FAILED: fail 0 (exit 1, twice); the queue goes on" in went_on.stdout
    assert "FAILED: flaky 0 (exit 1); running it once more" in went_on.stdout
    assert "flaky 0 (exit 1, twice)" not in went_on.stdout
    stopped = queue("ok 0", "stop 0", "ok 1")
    assert stopped.returncode == 143 and calls.read_text().split("\n")[:3] == ["ok 0", "stop 0", ""]
    assert "STOPPED: stop 0 (exit 143, a signal); the queue stops here" in stopped.stdout


def test_a_queue_collects_the_state_only_episodes_a_fresh_machine_lacks(tmp_path):
    """The queue item `collect-state` (before the plan's state rows still to run) writes each study task's
    state-only episodes with no camera; a second call, as the other queue makes, finds them all present."""
    root = tmp_path / "data"

    def queue() -> subprocess.CompletedProcess:
        env = {**os.environ, "ROOT": str(root), "EPISODES": "1"}
        command = ["bash", str(ROOT / "scripts/study_queue.sh"), "collect-state"]
        return subprocess.run(command, capture_output=True, text=True, env=env, timeout=120)

    first = queue()
    assert first.returncode == 0 and "FAILED" not in first.stdout, first.stderr[-2000:]
    for task in ("insertion", "transfer_cube"):
        (episode,) = (root / f"sim_{task}_scripted").glob("episode_*.hdf5")
        with h5py.File(episode) as f:
            assert f["observations/qpos"].shape == (400, 14) and len(f["observations/images"]) == 0  # no camera
    second = queue()
    assert second.returncode == 0
    assert second.stdout.count("(0 written, 1 already present)") == 2


def _plan(logs: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(ROOT / "scripts/study_plan.sh"), *args], env={**os.environ, "LOGS": str(logs)},
                          capture_output=True, text=True, timeout=120)  # fmt: skip


def _running_plan(logs: Path, group_leader: bool = True) -> subprocess.Popen:
    """A process holding the plan lock as a running plan does (its queues inherit it), and, as `start` makes
    it, leading its own process group, recorded for `stop`."""
    logs.mkdir(parents=True, exist_ok=True)
    lock = logs / ".study_plan.lock"
    holder = subprocess.Popen(["flock", str(lock), "sleep", "120"], start_new_session=group_leader)
    for _ in range(100):  # until it holds the lock
        if subprocess.run(["flock", "-n", str(lock), "true"]).returncode != 0:
            break
        time.sleep(0.05)
    if group_leader:
        (logs / ".study_plan.pid").write_text(f"{holder.pid}\n")
    return holder


ALREADY_RUNNING = "the study plan is already running (bash scripts/study_plan.sh status shows it)"


def test_a_second_plan_is_refused_and_stop_ends_the_running_one(tmp_path):
    """`run` or `start` while a plan runs would train every row twice: refused in one line, the logs left in
    place. `stop` sends SIGTERM to the plan's process group (each training writes last.pt and stops); with
    nothing running it says so."""
    logs = tmp_path / "logs"
    holder = _running_plan(logs)
    try:
        (logs / "study_plan_a.log").write_text("the running plan's log\n")
        for command in ("run", "start"):
            proc = _plan(logs, command)
            assert proc.returncode == 2, proc.stderr
            assert proc.stderr.strip().splitlines()[-1] == ALREADY_RUNNING
        assert sorted(p.name for p in logs.glob("study_plan_*")) == ["study_plan_a.log"]  # nothing rotated
        stopped = _plan(logs, "stop")
        assert stopped.returncode == 0, stopped.stderr
        assert f"sent SIGTERM to the study plan (process group {holder.pid})" in stopped.stdout
        assert holder.wait(timeout=30) == -signal.SIGTERM
    finally:
        holder.kill()
    assert _plan(logs, "stop").stdout.strip() == "the study plan is not running"


def test_stop_will_not_signal_a_plan_that_leads_no_process_group(tmp_path):
    """A plan started with a plain `... &` from a script shares its caller's process group: `stop` refuses
    rather than kill the caller, and says how to stop it."""
    logs = tmp_path / "logs"
    holder = _running_plan(logs, group_leader=False)
    try:
        proc = _plan(logs, "stop")
        assert proc.returncode == 2 and "does not lead a process group" in proc.stderr
        assert holder.poll() is None  # still running
    finally:
        holder.kill()
        holder.wait()
