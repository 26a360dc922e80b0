"""Watching a run (issue 56 item 3): the selection rollouts' first episode per task, the selection success and the
losses in one ``<run>/rollouts.rrd`` on a ``train_step`` timeline, read back with rerun's own reader; the
recording only reads (the episodes are bit for bit those of a run without it); a resumed run continues it; a run
killed inside the recording's write leaves a readable file; ``serve`` serves it; bad input is one line."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import time
from pathlib import Path

import pytest
import rerun as rr

from maeact.analysis.metrics import load_metrics
from maeact.config import RecipeError, load_recipe
from maeact.recording.run_layout import TRAIN_STEP, RunLayout
from maeact.recording.run_recording import APPLICATION_ID, RUN_RECORDING
from maeact.recording.segments import recording_id, rerun_cli
from maeact.recording.view import run_recording, viewer_command
from tests.conftest import TINY_MAE_ACT
from tests.launch import CliProcess, free_port, run_cli

STEPS = 12
"""Control steps of a selection episode here."""
WATCHED = ["train.eval_every=2", "train.eval_episodes=2", f"train.eval_max_steps={STEPS}", "train.val_every=2",
           "train.log_every=1", "train.device=cpu"]  # fmt: skip


def _recipe(root: Path, cache: Path, out: Path, *extra: str):
    return load_recipe("mini/mae_act_ukh", [f"data.root={root}", f"data.cache_dir={cache}", *TINY_MAE_ACT, *WATCHED,
                                            "train.steps=4", f"out={out}", *extra])  # fmt: skip


def _rows(path: Path, entity: str, component: str = "Scalars:scalars") -> list[tuple[int, int | None, float]]:
    """(train_step, step or None, value) of every row of ``entity``, read with rerun's chunk reader."""
    rows = []
    for chunk in rr.chunk.RrdReader(path).store().stream().filter(content=f"/{entity}"):
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        steps = batch.column("step").to_pylist() if "step" in batch.schema.names else [None] * batch.num_rows
        values = [v[0] if isinstance(v, list) else v for v in batch.column(component).to_pylist()]
        rows += zip(batch.column(TRAIN_STEP).to_pylist(), steps, values, strict=True)
    return sorted(rows, key=lambda r: (r[0], -1 if r[1] is None else r[1]))


def _digests(run: Path) -> dict:
    return {step.name: [e["digest"] for e in json.loads((step / "eval.json").read_text())["episodes"]]
            for step in sorted((run / "eval").glob("step_*"))}  # fmt: skip


def test_selection_rollouts_are_recorded_and_only_read(tiny_dataset_root, tmp_path):
    from maeact.training import train

    cache = tmp_path / "cache"
    run = train(_recipe(tiny_dataset_root, cache, tmp_path / "watched"), progress=False)
    path = run / RUN_RECORDING
    stores = rr.chunk.RrdReader(path).recordings()
    assert [s.application_id for s in stores] == [APPLICATION_ID]  # ONE recording
    layout = RunLayout.read(path)
    assert layout.steps == [2, 4] and layout.tasks == ["transfer_cube", "insertion"] and layout.cameras == []
    for step in (2, 4):
        for task in layout.tasks:
            rows = _rows(path, f"selection/step_{step}/{task}/qpos/left_waist")
            assert [r[:2] for r in rows] == [(step, t) for t in range(STEPS)]  # train_step beside the episode's step
            reward = _rows(path, f"selection/step_{step}/{task}/reward")
            episode = json.loads((run / "eval" / f"step_{step}" / "eval.json").read_text())["episodes"]
            first = next(e for e in episode if e["task"] == task and e["episode"] == 0)
            assert max(r[2] for r in reward) == first["max_reward"]
            assert sum(r[2] for r in reward) == pytest.approx(first["episode_return"])
            probs = _rows(path, f"selection/step_{step}/{task}/task_probs/insertion")
            assert len(probs) == STEPS and all(0.0 <= p[2] <= 1.0 for p in probs)
    scalars = load_metrics(run)
    for name in ("eval/success_transfer_cube", "eval/success_insertion", "train/total_loss", "val/total_loss"):
        recorded = [(r[0], r[2]) for r in _rows(path, f"metrics/{name}")]
        assert recorded == [(int(s), pytest.approx(v)) for s, v in scalars[name]], name
    names = _blueprint_names(path)
    assert {"training", "selection success", "losses", "transfer_cube @ 2", "insertion @ 4"} <= set(names)
    subprocess.run([*rerun_cli(), "rrd", "verify", str(path)], check=True, capture_output=True)

    plain = train(_recipe(tiny_dataset_root, cache, tmp_path / "plain", "train.rerun=off"), progress=False)
    assert not (plain / RUN_RECORDING).exists()
    assert _digests(run) == _digests(plain) and len(_digests(run)) == 2  # bit for bit the same episodes


def _blueprint_names(path: Path) -> list[str]:
    from maeact.recording import Recording

    return Recording(path).blueprint_names()


def test_a_resumed_run_continues_the_recording(tiny_dataset_root, tmp_path):
    from maeact.training import train

    cache, out = tmp_path / "cache", tmp_path / "run"
    train(_recipe(tiny_dataset_root, cache, out, "train.steps=2"), progress=False)
    first = recording_id(out / RUN_RECORDING)
    assert RunLayout.read(out / RUN_RECORDING).steps == [2]
    train(_recipe(tiny_dataset_root, cache, out, "train.steps=4", "resume=true"), progress=False)
    assert recording_id(out / RUN_RECORDING) == first
    assert len(rr.chunk.RrdReader(out / RUN_RECORDING).recordings()) == 1
    assert RunLayout.read(out / RUN_RECORDING).steps == [2, 4]
    assert [r[0] for r in _rows(out / RUN_RECORDING, "metrics/eval/success_mean")] == [2, 4]


def test_a_run_killed_inside_the_recording_write_leaves_a_readable_file(tiny_dataset_root, tmp_path):
    """SIGKILL while the second selection point's segment is being merged (the recording's writes held open 0.5 s):
    rerun's reader reads the file (the first point), ``rerun rrd verify`` passes, and the resumed run ends with
    every selection point in the same recording."""
    out = tmp_path / "run"
    args = [f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'cache'}", *TINY_MAE_ACT, *WATCHED,
            "train.steps=4", "train.ckpt_every=2", f"out={out}"]  # fmt: skip
    env = {**os.environ, "MAEACT_TEST_SLOW_WRITE_S": "0.5", "MAEACT_TEST_SLOW_WRITE_GLOB": RUN_RECORDING}
    cmd = ["train", "recipe=mini/mae_act_ukh", *args]
    proc = CliProcess(cmd, env)  # the command line in a process of its own
    path = out / RUN_RECORDING
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            merging = list(out.glob(f".{RUN_RECORDING}.*.tmp"))
            if path.is_file() and merging and (out / "eval" / "step_4" / "eval.json").is_file():
                break  # inside the write of the second point's segment
            time.sleep(0.02)
        assert proc.poll() is None, "the run ended before the kill"
    finally:
        proc.kill()
        proc.communicate()
    assert list(out.glob(f".{RUN_RECORDING}.*.tmp"))  # killed inside the write
    assert RunLayout.read(path).steps == [2]  # the last complete merge
    subprocess.run([*rerun_cli(), "rrd", "verify", str(path)], check=True, capture_output=True)
    first = recording_id(path)
    done = run_cli([*cmd, "resume=true"])
    assert done.returncode == 0, done.stderr[-2000:]
    assert recording_id(path) == first and RunLayout.read(path).steps == [2, 4]  # step 4 redone from last.pt
    assert not list(out.glob(".*.tmp"))


def test_serve_streams_while_training_and_a_taken_port_is_one_line(tiny_dataset_root, tmp_path, monkeypatch):
    import maeact.training.selection as selection
    from maeact.training import train

    port = free_port()
    seen: list[bool] = []
    record = selection.record_selection

    def probing(*args, **kwargs):  # a viewer connects while the run trains
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            seen.append(True)
        return record(*args, **kwargs)

    monkeypatch.setattr(selection, "record_selection", probing)
    serve = ["train.rerun=serve", f"train.rerun_port={port}"]
    run = train(_recipe(tiny_dataset_root, tmp_path / "cache", tmp_path / "run", *serve), progress=False)
    assert seen == [True, True] and RunLayout.read(run / RUN_RECORDING).steps == [2, 4]  # the file as with =file
    with pytest.raises(OSError):  # the server is gone with the run
        socket.create_connection(("127.0.0.1", port), timeout=2).close()
    with socket.socket() as taken:
        taken.bind(("0.0.0.0", port))
        taken.listen()
        with pytest.raises(ValueError, match=f"port {port} is taken"):
            train(_recipe(tiny_dataset_root, tmp_path / "cache", tmp_path / "other", *serve), progress=False)


@pytest.mark.slow  # spawns the CLI: not in make test-fast
def test_bad_watching_settings_are_one_line_errors(tmp_path):
    bad = {"train.rerun=live": "train.rerun must be one of off|file|serve, got 'live'",
           "train.rerun_port=70000": "train.rerun_port must be a port number 1-65535"}  # fmt: skip
    for override, message in bad.items():
        with pytest.raises(RecipeError, match=re.escape(message)):
            load_recipe("mini/mae_act_ukh", [override])
    done = run_cli(["train", "recipe=mini/mae_act_ukh", "train.rerun=on"])
    assert done.returncode == 2 and done.stderr.strip().splitlines() == [
        "error: train.rerun must be one of off|file|serve, got 'True'"  # YAML reads on as true
    ]
    assert load_recipe("mini/mae_act_ukh", ["train.rerun=off"]).train.rerun == "off"  # and off as false
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("train:\n  rerun: file\n")
    with pytest.raises(FileNotFoundError, match=r"has no rollouts\.rrd yet"):
        run_recording(run)
    done = run_cli(["view", str(run)])
    assert done.returncode == 2 and done.stderr.startswith("error: run folder") and "\n" not in done.stderr.strip()


@pytest.mark.slow  # spawns the CLI: not in make test-fast
def test_view_opens_a_run_folders_recording(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("train:\n  rerun: file\n")
    stream = rr.RecordingStream(APPLICATION_ID)
    stream.save(run / RUN_RECORDING)
    stream.log("metrics/x", rr.Scalars(1.0))
    stream.disconnect()
    assert run_recording(run) == (run / RUN_RECORDING, None)
    assert viewer_command(run / RUN_RECORDING, web=True)[-2:] == [str(run / RUN_RECORDING), "--web-viewer"]
    done = run_cli(["view", str(run), "--no-open"])
    assert done.returncode == 0 and f"recording: {run / RUN_RECORDING}" in done.stdout
