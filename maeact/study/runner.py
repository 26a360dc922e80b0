"""``maeact study run``: collect what is missing, then every job's stages not yet done, N at a time.

One runner per study (an ``flock`` on ``<runs>/.study.lock``, held by the runner and every stage process it
starts: a second runner is refused while any of them lives). The scheduling loop is single-threaded and polls
its stage processes; a finished training's evaluation goes first in the queue. A stage that fails is recorded
(``<runs>/.study/state.json``: its status and log) and the others go on; a stage stopped by a signal stops the
runner, which passes SIGTERM / SIGINT on to every stage (trainings write last.pt at their step, evaluations
keep their journals), so a rerun continues where it stopped and never redoes a finished job.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from maeact.data.atomic import write_atomic
from maeact.study.executors import Executor, Handle
from maeact.study.jobs import STOP_CODES, is_done
from maeact.study.manifest import Job, Study
from maeact.study.worker import StageTask

LOCK_NAME = ".study.lock"


def state_dir(study: Study) -> Path:
    return study.runs_root / ".study"


def read_state(study: Study) -> dict:
    path = state_dir(study) / "state.json"
    try:
        return json.loads(path.read_text()) if path.is_file() else {}
    except json.JSONDecodeError:
        return {}


def _write_json(path: Path, data: dict) -> None:
    write_atomic(path, lambda p: p.write_text(json.dumps(data, indent=1) + "\n"))


def runner_info(study: Study) -> dict | None:
    """The running runner's pid, host and start time, or None when no process holds the study's lock."""
    lock = study.runs_root / LOCK_NAME
    if not lock.is_file():
        return None
    with open(lock) as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            path = state_dir(study) / "runner.json"
            return json.loads(path.read_text()) if path.is_file() else {"pid": None}
        fcntl.flock(f, fcntl.LOCK_UN)
    return None


class StudyLock:
    """The study's one-runner lock; its file descriptor is inherited by the stage processes."""

    def __init__(self, study: Study) -> None:
        study.runs_root.mkdir(parents=True, exist_ok=True)
        self.fd = os.open(study.runs_root / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            info = runner_info(study) or {}
            who = f"pid {info.get('pid')} on {info.get('host')}, started {info.get('started')}" if info else "?"
            raise RuntimeError(
                f"study {study.name} is already being run ({who}), or its jobs still stop; "
                f"`maeact study status {study.folder}` shows it, `maeact study stop {study.folder}` stops it"
            ) from None
        _write_json(state_dir(study) / "runner.json", {"pid": os.getpid(), "host": socket.gethostname(),
                                                       "started": time.strftime("%Y-%m-%d %H:%M:%S")})  # fmt: skip

    def release(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)  # the lock goes with the last descriptor: stage processes still alive keep it
            self.fd = -1

    def __enter__(self) -> StudyLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


@dataclass
class Running:
    task: StageTask
    handle: Handle
    started: float


def select_jobs(study: Study, only: Iterable[str] = (), seeds: Iterable[int] | None = None) -> list[Job]:
    """The study's jobs, restricted to some rows (``--only``) and training seeds (``--seeds``)."""
    only = list(only)
    unknown = sorted(set(only) - set(study.config.rows))
    if unknown:
        raise ValueError(f"--only names no row of {study.name}: {', '.join(unknown)} (rows: "
                         f"{', '.join(study.config.rows)})")  # fmt: skip
    seeds = None if seeds is None else set(seeds)
    return [j for j in study.jobs if (not only or j.row in only) and (seeds is None or j.seed in seeds)]


def collect_missing(study: Study, jobs: list[Job], workers_env: dict | None = None) -> None:
    """``maeact collect`` each task the selected jobs train on whose dataset is not complete yet (it resumes:
    episodes already there are kept); a complete one is checked in-process, without starting a collection."""
    from maeact.data.collect import collected

    needed: dict[str, list[str]] = {}
    for job in jobs:
        if not is_done(job):
            needed.setdefault(job.dataset, [])
            needed[job.dataset] += [t for t in job.tasks if t not in needed[job.dataset]]
    for name, tasks in needed.items():
        spec = study.config.data[name]
        for task in tasks:
            out = Path(spec.root) / f"sim_{task}_scripted"
            size = {"image_size": tuple(spec.image_size)} if spec.image_size else {}
            if collected(task, spec.episodes, out, cameras=spec.cameras, seed=spec.seed, shadows=spec.shadows,
                         multisample=spec.multisample, **size):  # fmt: skip
                print(f"data {task}: {spec.episodes} episodes in {out}", flush=True)
                continue
            cmd = [sys.executable, "-m", "maeact.cli", "collect", "--task", task, "--episodes", str(spec.episodes),
                   "--seed", str(spec.seed), "--cameras", ",".join(spec.cameras), "--workers", str(spec.workers),
                   "--multisample", str(spec.multisample), "--out", str(out)]  # fmt: skip
            cmd += ["--image-size", "x".join(map(str, spec.image_size))] if spec.image_size else []
            cmd += [] if spec.shadows else ["--no-shadows"]
            print(f"collect {task} ({spec.episodes} episodes) -> {out}", flush=True)
            code = subprocess.call(cmd, env=workers_env)
            if code != 0:
                raise RuntimeError(f"collecting {task} into {out} failed with status {code}; fix it and rerun "
                                   "`maeact study run` (collection resumes)")  # fmt: skip


def run_study(study: Study, executor: Executor, *, only: Iterable[str] = (), seeds: Iterable[int] | None = None,
              command: str = "maeact study run", poll_s: float = 0.5) -> int:  # fmt: skip
    """Run every selected job's stages not yet done; returns 0, 130 / 143 when stopped by a signal, or 1 when a
    stage failed (the others still ran)."""
    with StudyLock(study) as lock:
        return _run_locked(study, executor, lock, only, seeds, command, poll_s)


def _run_locked(study: Study, executor: Executor, lock: StudyLock, only: Iterable[str], seeds: Iterable[int] | None,
                command: str, poll_s: float) -> int:  # fmt: skip
    jobs = select_jobs(study, only, seeds)
    todo = [j for j in jobs if not is_done(j)]
    print(f"study {study.name}: {len(jobs) - len(todo)} of {len(jobs)} jobs done, {len(todo)} to run "
          f"({executor.describe()})", flush=True)  # fmt: skip
    if not todo:
        return 0
    collect_missing(study, todo)
    logs = state_dir(study) / "logs"
    protocol = study.config.protocol.report
    queue = deque(StageTask(j, "train", protocol, str(logs), command) for j in todo)
    running: list[Running] = []
    state = read_state(study)
    stop = {"signal": 0}
    failed = 0

    def on_signal(signum, _frame) -> None:
        if stop["signal"]:
            return
        stop["signal"] = signum
        print(f"stopping: {signal.Signals(signum).name} passed on to {len(running)} running stage(s)", flush=True)
        for r in running:
            r.handle.signal(signal.SIGTERM)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)
                if signal.getsignal(s) is not signal.SIG_IGN}  # fmt: skip
    try:
        while queue or running:
            while queue and len(running) < executor.slots and not stop["signal"]:
                task = queue.popleft()
                state.pop(task.job.key, None)
                _write_json(state_dir(study) / "state.json", state)
                running.append(Running(task, executor.start(task, lock.fd), time.time()))
                print(f"start  {task.job.key} {task.stage}", flush=True)
            if stop["signal"] and not running:
                break
            time.sleep(poll_s)
            for r in list(running):
                code = r.handle.poll()
                if code is None:
                    continue
                running.remove(r)
                took = time.time() - r.started
                key, stage = r.task.job.key, r.task.stage
                if code == 0:
                    print(f"done   {key} {stage} in {took:.0f} s", flush=True)
                    if stage == "train":
                        queue.appendleft(StageTask(r.task.job, "evaluate", protocol, str(logs), command))
                elif code in STOP_CODES:
                    print(f"stopped {key} {stage} (status {code}); a rerun resumes it", flush=True)
                    stop["signal"] = stop["signal"] or signal.SIGTERM
                    for other in running:
                        other.handle.signal(signal.SIGTERM)
                else:
                    failed += 1
                    log = r.handle.log_hint()
                    state[key] = {"state": "failed", "stage": stage, "exit": code, "log": log,
                                  "time": time.strftime("%Y-%m-%d %H:%M:%S")}  # fmt: skip
                    _write_json(state_dir(study) / "state.json", state)
                    print(f"FAILED {key} {stage} (status {code}); log: {log}; the other jobs go on", flush=True)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if stop["signal"]:
        return 130 if stop["signal"] == signal.SIGINT else 143
    done = sum(is_done(j) for j in jobs)
    print(f"study {study.name}: {done} of {len(jobs)} jobs done" + (f", {failed} failed" if failed else ""),
          flush=True)  # fmt: skip
    return 1 if failed else 0
