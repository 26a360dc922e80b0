"""The standing reliability suite (issue 12): kill -9 and resume, interrupted collection, and every bad input.

Each kill case runs the real command line in a subprocess, as a user would: a kill lands at a random point or,
with the ``MAEACT_TEST_SLOW_WRITE_S`` hook slowing every atomic write, inside a checkpoint write. The bad inputs
run through the CLI's entry point in one process (one torch import, not one per case) and must each return
status 2 with a single ``error:`` line, never a traceback. The suite prints what it measured (``-s``).
"""

from __future__ import annotations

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

from .conftest import TINY_MAE_ACT

MAEACT = [sys.executable, "-m", "maeact.cli"]
CKPT_EVERY = 4
TRAIN = [*TINY_MAE_ACT, "train.device=cpu", "train.num_threads=1", "train.log_every=1", "train.val_batches=1",
         "train.lr=1e-3", "train.steps=24", f"train.ckpt_every={CKPT_EVERY}", "train.val_every=4"]  # fmt: skip


def _env(slow_write_s: float = 0.0) -> dict[str, str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    if slow_write_s:
        env["MAEACT_TEST_SLOW_WRITE_S"] = str(slow_write_s)
    return env


def _train_cmd(root: Path, cache: Path, out: Path, *extra: str) -> list[str]:
    return [
        *MAEACT,
        "train",
        "recipe=mini/mae_act_ukh",
        *TRAIN,
        f"data.root={root}",
        f"data.cache_dir={cache}",
        f"out={out}",
        *extra,
    ]


def _kill_when(cmd: list[str], ready, *, env: dict, timeout: float = 120.0) -> None:
    """Start ``cmd``, SIGKILL it as soon as ``ready()`` holds (it must not finish first)."""
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + timeout
    try:
        while not ready():
            assert proc.poll() is None, f"{cmd[3]} finished before the kill point"
            assert time.monotonic() < deadline, "kill point never reached"
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()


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


def test_training_killed_anywhere_resumes_to_identical_parameters(tiny_dataset_root, tmp_path):
    cache = tmp_path / "cache"
    whole = tmp_path / "whole"
    subprocess.run(_train_cmd(tiny_dataset_root, cache, whole), env=_env(), check=True, capture_output=True)
    split = tmp_path / "split"
    cmd = _train_cmd(tiny_dataset_root, cache, split, "resume=true")
    lost: list[int] = []

    def kill_and_count(ready, slow_write_s: float) -> None:
        """Kill at ``ready``; record the steps the kill cost (logged steps beyond the surviving last.pt)."""
        _kill_when(cmd, ready, env=_env(slow_write_s=slow_write_s))
        saved = read_checkpoint(split / "last.pt")["step"] if (split / "last.pt").exists() else 0
        lost.append(_logged_step(split) - saved)

    # 1: inside the very first checkpoint write (no last.pt yet): the next start must begin anew, cleanly
    kill_and_count(lambda: any(split.glob(".last.pt.*.tmp")), 1.0)
    assert not (split / "last.pt").exists() and any(split.glob(".*.tmp"))
    # 2 and 3: at a random point after a resume point exists, and inside a later checkpoint write
    rng = random.Random(0)
    delay = rng.uniform(0.0, 2.0)
    marks: list[float] = []

    def random_point() -> bool:
        if (split / "last.pt").exists() and not marks:
            marks.append(time.monotonic())
        return bool(marks) and time.monotonic() - marks[0] > delay

    kill_and_count(random_point, 0.2)
    step_at_kill = read_checkpoint(split / "last.pt")["step"]
    kill_and_count(lambda: any(split.glob(".last.pt.*.tmp")), 1.0)
    # 4: SIGTERM (a scheduler's preemption, a session's end) between two periodic checkpoints: the run finishes
    # its step, writes last.pt there and stops with the shell's status for it; nothing is lost
    resumed_at = read_checkpoint(split / "last.pt")["step"]
    truncate_scalars(split / "metrics", resumed_at)  # as the resume will: a row past it is then the new run's
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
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
    done = subprocess.run(cmd, env=_env(), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    print(f"\nkills survived: 3 (first inside the first checkpoint write; then {delay:.2f} s after a resume point "
          f"existed, last.pt at step {step_at_kill}; then inside a later write), then a SIGTERM at step {stopped} "
          f"(last.pt written there); steps lost per stop: "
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

    def sigterm_once_one_episode_is_done(step: int) -> None:
        deadline = time.monotonic() + 120
        while episodes_done(step) < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGTERM)  # delivered to the main thread, where the run records it

    caplog.set_level("INFO", logger="maeact")
    cut_at = {}  # step -> episodes its cut rollout had finished
    for step in (4, 8):  # a middle rollout, then the last step's
        watcher = threading.Thread(target=sigterm_once_one_episode_is_done, args=(step,), daemon=True)
        watcher.start()
        with pytest.raises(TrainingStopped) as stopped:
            train(recipe(split, "resume=true"), progress=False)
        watcher.join()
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
    subprocess.run([*MAEACT, *args, "--out", str(whole)], env=_env(), check=True, capture_output=True)
    cmd = [*MAEACT, *args, "--out", str(split)]
    _kill_when(cmd, lambda: any(split.glob(".episode_1.hdf5.*.tmp")), env=_env(slow_write_s=1.0))
    assert (split / "episode_0.hdf5").is_file() and not (split / "episode_1.hdf5").exists()
    subprocess.run(cmd, env=_env(), check=True, capture_output=True)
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


def test_a_first_signal_is_recorded_and_a_second_acts_at_once():
    """Ctrl-C inside training: the first is recorded for the step boundary, the second interrupts as before."""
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

    _kill_when([*MAEACT, *args, "--out", str(split)], lambda: journalled() >= 3, env=_env())
    kept = journalled()
    assert not (split / "eval.json").exists() and kept >= 3
    progress = journal_progress(split)  # what `maeact status` shows of the killed evaluation
    total = len(a["episodes"])
    assert (progress.done, progress.total) == (kept, total) and progress.s_per_episode > 0
    assert progress.eta_s == pytest.approx((total - kept) * progress.s_per_episode)
    lines = journal.read_text().splitlines()
    with open(journal, "a") as f:
        f.write('{"job": "torn by the kill')  # what a kill inside a write leaves: dropped, that episode reruns
    done = subprocess.run([*MAEACT, *args, "--out", str(split)], env=_env(), capture_output=True, text=True)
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
    subprocess.run(_train_cmd(root, tmp / "cache", ckpt.parent, "train.steps=2", "train.ckpt_every=2"),
                   env=_env(), check=True, capture_output=True)  # fmt: skip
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
    ]
    return cases, tmp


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
    cases, tmp = bad_inputs
    outcomes = _run_cases(cases)
    failures = []
    for name, _argv, fragment in cases:
        proc = outcomes[name]
        errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
        clean = proc.returncode == 2 and len(errors) == 1 and "Traceback" not in proc.stderr
        if not clean or fragment not in errors[0]:
            failures.append(f"{name}: rc={proc.returncode} stderr={proc.stderr.strip()[-400:]!r}")
    print(f"\nbad inputs tried: {len(cases)}, clean one-line errors: {len(cases) - len(failures)}")
    assert not failures, "\n".join(failures)
    for name in ("truncated", "random", "nan", "shape"):
        assert not list((tmp / f"cache_{name}").glob("*.building*")), f"{name}: a failed cache build left files"


def test_ddp_ranks_agree_on_a_cut_selection_rollout_redo(tiny_dataset_root, tmp_path):
    """Under torchrun rank 0 alone rolls out; a stop signal that cuts the resumed run's redo of a cut rollout
    must stop every rank (the other ranks would otherwise train on, their first gradient all-reduce waiting for
    a rank that left). Two gloo processes: cut at step 4, the redo cut again, then the run ends as it should."""
    out = tmp_path / "ddp"
    torchrun = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    cmd = [*torchrun, "-m", "maeact.cli", "train", "recipe=mini/mae_act_ukh", *TRAIN, *ROLLOUTS,
           "train.eval_episodes=3", f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'cache'}",
           f"out={out}", "resume=true"]  # fmt: skip
    journal = out / "eval" / "step_4" / "episodes.journal.jsonl"

    def episodes_done() -> int:
        return sum(map(_is_json, journal.read_text().splitlines()[1:])) if journal.is_file() else 0

    for _ in range(2):  # the first launch's rollout at step 4 is cut, then the redo
        before = episodes_done()
        proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while episodes_done() <= before:
            assert proc.poll() is None and time.monotonic() < deadline, "the rollout never started"
            time.sleep(0.01)
        proc.send_signal(signal.SIGTERM)  # torchrun forwards it to both ranks
        stderr = proc.communicate(timeout=90)[1]
        assert "stopped by SIGTERM at step 4/8" in stderr, stderr[-3000:]
        assert "\nerror: " not in stderr, stderr[-3000:]  # e.g. a rank's "Connection closed by peer"
        last = read_checkpoint(out / "last.pt")
        assert last["step"] == 4 and last["extra"]["pending_rollout"] == 4
        assert episodes_done() < 6 and not (out / "eval" / "step_4" / "eval.json").exists()
    done = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-3000:]
    last = read_checkpoint(out / "last.pt")
    assert last["step"] == 8 and last["extra"]["pending_rollout"] is None and len(last["rng"]) == 2
    for step in (4, 8):
        report = json.loads((out / "eval" / f"step_{step}" / "eval.json").read_text())
        assert len(report["episodes"]) == 6
