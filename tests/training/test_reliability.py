"""The standing reliability suite (issue 12): kill -9 and resume, interrupted collection, and every bad input.

Each kill case runs the real command line in a process of its own, as a user would (forked from the preloaded
fork server, ``tests/launch.py``; the torchrun and SIGINT-at-start cases start real interpreters): a kill lands at
a random point or,
with the ``MAEACT_TEST_SLOW_WRITE_S`` hook slowing the atomic writes of one file, inside its write. The bad inputs
run through the CLI's entry point in one process (one torch import, not one per case) and must each return
status 2 with a single ``error:`` line, never a traceback. The suite prints what it measured (``-s``).
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from maeact.checkpoint import read_checkpoint, save_checkpoint
from maeact.config import load_recipe
from maeact.data.dataset import TaskDatasets
from maeact.evaluation import evaluate
from maeact.evaluation.journal import exclusive_folder
from maeact.evaluation.progress import journal_progress
from maeact.evaluation.report import checkpoint_hash
from maeact.modules import build_policy
from maeact.training.hooks import RunState, truncate_scalars
from maeact.training.lock import RunFolderLock
from maeact.training.preempt import TrainingStopped, stop_on_signals
from tests.conftest import TINY_MAE_ACT
from tests.launch import CliProcess, free_port, kill_when, run_cli

MAEACT = [sys.executable, "-m", "maeact.cli"]
CKPT_EVERY = 4
TRAIN = [*TINY_MAE_ACT, "train.device=cpu", "train.num_threads=1", "train.log_every=1", "train.val_batches=1",
         "train.lr=1e-3", "train.steps=24", f"train.ckpt_every={CKPT_EVERY}", "train.val_every=4"]  # fmt: skip


def _env(slow_write_s: float = 0.0, slow: str = "last.pt") -> dict[str, str]:
    """The subprocesses' environment; ``slow_write_s``: the atomic writes of files named like ``slow`` wait that
    long before their rename (the window a kill lands in)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    if slow_write_s:
        env |= {"MAEACT_TEST_SLOW_WRITE_S": str(slow_write_s), "MAEACT_TEST_SLOW_WRITE_GLOB": slow}
    return env


def _train_args(root: Path, cache: Path, out: Path, *extra: str) -> list[str]:
    """``maeact train`` of the tiny MAE-ACT run into ``out`` (the command line after ``maeact``)."""
    return [
        "train",
        "recipe=mini/mae_act_ukh",
        *TRAIN,
        f"data.root={root}",
        f"data.cache_dir={cache}",
        f"out={out}",
        *extra,
    ]


@contextlib.contextmanager
def _sigterm_self_when(ready, timeout: float = 120.0):
    """SIGTERM this process from a watcher thread once ``ready()`` holds (or ``timeout`` passed) inside the block.
    The watcher never outlives the block, and a SIGTERM that lands outside the code under test (the training
    returned or raised first) is caught here, so a failure cannot kill the next test in this xdist worker."""
    done, stray = threading.Event(), []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: stray.append(signum))

    def watch() -> None:
        deadline = time.monotonic() + timeout
        while not done.is_set() and not ready() and time.monotonic() < deadline:
            time.sleep(0.01)
        if not done.is_set():
            os.kill(os.getpid(), signal.SIGTERM)  # delivered to the main thread, where a training records it

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        yield
    finally:
        done.set()
        watcher.join()
        signal.signal(signal.SIGTERM, previous)


TIMING = ("samples_per_s.csv", "data_wait_share.csv", "wall_s.csv")


def _csv_rows(out: Path) -> dict[str, list[str]]:
    """Every metrics row; wall-clock metrics by step only (their values are timings)."""
    folder = out / "metrics" / "scalars"
    rows = {}
    for p in sorted(folder.rglob("*.csv")):
        lines = p.read_text().splitlines()
        rows[str(p.relative_to(folder))] = [ln.split(",")[0] for ln in lines] if p.name in TIMING else lines
    return rows


def _logged_step(out: Path) -> int:
    """The last training step a run wrote to its metrics (logged every step), 0 before the first."""
    csv = out / "metrics" / "scalars" / "train" / "loss_recon.csv"
    lines = csv.read_text().splitlines() if csv.is_file() else []
    steps = [int(float(ln.split(",")[0])) for ln in lines if ln and ln[0].isdigit()]
    return max(steps, default=0)


def _train_here(root: Path, cache: Path, out: Path, *extra: str) -> Path:
    """What ``_train_args`` runs, trained in this process (a reference or a fixture needs no interpreter of its own:
    the same seed trains the same run in any process, at any thread count)."""
    from maeact.training import train

    train(load_recipe("mini/mae_act_ukh", [*TRAIN, f"data.root={root}", f"data.cache_dir={cache}", f"out={out}",
                                           *extra]), progress=False)  # fmt: skip
    return out


def test_training_killed_anywhere_resumes_to_identical_parameters(tiny_dataset_root, tmp_path):
    cache = tmp_path / "cache"
    whole = _train_here(tiny_dataset_root, cache, tmp_path / "whole")  # the reference; every launch below is the CLI
    split = tmp_path / "split"
    cmd = _train_args(tiny_dataset_root, cache, split, "resume=true")  # every launch after the first
    lost: list[int] = []

    def kill_and_count(ready, slow_write_s: float, launch: list[str] = cmd) -> None:
        """Kill at ``ready``; record the steps the kill cost (logged steps beyond the surviving last.pt)."""
        kill_when(launch, ready, env=_env(slow_write_s=slow_write_s))
        saved = read_checkpoint(split / "last.pt")["step"] if (split / "last.pt").exists() else 0
        lost.append(_logged_step(split) - saved)

    # 1: inside the very first checkpoint write (no last.pt yet): the next start must begin anew, cleanly
    kill_and_count(lambda: any(split.glob(".last.pt.*.tmp")), 1.0, _train_args(tiny_dataset_root, cache, split))
    assert not (split / "last.pt").exists() and any(split.glob(".*.tmp"))
    # 2 and 3: at a random point after a resume point exists, and inside a later checkpoint write
    rng = random.Random(0)
    delay = rng.uniform(0.0, 2.0)
    marks: list[float] = []

    def random_point() -> bool:  # ... and before step 16, so that kill 3 has a checkpoint write left to land in
        if (split / "last.pt").exists() and not marks:
            marks.append(time.monotonic())
        return bool(marks) and (time.monotonic() - marks[0] > delay or _logged_step(split) >= 16)

    kill_and_count(random_point, 0.2)
    step_at_kill = read_checkpoint(split / "last.pt")["step"]
    kill_and_count(lambda: any(split.glob(".last.pt.*.tmp")), 1.0)
    # 4: SIGTERM (a scheduler's preemption, a session's end) between two periodic checkpoints: the run finishes
    # its step, writes last.pt there and stops with the shell's status for it; nothing is lost
    resumed_at = read_checkpoint(split / "last.pt")["step"]
    truncate_scalars(split / "metrics", resumed_at)  # as the resume will: a row past it is then the new run's
    proc = CliProcess(cmd, _env())
    deadline = time.monotonic() + 120
    while _logged_step(split) <= resumed_at or _logged_step(split) % CKPT_EVERY != 1:  # it stops at this step or
        # the next: neither is a periodic checkpoint's
        assert proc.poll() is None and time.monotonic() < deadline, "the run ended before the signal"
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    stderr = proc.communicate(timeout=120)[1]
    stopped = read_checkpoint(split / "last.pt")["step"]
    assert proc.returncode == 128 + signal.SIGTERM, stderr[-2000:]
    assert stderr.strip().splitlines()[-1] == (f"stopped by SIGTERM at step {stopped}/24; {split / 'last.pt'} "
                                               "holds that step: rerun the same command with resume=true to "
                                               "continue")  # fmt: skip
    assert stopped % CKPT_EVERY in (1, 2) and stopped == _logged_step(split)  # between periodic saves, none lost
    lost.append(0)
    done = run_cli(cmd, _env())
    assert done.returncode == 0, done.stderr[-2000:]
    print(f"\nkills survived: 3 (first inside the first checkpoint write; then {delay:.2f} s after a resume point "
          f"existed or at step 16, last.pt at step {step_at_kill}; then inside a later write), then a SIGTERM at "
          f"step {stopped} (last.pt written there); steps lost per stop: "
          f"{', '.join(map(str, lost))} (checkpoint every {CKPT_EVERY})")  # fmt: skip
    assert all(0 <= n <= CKPT_EVERY for n in lost), lost

    a, b = read_checkpoint(whole / "last.pt"), read_checkpoint(split / "last.pt")
    assert a["step"] == b["step"] == 24
    for key in a["model"]:
        assert torch.equal(a["model"][key], b["model"][key]), key
    for sa, sb in zip(a["optimizer"]["state"].values(), b["optimizer"]["state"].values(), strict=True):
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert a["rng"][0]["torch"].equal(b["rng"][0]["torch"])
    assert _csv_rows(whole) == _csv_rows(split)  # no duplicated or missing step rows
    assert not list(split.glob(".*.tmp"))
    print("parameters, optimiser state, RNG state and every metrics row identical to the uninterrupted run")


ROLLOUTS = ["train.steps=8", "train.eval_every=4", "train.eval_episodes=2", "train.eval_max_steps=20"]
"""Selection rollouts at steps 4 and 8 (the last), 2 episodes per task: four episodes to cut one short in."""


def test_a_sigterm_during_a_selection_rollout_stops_at_once_and_the_resume_redoes_it(tiny_dataset_root, tmp_path,
                                                                                       caplog, capsys):  # fmt: skip
    """A stop signal does not wait for a selection rollout (an image row's takes minutes; a scheduler's grace
    period is ~30 s): the run stops after the episode under way with last.pt at that step, the rollout
    pending; the resumed run redoes it first. Cut at a middle rollout and at the last step's, the run ends as
    an uninterrupted one: same parameters, every metrics row (the selection curve included), same rollouts and
    the same best_success.pt. (In this process, the signal sent by a watcher thread: the CLI's exit status for
    a stop is the kill-anywhere test's.)"""
    from maeact.training import train

    data = [f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'cache'}"]

    def recipe(out: Path, *extra: str):
        return load_recipe("mini/mae_act_ukh", [*TRAIN, *ROLLOUTS, *data, f"out={out}", *extra])

    whole = train(recipe(tmp_path / "whole"), progress=False)
    split = tmp_path / "split"

    def episodes_done(step: int) -> int:
        journal = split / "eval" / f"step_{step}" / "episodes.journal.jsonl"
        return sum(map(_is_json, journal.read_text().splitlines()[1:])) if journal.is_file() else 0

    caplog.set_level("INFO", logger="maeact")
    cut_at = {}  # step -> episodes its cut rollout had finished
    for step in (4, 8):  # a middle rollout, then the last step's
        with _sigterm_self_when(lambda step=step: episodes_done(step) >= 1), pytest.raises(TrainingStopped) as stopped:
            train(recipe(split, *(["resume=true"] if split.exists() else [])), progress=False)
        assert stopped.value.step == step and stopped.value.exit_code == 128 + signal.SIGTERM
        assert f"step {step}: selection rollout cut short by a stop signal after" in caplog.text
        assert episodes_done(step) < 4 and not (split / "eval" / f"step_{step}" / "eval.json").exists()
        last = read_checkpoint(split / "last.pt")
        assert last["step"] == step and last["extra"]["pending_rollout"] == step
        # the snapshot the cut rollout evaluated is kept, so the redo's evaluation is the same one (its journal
        # names that file's hash) and goes on from the finished episodes instead of starting over
        kept = split / f".pending_rollout_step{step}.pt"
        journal = split / "eval" / f"step_{step}" / "episodes.journal.jsonl"
        assert json.loads(journal.read_text().splitlines()[0])["checkpoint_sha256"] == checkpoint_hash(kept)
        cut_at[step] = episodes_done(step)
    train(recipe(split, "resume=true"), progress=False)
    assert "step 8: redoing the selection rollout a stop signal cut short" in caplog.text
    redone = capsys.readouterr().out  # step 4's redo ran in the second launch, step 8's in the third
    assert all(
        f"resuming: {n} episodes of this evaluation were done before (journal)" in redone for n in cut_at.values()
    )
    assert read_checkpoint(split / "last.pt")["extra"]["pending_rollout"] is None  # a rerun does not redo it
    assert not list(split.glob(".pending_rollout_step*.pt"))  # each redo done, its snapshot gone

    a, b = read_checkpoint(whole / "last.pt"), read_checkpoint(split / "last.pt")
    assert a["step"] == b["step"] == 8
    assert all(torch.equal(a["model"][k], b["model"][k]) for k in a["model"])
    assert _csv_rows(whole) == _csv_rows(split)  # the curve at steps 4 and 8, nothing twice, nothing missing
    for step in (4, 8):
        ra, rb = (json.loads((run / "eval" / f"step_{step}" / "eval.json").read_text()) for run in (whole, split))
        assert ra["episodes"] == rb["episodes"] and ra["summary"] == rb["summary"]
    sa, sb = read_checkpoint(whole / "best_success.pt"), read_checkpoint(split / "best_success.pt")
    assert sa["step"] == sb["step"] and all(torch.equal(sa["model"][k], sb["model"][k]) for k in sa["model"])


def test_interrupted_collection_resumes_to_identical_files(tmp_path):
    # Without cameras (a state-only dataset): the kill and the atomic write are the same, an episode takes ~2 s
    # instead of ~12; byte-identical image episodes are test_collect.py's shard test.
    args = ["collect", "--task", "transfer_cube", "--episodes", "3", "--cameras", ""]
    whole, split = tmp_path / "whole", tmp_path / "split"
    assert run_cli([*args, "--out", str(whole)], _env()).returncode == 0
    cmd = [*args, "--out", str(split)]
    kill_when(cmd, lambda: any(split.glob(".episode_1.hdf5.*.tmp")), env=_env(slow_write_s=1.0, slow="episode_*.hdf5"))
    assert (split / "episode_0.hdf5").is_file() and not (split / "episode_1.hdf5").exists()
    assert run_cli(cmd, _env()).returncode == 0
    names = sorted(p.name for p in whole.glob("episode_*.hdf5"))
    assert names == sorted(p.name for p in split.glob("episode_*.hdf5")) and len(names) == 3
    for name in names:
        assert (whole / name).read_bytes() == (split / name).read_bytes(), name
    assert not list(split.glob(".*.tmp"))
    print("\ncollection killed inside an episode write, resumed: 3 episode files byte-identical")


def test_a_second_training_into_a_running_folder_is_refused(tiny_dataset_root, tmp_path, capsys):
    """A study queue started twice, or a resume typed while the run still trains: the second launch gets one line
    naming the holder and touches nothing; once the holder lets go, the folder trains."""
    from maeact.cli import main as cli

    out = tmp_path / "run"
    args = ["train", "recipe=mini/mae_act_ukh", *TRAIN, "train.steps=2", f"data.root={tiny_dataset_root}",
            f"data.cache_dir={tmp_path / 'cache'}", f"out={out}", "resume=true"]  # fmt: skip
    holder = RunFolderLock(out).acquire()  # what a running training holds (another process in practice)
    try:
        assert cli(args) == 2
    finally:
        holder.release()
    assert capsys.readouterr().err.strip() == (
        f"error: run folder {out} is being trained by another process (pid {os.getpid()}); wait for it, stop it "
        f"(kill -TERM {os.getpid()} writes last.pt and stops it), or train into another out= folder"
    )
    assert sorted(p.name for p in out.iterdir()) == [".lock"]  # nothing else touched
    assert cli(args) == 0 and read_checkpoint(out / "last.pt")["step"] == 2
    RunFolderLock(out).acquire().release()  # the finished run let go of it


@pytest.fixture
def sigint_as_inherited():
    """Set SIGINT's handler as a process would inherit it (``set(h)``), restoring this process's afterwards: a
    suite started with SIGINT ignored (``nohup make test``, ``make test &`` from a script) tests the same."""
    before = signal.getsignal(signal.SIGINT)
    yield lambda handler: signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGINT, before)


def test_a_first_signal_is_recorded_and_a_second_acts_at_once(sigint_as_inherited):
    """Ctrl-C inside training: the first is recorded for the step boundary, the second interrupts as before."""
    sigint_as_inherited(signal.default_int_handler)  # a foreground shell's: Ctrl-C raises KeyboardInterrupt
    state = RunState()
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with pytest.raises(KeyboardInterrupt), stop_on_signals(state):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.1)  # Python runs the handler between bytecodes: nothing raised, only recorded
        assert state.stop_signal == signal.SIGINT
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)
    assert {s: signal.getsignal(s) for s in before} == before  # the block leaves the handlers as it found them
    stopped = TrainingStopped(signal.SIGINT, 7, 24, Path("runs/x"))
    assert stopped.exit_code == 130 and str(stopped).startswith("stopped by SIGINT at step 7/24; runs/x/last.pt")


def test_an_inherited_sigint_ignore_is_kept_and_sigterm_still_stops(sigint_as_inherited):
    """A process started with SIGINT ignored (`nohup`, `cmd &` from a script) was asked not to stop on it: the
    block leaves it ignored, and SIGTERM is still recorded for the step boundary."""
    sigint_as_inherited(signal.SIG_IGN)
    state = RunState()
    with stop_on_signals(state):
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.1)
        assert state.stop_signal is None
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.1)
        assert state.stop_signal == signal.SIGTERM
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def test_a_training_started_with_sigint_ignored_ignores_it_and_stops_on_sigterm(tiny_dataset_root, tmp_path):
    """The real command, started as `cmd &` from a script starts it (SIGINT ignored): a SIGINT changes nothing,
    the run trains on; a SIGTERM then stops it at a step boundary with last.pt there, status 143."""
    out = tmp_path / "run"
    forever = ["train.steps=100000", "train.val_every=100000", "train.ckpt_every=100000"]
    cmd = [*MAEACT, *_train_args(tiny_dataset_root, tmp_path / "cache", out, *forever)]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))  # fmt: skip

    def wait_for_step(step: int) -> None:
        deadline = time.monotonic() + 120
        while _logged_step(out) < step:
            assert proc.poll() is None, f"the run ended before step {step}: {proc.stderr.read()[-2000:]}"
            assert time.monotonic() < deadline, f"step {step} never logged"
            time.sleep(0.02)

    try:
        wait_for_step(1)
        proc.send_signal(signal.SIGINT)
        wait_for_step(_logged_step(out) + 20)  # it trains on
        proc.send_signal(signal.SIGTERM)
        stderr = proc.communicate(timeout=120)[1]
    finally:
        proc.kill()
        proc.wait()
    stopped = read_checkpoint(out / "last.pt")["step"]
    assert proc.returncode == 128 + signal.SIGTERM, stderr[-2000:]
    assert stderr.strip().splitlines()[-1].startswith(f"stopped by SIGTERM at step {stopped}/100000")
    assert "SIGINT" not in stderr and stopped == _logged_step(out)


def test_a_ctrl_c_inside_the_policy_forward_stays_an_interrupt(tiny_dataset_root, tmp_path, sigint_as_inherited):
    """A second Ctrl-C acts at once: a KeyboardInterrupt wherever it lands. Inside the loss's parameter swap
    (``TensorDict.to_module``, most of a step's time) tensordict turned it into "RuntimeError: Converting a
    tensordict to boolean value is not permitted", which the CLI reported as an error (status 2). The signal here
    is a real SIGINT, sent from inside the policy's forward; afterwards the loss works on as before."""
    from maeact.losses import build_loss

    sigint_as_inherited(signal.default_int_handler)
    recipe = load_recipe("mini/mae_act_ukh", [*TRAIN, f"data.root={tiny_dataset_root}",
                                              f"data.cache_dir={tmp_path / 'cache'}"])  # fmt: skip
    ds = TaskDatasets.build(recipe.data, chunk_size=recipe.model.chunk_size, observation="state", progress=False)
    torch.manual_seed(0)
    loss = build_loss(recipe.loss, build_policy(recipe.model), num_tasks=2)
    batch = next(ds.batches("train", 2, generator=torch.Generator().manual_seed(0)))
    torch.manual_seed(1)  # the CVAE's noise and dropout
    expected = loss(batch)["total_loss"]

    def ctrl_c(module, args):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)  # the handler runs at the next bytecode, here

    hook = next(loss.actor_network.modules()).register_forward_pre_hook(ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        loss(batch)
    hook.remove()
    torch.manual_seed(1)
    assert torch.equal(loss(batch)["total_loss"], expected)  # the parameters were swapped back


def test_the_cli_reads_a_ctrl_c_a_library_rewrapped_as_an_interruption(sigint_as_inherited):
    """The CLI's safety net for other places tensordict's ``to_module`` context is used: the RuntimeError its exit
    raises while a real Ctrl-C propagates still carries the KeyboardInterrupt, which the CLI reports with 130."""
    from tensordict import TensorDict

    from maeact.cli.errors import interruption

    sigint_as_inherited(signal.default_int_handler)
    module = torch.nn.Linear(2, 2)
    params = TensorDict.from_module(module)
    with pytest.raises((RuntimeError, KeyboardInterrupt)) as raised, params.to_module(module):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)
    assert isinstance(interruption(raised.value), KeyboardInterrupt)
    assert interruption(RuntimeError("a real error")) is None


def test_a_resumed_run_logs_the_uninterrupted_runs_losses(tiny_dataset_root, tmp_path, monkeypatch):
    """A log row is the mean over the steps since the previous one. A run stopped between two logs (a kill after
    a checkpoint, a SIGTERM at any step) and resumed must log the same mean at its next row as had it not
    stopped: the steps before the stop are in it too. Logged every 3 steps, stopped after the checkpoint at
    step 4 (as a kill there would), the resumed run's every metrics row is the uninterrupted run's."""
    from maeact.training import train
    from maeact.training.hooks import SaveCheckpoints

    class Killed(Exception):
        pass

    data = [f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'cache'}"]

    def recipe(out: Path, *extra: str):
        return load_recipe("mini/mae_act_ukh", [*TRAIN, *data, "train.steps=8", "train.log_every=3",
                                                "train.ckpt_every=2", f"out={out}", *extra])  # fmt: skip

    whole = train(recipe(tmp_path / "whole"), progress=False)
    original = SaveCheckpoints.__call__

    def save_then_die(self):
        original(self)
        if self.state.step == 4:
            raise Killed

    monkeypatch.setattr(SaveCheckpoints, "__call__", save_then_die)
    split = tmp_path / "split"
    with pytest.raises(Killed):
        train(recipe(split), progress=False)
    monkeypatch.setattr(SaveCheckpoints, "__call__", original)
    train(recipe(split, "resume=true"), progress=False)
    assert (split / "metrics" / "scalars" / "train" / "total_loss.csv").read_text().count("\n") == 3  # 3, 6, 8
    assert _csv_rows(whole) == _csv_rows(split)


def test_a_collection_that_failed_before_its_first_episode_takes_new_settings(tmp_path):
    """A collection that stops after writing meta.json and before its first episode (here: too few successful
    attempts) leaves a folder without an episode: the corrected rerun, with other settings, collects there."""
    from maeact.data.collect import CollectError, collect

    out = tmp_path / "sim_transfer_cube_scripted"
    with pytest.raises(CollectError, match="scripted transfer_cube episodes succeeded"):
        collect("transfer_cube", 2, out, cameras=(), max_attempts=1, progress=False)
    assert (out / "meta.json").is_file() and not list(out.glob("episode_*.hdf5"))
    report = collect("transfer_cube", 1, out, cameras=(), seed=3, progress=False)
    assert report.written == 1 and report.kept[0].seed >= 3
    assert json.loads((out / "meta.json").read_text())["settings"]["seed"] == 3


def test_train_help_gives_the_usage_and_every_recipe_key(capsys):
    """`maeact train -h` (and --help): the usage, then each recipe key with its default and what it does."""
    from maeact.cli import main as cli

    for flag in ("-h", "--help"):
        assert cli(["train", flag]) == 0
        out = capsys.readouterr().out
        assert out.startswith("usage: maeact train recipe=<name or path> [key=value ...]")
        assert "train.lr = 1e-05" in out and "AdamW learning rate of everything but the backbone" in out
        for key in ("data.tasks", "model.hidden_dim", "loss.kl_weight", "train.num_threads", "resume"):
            assert f"\n  {key} = " in out, key


def test_evaluation_killed_half_way_resumes_to_the_same_report(tiny_dataset_root, tmp_path):
    """`maeact eval` killed after some episodes reruns only the rest (its journal), and reports what an
    uninterrupted run reports; a journal of another checkpoint is not trusted. The killed and the resumed runs
    are the command line; the references are its `evaluate` call in this process (the same protocol)."""
    ckpt = _untrained_mae_act(tiny_dataset_root, tmp_path / "run")
    args = ["eval", "--ckpt", str(ckpt), "--episodes", "6", "--seeds", "1", "--max-steps", "40"]
    protocol = {"episodes": 6, "seeds": 1, "max_steps": 40, "progress": False}
    whole, split = tmp_path / "whole", tmp_path / "split"
    evaluate(ckpt, out=whole, **protocol)
    a = json.loads((whole / "eval.json").read_text())
    journal = split / "episodes.journal.jsonl"

    def journalled() -> int:
        """Complete episode lines (a kill may tear the last one)."""
        if not journal.is_file():
            return 0
        return sum(map(_is_json, journal.read_text().splitlines()[1:]))

    kill_when([*args, "--out", str(split)], lambda: journalled() >= 3, env=_env())
    kept = journalled()
    assert not (split / "eval.json").exists() and kept >= 3
    progress = journal_progress(split)  # what `maeact status` shows of the killed evaluation
    total = len(a["episodes"])
    assert (progress.done, progress.total) == (kept, total) and progress.s_per_episode > 0
    assert progress.eta_s == pytest.approx((total - kept) * progress.s_per_episode)
    lines = journal.read_text().splitlines()
    with open(journal, "a") as f:
        f.write('{"job": "torn by the kill')  # what a kill inside a write leaves: dropped, that episode reruns
    done = run_cli([*args, "--out", str(split)], _env())
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"resuming: {kept} episodes" in done.stdout + done.stderr
    b = json.loads((split / "eval.json").read_text())
    assert b["resumed_episodes"] == kept and "resumed_episodes" not in a
    assert a["episodes"] == b["episodes"] and a["summary"] == b["summary"] and a["confusion"] == b["confusion"]
    assert not journal.exists()  # removed once eval.json is written
    # The same journal under another checkpoint's hash, its episodes made failures: ignored, not merged.
    other = tmp_path / "other"
    other.mkdir()
    forged = [json.loads(line) for line in lines[1:]]
    for entry in forged:
        entry["result"]["max_reward"] = 0
    (other / "episodes.journal.jsonl").write_text(
        "\n".join(json.dumps(e) for e in [{"checkpoint_sha256": "0" * 64}, *forged]) + "\n"
    )
    evaluate(ckpt, out=other, **protocol)
    again = json.loads((other / "eval.json").read_text())
    assert "resumed_episodes" not in again and again["episodes"] == a["episodes"]
    print(f"\nevaluation killed after {kept} of {len(a['episodes'])} episodes, resumed: same episodes and summary")


def test_a_second_evaluation_into_a_busy_folder_is_refused(tiny_dataset_root, tmp_path, capsys):
    """Two evaluations into one --out would replace each other's journal: the second gets one line, and the
    folder is free again once the first is done."""
    ckpt = _untrained_mae_act(tiny_dataset_root, tmp_path / "run")
    out = tmp_path / "eval"
    args = ["eval", "--ckpt", str(ckpt), "--episodes", "1", "--seeds", "1", "--max-steps", "5", "--out", str(out)]
    from maeact.cli import main as cli

    with exclusive_folder(out):  # what a running evaluation holds
        assert cli(args) == 2
    expected = f"error: another evaluation is writing into {out} (its episode journal); wait for it to finish, or "
    assert capsys.readouterr().err.strip() == expected + "give this one another --out"
    assert not (out / "episodes.journal.jsonl").exists()  # it touched nothing
    assert cli(args) == 0 and (out / "eval.json").is_file()


def _untrained_mae_act(root: Path, folder: Path) -> Path:
    """A real (untrained) tiny MAE-ACT checkpoint, statistics from the tiny episodes: what an evaluation needs,
    without a training process."""
    recipe = load_recipe("mini/mae_act_ukh", [*TRAIN, f"data.root={root}", f"data.cache_dir={folder / 'cache'}"])
    ds = TaskDatasets.build(recipe.data, chunk_size=recipe.model.chunk_size, observation="state", progress=False)
    torch.manual_seed(0)
    policy = build_policy(recipe.model)
    return save_checkpoint(folder / "last.pt", recipe=recipe, policy=policy, processor=ds.processor, step=0)


def _is_json(line: str) -> bool:
    try:
        json.loads(line)
    except json.JSONDecodeError:
        return False
    return True


# -- bad inputs ------------------------------------------------------------------------------------------------
def _copy_episodes(src: Path, dst: Path, edit=None) -> Path:
    """A copy of the tiny dataset root; ``edit(insertion_episode_0_path)`` damages one file."""
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(".cache"))
    target = dst / "sim_insertion_scripted" / "episode_0.hdf5"
    if edit is not None:
        edit(target)
    return dst


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])


def _random_bytes(path: Path) -> None:
    path.write_bytes(np.random.default_rng(0).bytes(4096))


def _nan_action(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        action = f["action"][()]
        action[7, 3] = np.nan
        f["action"][...] = action


def _short_qpos(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        qpos = f["observations/qpos"][()][:, :13]
        del f["observations/qpos"]
        f["observations/qpos"] = qpos


@pytest.fixture(scope="module")
def bad_inputs(tiny_dataset_root, tmp_path_factory):
    """(name, argv, expected message fragment, files that must not be left) for every bad input."""
    tmp = tmp_path_factory.mktemp("bad")
    root = tiny_dataset_root
    ckpt = tmp / "good" / "last.pt"
    _train_here(root, tmp / "cache", ckpt.parent, "train.steps=2", "train.ckpt_every=2")
    (tmp / "truncated.pt").write_bytes(ckpt.read_bytes()[:5000])
    (tmp / "random.pt").write_bytes(np.random.default_rng(1).bytes(5000))
    (tmp / "syntax.yaml").write_text("model: {hidden_dim: 64\n")
    (tmp / "afile").write_text("not a folder")
    edits = {"truncated": _truncate, "random": _random_bytes, "nan": _nan_action, "shape": _short_qpos}
    roots = {name: _copy_episodes(root, tmp / name, edit) for name, edit in edits.items()}
    train = ["train", "recipe=mini/act_unified", "train.device=cpu"]
    cases = [
        ("unknown recipe", ["train", "recipe=mini/nope"], "recipe 'mini/nope' not found"),
        ("YAML syntax error", ["train", f"recipe={tmp / 'syntax.yaml'}"], "is not valid YAML"),
        ("wrong type", [*train, "train.lr=fast"], "bad value for 'train.lr'"),
        ("unknown key", [*train, "train.bach_size=4"], "did you mean 'train.batch_size'"),
        ("unknown task in recipe", [*train, "data.tasks=[stack]"], "unknown task 'stack'"),
        ("ckpt_every 0", [*train, "train.ckpt_every=0"], "train.ckpt_every must be >= 1"),
        (
            "bad loss key before any cache",
            [*train, f"data.root={tmp / 'none'}", "loss.kl_weight=-1"],
            "loss.kl_weight must be a finite number >= 0",
        ),
        ("missing dataset", [*train, f"data.root={tmp / 'none'}"], "does not exist; collect it"),
        *[
            (
                f"{name} episode",
                [*train, f"data.root={r}", f"data.cache_dir={tmp / ('cache_' + name)}", "model.observation=state"],
                msg,
            )
            for name, r, msg in [
                ("truncated", roots["truncated"], "truncated or corrupt"),
                ("random-bytes", roots["random"], "cannot be opened as HDF5"),
                ("NaN", roots["nan"], "non-finite values (first at step 7)"),
                ("wrong-shape", roots["shape"], "has shape ("),
            ]
        ],
        (
            "resume with changed lr",
            [
                "train",
                "recipe=mini/mae_act_ukh",
                *TRAIN,
                f"data.root={root}",
                f"data.cache_dir={tmp / 'cache'}",
                f"out={ckpt.parent}",
                "train.steps=2",
                "train.ckpt_every=2",
                "resume=true",
                "train.lr=5e-4",
            ],
            "changed optimisation settings (train.lr: 0.001 -> 0.0005)",
        ),
        (
            "existing run without resume",
            [
                "train",
                "recipe=mini/mae_act_ukh",
                *TRAIN,
                f"data.root={root}",
                f"data.cache_dir={tmp / 'cache'}",
                f"out={ckpt.parent}",
            ],
            "already holds last.pt",
        ),
        ("missing checkpoint", ["eval", "--ckpt", str(tmp / "missing.pt")], "does not exist"),
        ("truncated checkpoint", ["eval", "--ckpt", str(tmp / "truncated.pt")], str(tmp / "truncated.pt")),
        ("random-bytes checkpoint", ["eval", "--ckpt", str(tmp / "random.pt")], str(tmp / "random.pt")),
        (
            "episode as checkpoint",
            ["eval", "--ckpt", str(root / "sim_insertion_scripted" / "episode_0.hdf5")],
            "episode_0.hdf5",
        ),
        ("eval --episodes 0", ["eval", "--ckpt", str(ckpt), "--episodes", "0"], "--episodes: must be >= 1"),
        ("eval --episodes -1", ["eval", "--ckpt", str(ckpt), "--episodes", "-1"], "--episodes: must be >= 1"),
        ("eval --seeds 0", ["eval", "--ckpt", str(ckpt), "--seeds", "0"], "--seeds: must be >= 1"),
        ("eval --workers 0", ["eval", "--ckpt", str(ckpt), "--workers", "0"], "--workers: must be >= 1"),
        ("eval --record -1", ["eval", "--ckpt", str(ckpt), "--record", "-1"], "--record: must be >= 0"),
        ("eval unknown task", ["eval", "--ckpt", str(ckpt), "--tasks", "stack"], "unknown task 'stack'"),
        ("eval --te-k nan", ["eval", "--ckpt", str(ckpt), "--te-k", "nan"], "--te-k must be a finite number"),
        (
            "eval --task-oracle, task outside the policy's",
            ["eval", "--ckpt", str(ckpt), "--tasks", "stack_cube", "--task-oracle"],
            "stack_cube is not one of the policy's tasks",
        ),
        ("collect unknown task", ["collect", "--task", "stack"], "unknown task 'stack'"),
        ("collect unknown camera", ["collect", "--task", "insertion", "--cameras", "side"], "unknown camera"),
        ("collect --workers 0", ["collect", "--task", "insertion", "--workers", "0"], "--workers: must be >= 1"),
        (
            "collect --out a file",
            ["collect", "--task", "insertion", "--episodes", "1", "--out", str(tmp / "afile")],
            "is a file, not a folder",
        ),
        ("view missing folder", ["view", str(tmp / "none")], "does not exist"),
        ("unknown command", ["fly"], "invalid choice: 'fly'"),
        *_os_error_cases(tmp, root, ckpt),
        *_damage_cases(tmp, root, ckpt),
        *_silent_cases(tmp, root, ckpt),
        *_unclear_cases(tmp, root, ckpt),
        *_journal_cases(tmp, ckpt),
    ]
    untouched = {path: _fingerprint(path) for path in _aimed_at(tmp, ckpt)}
    return cases, tmp, untouched


def _aimed_at(tmp: Path, ckpt: Path) -> list[Path]:
    """What the bad inputs aim at and must leave as it was (absent stays absent)."""
    return [tmp / "shard0", tmp / "shard1", tmp / "kinds", ckpt.parent, tmp / "typo_run",
            tmp / "empty_run", tmp / "huge", tmp / "bigseed", tmp / "samples", tmp / "noshard"]  # fmt: skip


def _fingerprint(path: Path) -> dict[str, bytes] | None:
    """Every file under ``path`` with its bytes (None: absent); a run's ``.lock`` by name (a refused training
    took it for an instant: it holds the last taker's pid)."""
    if not path.exists():
        return None
    return {str(p.relative_to(path)): p.read_bytes() if p.is_file() and p.name != ".lock" else b""
            for p in sorted(path.rglob("*"))}  # fmt: skip


def _unwritable_folder(tmp: Path) -> Path:
    """A folder this process may not create anything in: a read-only one, or (as root, whom permissions do not
    stop) /sys, where even root gets EPERM."""
    folder = tmp / "readonly"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        (folder / "probe").mkdir()
    except PermissionError:
        return folder
    (folder / "probe").rmdir()
    probe = Path("/sys") / "maeact-probe"
    try:
        probe.mkdir()
    except PermissionError:
        return Path("/sys")
    probe.rmdir()
    pytest.skip("no folder here refuses this process's writes")


def _os_error_cases(tmp: Path, root: Path, ckpt: Path) -> list[tuple]:
    """An out folder the user may not write, under a file, or with a too-long name, for train, collect and eval;
    a recording under a file. Each reached the user as an OSError traceback."""
    denied, afile, long = _unwritable_folder(tmp), tmp / "afile", "x" * 300
    outs = {
        "in a folder one may not write": (denied / "run", "choose a path you may write"),
        "under a file": (afile / "run", "a part of that path is a file, not a folder"),
        "with a too-long name": (tmp / long, "longer than the file system allows"),
    }
    train = ["train", "recipe=mini/mae_act_ukh", *TRAIN, f"data.root={root}", f"data.cache_dir={tmp / 'cache'}"]
    collect = ["collect", "--task", "insertion", "--episodes", "1", "--image-size", "24x32"]
    evaluation = ["eval", "--ckpt", str(ckpt), "--episodes", "1", "--seeds", "1", "--max-steps", "5"]
    cases = []
    for what, (out, fragment) in outs.items():
        cases += [
            (f"train out= {what}", [*train, f"out={out}"], fragment),
            (f"collect --out {what}", [*collect, "--out", str(out)], fragment),
            (f"eval --out {what}", [*evaluation, "--out", str(out)], fragment),
        ]
    episode = root / "sim_insertion_scripted" / "episode_0.hdf5"
    cases.append(("view --out under a file", ["view", str(episode), "--out", str(afile / "v.rrd")],
                  "a file stands where a folder is needed"))  # fmt: skip
    return cases


def _damage_cases(tmp: Path, root: Path, ckpt: Path) -> list[tuple]:
    """Commands that damaged what they were pointed at: a merge written over a shard's report; a training's files
    among a dataset's episodes and a collection's among a run's files (folder kinds mixed)."""
    for i in range(2):  # the two shards of a real evaluation
        evaluate(ckpt, episodes=1, seeds=1, max_steps=5, shard=(i, 2), out=tmp / f"shard{i}", progress=False)
    kinds = tmp / "kinds"
    shutil.copytree(root / "sim_insertion_scripted", kinds / "sim_insertion_scripted")
    shards = [str(tmp / "shard0"), str(tmp / "shard1" / "eval.json")]
    return [
        ("eval-merge --out an input's folder", ["eval-merge", *shards, "--out", str(tmp / "shard0")],
         "holds an input of the merge"),
        ("eval-merge --out an input's folder, given as a file", ["eval-merge", *shards, "--out", str(tmp / "shard1")],
         "holds an input of the merge"),
        ("train out= a dataset folder", ["train", "recipe=mini/mae_act_ukh", *TRAIN, f"data.root={root}",
                                         f"data.cache_dir={tmp / 'cache'}", f"out={kinds / 'sim_insertion_scripted'}"],
         "is a dataset folder (it holds episode_0.hdf5)"),
        ("train out= a dataset root", ["train", "recipe=mini/mae_act_ukh", *TRAIN, f"data.root={root}",
                                       f"data.cache_dir={tmp / 'cache'}", f"out={kinds}"],
         "is a dataset root (it holds sim_insertion_scripted/"),
        ("collect --out a run folder", ["collect", "--task", "insertion", "--episodes", "1", "--image-size", "24x32",
                                        "--out", str(ckpt.parent)], "is a training run's folder (it holds last.pt)"),
    ]  # fmt: skip


def _nan_checkpoint(ckpt: Path, path: Path) -> Path:
    payload = torch.load(ckpt, weights_only=True)
    key = next(k for k, v in payload["model"].items() if v.is_floating_point())
    payload["model"][key] = torch.full_like(payload["model"][key], float("nan"))
    torch.save(payload, path)
    return path


def _silent_cases(tmp: Path, root: Path, ckpt: Path) -> list[tuple]:
    """Mistakes that exited 0: each must now be refused, naming the mistake."""
    (tmp / "empty_run").mkdir()
    unreadable = tmp / "status_bad"
    (unreadable / "metrics" / "scalars").mkdir(parents=True)
    (unreadable / "config.yaml").write_text("name: [unclosed\n")
    train = ["train", "recipe=mini/mae_act_ukh", *TRAIN, f"data.root={root}", f"data.cache_dir={tmp / 'cache'}"]
    evaluation = ["eval", "--ckpt", str(ckpt), "--episodes", "1", "--seeds", "1", "--max-steps", "5"]
    return [
        ("resume=true on a folder that does not exist", [*train, f"out={tmp / 'typo_run'}", "resume=true"],
         "holds no run to continue"),
        ("resume=true on an empty folder", [*train, f"out={tmp / 'empty_run'}", "resume=true"],
         "holds no run to continue"),
        ("eval a checkpoint of non-finite weights", [*evaluation[:2], str(_nan_checkpoint(ckpt, tmp / "nan.pt")),
                                                     *evaluation[3:]], "non-finite weights"),
        ("collect --multisample 1000", ["collect", "--task", "insertion", "--episodes", "1", "--image-size", "24x32",
                                        "--multisample", "1000", "--out", str(tmp / "samples")], "samples per pixel"),
        ("train.num_threads=0", [*train, "train.num_threads=0"], "train.num_threads must be >= 1"),
        ("eval --tasks ''", [*evaluation, "--tasks", ""], "--tasks: name at least one task"),
        ("eval shard with no episode", [*evaluation, "--shard", "7/8", "--out", str(tmp / "noshard")],
         "holds no episode"),
        ("status on a run it cannot read", ["status", str(unreadable)], "could not be read"),
        ("status on a file", ["status", str(tmp / "afile")], "is a file, not a folder"),
        ("cache --root a file", ["cache", "--root", str(tmp / "afile")], "is a file, not a folder"),
    ]  # fmt: skip


def _unclear_cases(tmp: Path, root: Path, ckpt: Path) -> list[tuple]:
    """Inputs refused with a message that did not say what was wrong or what to do."""
    payload = torch.load(ckpt, weights_only=True)
    del payload["processor"]
    torch.save(payload, tmp / "noproc.pt")
    meta = _copy_episodes(root, tmp / "meta_corrupt")
    (meta / "sim_insertion_scripted" / "meta.json").write_text('{"settings": {"task": "insert')
    train = ["train", "recipe=mini/act_unified", "train.device=cpu", f"data.root={tmp / 'none'}"]
    return [
        ("checkpoint without a processor", ["eval", "--ckpt", str(tmp / "noproc.pt")], "has no 'processor'"),
        ("corrupt meta.json", ["train", "recipe=mini/mae_act_ukh", *TRAIN, f"data.root={meta}",
                               f"data.cache_dir={tmp / 'cache_meta'}", f"out={tmp / 'meta_run'}"],
         f"{meta / 'sim_insertion_scripted' / 'meta.json'} is not valid JSON"),
        ("train.seed=-1", [*train, "train.seed=-1"], "train.seed must be >= 0"),
        ("data.image_size=[0,5]", [*train, "data.image_size=[0,5]"], "data.image_size must be [H, W] of positive"),
        ("train.lr=-1", [*train, "train.lr=-1"], "train.lr must be a finite number >= 0"),
        ("train.lr=nan", [*train, "train.lr=nan"], "train.lr must be a finite number >= 0"),
        ("a section given a value", [*train, "model=5"], "'model' is a section of keys"),
        ("--ckpt a folder", ["eval", "--ckpt", str(ckpt.parent)], "is a folder, not a checkpoint file"),
        ("--image-size -1x160", ["collect", "--task", "insertion", "--image-size", "-1x160"],
         "image size must be positive"),
        ("collect --image-size beyond the renderer", ["collect", "--task", "insertion", "--episodes", "1",
                                                      "--image-size", "10000x10000", "--out", str(tmp / "huge")],
         "more than this renderer can allocate"),
        ("collect --seed 2**70", ["collect", "--task", "insertion", "--episodes", "1", "--image-size", "24x32",
                                  "--seed", str(2**70), "--out", str(tmp / "bigseed")], "--seed must be"),
    ]  # fmt: skip


def _journal_cases(tmp: Path, ckpt: Path) -> list[tuple]:
    """`maeact status` on episode journals whose lines are JSON but not objects (a list header, a bare number
    for an episode): read as a torn line is, never a traceback; these exit 0."""
    cases = []
    for name, text in (("a list header", "[1, 2]\n"), ("a bare number line", '{"episodes": 4}\n5\n')):
        run = tmp / f"journal_{name.replace(' ', '_')}"
        (run / "eval").mkdir(parents=True)
        shutil.copy(ckpt.parent / "config.yaml", run / "config.yaml")
        shutil.copy(ckpt, run / "last.pt")
        (run / "eval" / "episodes.journal.jsonl").write_text(text)
        cases.append((f"status on a journal with {name}", ["status", str(run)], None))
    return cases


# One interpreter runs every case through the CLI's own entry point, `main(argv)`, each with its own stderr:
# what a user's process prints and returns, without paying torch's ~6 s import 36 times. An exception escaping
# `main` is written out as the traceback a process would have printed.
CASE_RUNNER = """
import contextlib, io, json, logging, sys, traceback
from maeact.cli import main
results = []
for argv in json.loads(sys.stdin.read()):
    err = io.StringIO()
    logging.getLogger().handlers.clear()  # main's basicConfig binds its handler to this case's stderr
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except SystemExit as e:
            rc = e.code if isinstance(e.code, int) else 1
        except BaseException:
            traceback.print_exc()
            rc = 1
    results.append({"returncode": rc, "stderr": err.getvalue()})
print(json.dumps(results))
"""


def _run_cases(cases) -> dict[str, subprocess.CompletedProcess]:
    """``{name: CompletedProcess(returncode, stderr)}`` for every case, from one CLI process."""
    runner = subprocess.run([sys.executable, "-c", CASE_RUNNER], input=json.dumps([argv for _, argv, _ in cases]),
                            env=_env(), capture_output=True, text=True, timeout=600)  # fmt: skip
    assert runner.returncode == 0, runner.stderr[-2000:]
    results = json.loads(runner.stdout.splitlines()[-1])
    return {
        name: subprocess.CompletedProcess(argv, r["returncode"], "", r["stderr"])
        for (name, argv, _), r in zip(cases, results, strict=True)
    }


def test_every_bad_input_is_one_clean_line(bad_inputs):
    """Each case: status 2 and one ``error:`` line holding its fragment (a case without one: status 0 and no
    error), never a traceback; and what the cases aim at is left as it was."""
    cases, tmp, untouched = bad_inputs
    outcomes = _run_cases(cases)
    failures = []
    for name, _argv, fragment in cases:
        proc = outcomes[name]
        errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
        if fragment is None:
            clean = proc.returncode == 0 and not errors and "Traceback" not in proc.stderr
        else:
            clean = proc.returncode == 2 and len(errors) == 1 and "Traceback" not in proc.stderr
            clean = clean and fragment in errors[0]
        if not clean:
            failures.append(f"{name}: rc={proc.returncode} stderr={proc.stderr.strip()[-400:]!r}")
    damaged = [str(path) for path, before in untouched.items() if _fingerprint(path) != before]
    print(f"\nbad inputs tried: {len(cases)}, clean: {len(cases) - len(failures)}, damaging: {len(damaged)}")
    assert not failures, "\n".join(failures)
    assert not damaged, f"changed by a refused command: {damaged}"
    for name in ("truncated", "random", "nan", "shape"):
        assert not list((tmp / f"cache_{name}").glob("*.building*")), f"{name}: a failed cache build left files"


def _ranks(argv: list[str], world_size: int = 2) -> list[CliProcess]:
    """``maeact <argv>`` as the ranks of one job, each with the variables torchrun gives its workers."""
    job = {"WORLD_SIZE": str(world_size), "LOCAL_WORLD_SIZE": str(world_size), "MASTER_ADDR": "127.0.0.1",
           "MASTER_PORT": str(free_port())}  # fmt: skip
    return [CliProcess(argv, {**_env(), **job, "RANK": str(r), "LOCAL_RANK": str(r)}) for r in range(world_size)]


def test_ddp_ranks_agree_on_a_cut_selection_rollout_redo(tiny_dataset_root, tmp_path):
    """Under DDP rank 0 alone rolls out; a stop signal that cuts the resumed run's redo of a cut rollout must
    stop every rank (the other ranks would otherwise train on, their first gradient all-reduce waiting for a
    rank that left). Two gloo ranks: cut at step 4 (SIGTERM to every rank, as torchrun forwards it), the redo cut
    again, then the run ends under torchrun itself, with one data stream per rank and rank 0 alone logging (the
    DDP run's checks, with no launch of their own). The cut launches start their ranks as torchrun would (its
    variables, no agent process)."""
    out = tmp_path / "ddp"
    args = ["train", "recipe=mini/mae_act_ukh", *TRAIN, *ROLLOUTS, "train.eval_episodes=9",
            f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'cache'}", f"out={out}"]  # fmt: skip
    journal = out / "eval" / "step_4" / "episodes.journal.jsonl"

    def episodes_done() -> int:
        return sum(map(_is_json, journal.read_text().splitlines()[1:])) if journal.is_file() else 0

    for launch in (args, [*args, "resume=true"]):  # the first launch's rollout at step 4 is cut, then the redo
        before = episodes_done()
        ranks = _ranks(launch)
        try:
            deadline = time.monotonic() + 120
            while episodes_done() <= before:
                assert all(r.poll() is None for r in ranks) and time.monotonic() < deadline, "no rollout started"
                time.sleep(0.01)
            for rank in ranks:
                rank.send_signal(signal.SIGTERM)
            stderr = "".join(rank.communicate(timeout=90)[1] for rank in ranks)
        finally:  # should a wait above fail
            for rank in ranks:
                rank.kill()
        assert "stopped by SIGTERM at step 4/8" in stderr, stderr[-3000:]
        assert "\nerror: " not in stderr, stderr[-3000:]  # e.g. a rank's "Connection closed by peer"
        assert all(r.returncode == 128 + signal.SIGTERM for r in ranks), [r.returncode for r in ranks]
        last = read_checkpoint(out / "last.pt")
        assert last["step"] == 4 and last["extra"]["pending_rollout"] == 4
        assert episodes_done() < 18 and not (out / "eval" / "step_4" / "eval.json").exists()
    torchrun = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    cmd = [*torchrun, "-m", "maeact.cli", *args]
    done = subprocess.run([*cmd, "resume=true"], env=_env(), capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"run folder: {out}" in done.stdout
    last = read_checkpoint(out / "last.pt")
    assert last["step"] == 8 and last["extra"]["pending_rollout"] is None and len(last["rng"]) == 2
    assert not torch.equal(last["rng"][0]["sampler"], last["rng"][1]["sampler"])  # one data stream per rank
    logged = (out / "metrics" / "scalars" / "train" / "total_loss.csv").read_text().splitlines()
    assert [int(line.split(",")[0]) for line in logged] == list(range(1, 9))  # rank 0 alone, each step once
    for step in (4, 8):
        report = json.loads((out / "eval" / f"step_{step}" / "eval.json").read_text())
        assert len(report["episodes"]) == 18
