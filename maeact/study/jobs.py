"""One study job (a recipe x training seed) in stages: ``train`` (``maeact train``, resumed from ``last.pt``) and
``evaluate`` (``maeact eval`` of the reported checkpoints, resumed from their episode journals, then the results
copied into the study folder). Each stage is a process of its own, so a job stopped anywhere (SIGTERM from
``maeact study stop``, a scheduler's preemption, the runner killed) resumes with the same code paths as any run.

A job's results (``<study>/<unit>/seed<k>/``) are the ``eval.json`` of the first reported checkpoint (every
episode, its protocol and summary: ``maeact study report`` makes the tables), ``last/eval.json`` for last.pt where
it is another step, ``oracle/eval.json`` for a ``task_oracle`` row (that checkpoint with ``--task-oracle``), the
run's ``config.yaml``, ONE ``metrics.csv`` and ``timing.json``, written last: a job is
done exactly when its ``timing.json`` exists (and a ``task_oracle`` row's ``oracle/eval.json``).
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path

from omegaconf import OmegaConf

from maeact.analysis.metrics import load_metrics, write_metrics_file
from maeact.data.atomic import write_atomic
from maeact.study.manifest import Job, ReportSpec

TIMING_NAME = "timing.json"
STAGES = ("train", "evaluate")
STOP_CODES = (130, 143, -signal.SIGTERM, -signal.SIGINT)
"""Exit statuses of a stage stopped by a signal (it wrote last.pt / kept its journal): the job stops, not fails."""


class StageFailed(RuntimeError):
    """A stage's process exited non-zero; the message names the job, the stage, the status and the log."""

    def __init__(self, job: Job, stage: str, code: int, log: Path) -> None:
        super().__init__(f"{job.key}: {stage} exited with status {code}; see {log}")
        self.stage, self.code, self.log = stage, code, log


class StageStopped(RuntimeError):
    """A stage stopped by a signal: its progress is kept and a rerun resumes it."""


def is_done(job: Job) -> bool:
    """Its timing record exists (written last), and a ``task_oracle`` row's oracle evaluation too (a row given
    ``task_oracle`` after its jobs ran gets the oracle evaluation on the next ``maeact study run``)."""
    dest = Path(job.result_dir)
    return (dest / TIMING_NAME).is_file() and (not job.task_oracle or (dest / "oracle" / "eval.json").is_file())


def die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Linux: SIGTERM this process when its parent dies (a runner killed with SIGKILL), so a training writes
    last.pt and stops instead of running on, orphaned, holding its folder's lock."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


Spawn = Callable[[list[str], dict, Path], int]
"""Runs a command with an environment, its output into a log file; returns its exit status."""


def spawn_process(cmd: list[str], env: dict, log: Path) -> int:
    """Run ``cmd`` to its end, its output appended to ``log``. A SIGTERM or SIGINT this process gets while it
    waits is passed on to the child (a training writes last.pt at its step), whose status is then returned.
    Single-threaded callers only (``preexec_fn``)."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "ab") as out:
        out.write(f"\n$ {' '.join(cmd)}   # {time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode())
        out.flush()
        proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                preexec_fn=die_with_parent if sys.platform == "linux" else None)  # fmt: skip
        previous = {}

        def forward(signum, _frame) -> None:
            proc.send_signal(signum)

        for signum in (signal.SIGTERM, signal.SIGINT):
            if signal.getsignal(signum) is not signal.SIG_IGN:
                previous[signum] = signal.signal(signum, forward)
        try:
            return proc.wait()
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)


def _env(job: Job) -> dict:
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS=str(job.threads), MKL_NUM_THREADS=str(job.threads))
    return env


def _maeact(*args: str) -> list[str]:
    return [sys.executable, "-m", "maeact.cli", *args]


def log_path(job: Job, stage: str, logs: Path) -> Path:
    return logs / f"{job.unit}_seed{job.seed}.{stage}.log"


def _run(job: Job, stage: str, cmd: list[str], logs: Path, spawn: Spawn, clock: str) -> None:
    """One launch of a stage; its wall time is added to the run's ``clock`` entry whether it finishes, fails or is
    stopped (a stopped training resumes from last.pt, a stopped evaluation from its journal: nothing is replayed)."""
    log = log_path(job, stage, logs)
    t0 = time.time()
    try:
        code = spawn(cmd, _env(job), log)
    finally:
        if Path(job.run_dir).is_dir():  # a training that failed before its first file has no run folder
            _add_clock(Path(job.run_dir), clock, time.time() - t0)
    if code in STOP_CODES:
        raise StageStopped(f"{job.key}: {stage} stopped by a signal (status {code}); a rerun resumes it")
    if code != 0:
        raise StageFailed(job, stage, code, log)


def train_stage(job: Job, logs: Path, spawn: Spawn = spawn_process) -> None:
    """``maeact train`` into the job's run folder: from scratch, or resumed from its last.pt (a no-op for a
    finished run)."""
    run = Path(job.run_dir)
    resume = "true" if (run / "last.pt").is_file() else "false"
    cmd = _maeact("train", f"recipe={job.recipe}", f"out={run}", f"train.seed={job.seed}", f"resume={resume}",
                  *job.overrides)  # fmt: skip
    _run(job, "train", cmd, logs, spawn, "train_stage_s")  # start-up, stops and the final rollout included


def _newer(report: Path, ckpt: Path) -> bool:
    return report.is_file() and report.stat().st_mtime >= ckpt.stat().st_mtime


def _clock(run: Path) -> dict:
    path = run / ".study_clock.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def _add_clock(run: Path, key: str, seconds: float) -> None:
    """A stage's wall time summed over every launch (a resumed one's too)."""
    clock = _clock(run)
    clock[key] = clock.get(key, 0.0) + seconds
    write_atomic(run / ".study_clock.json", lambda p: p.write_text(json.dumps(clock)))


def _evaluate(job: Job, ckpt: Path, out: Path, te: str, protocol: ReportSpec, logs: Path, spawn: Spawn,
              stage: str, *extra: str) -> None:  # fmt: skip
    if _newer(out / "eval.json", ckpt):
        return
    cmd = _maeact("eval", "--ckpt", str(ckpt), "--episodes", str(protocol.episodes), "--seeds",
                  str(protocol.seed_groups), "--temporal-ensemble", te, "--workers", str(protocol.workers),
                  "--out", str(out), *extra)  # fmt: skip
    cmd += ["--max-steps", str(protocol.max_steps)] if protocol.max_steps else []
    cmd += ["--group", str(protocol.group)]
    _run(job, stage, cmd, logs, spawn, f"{stage}_s")


def _copy_atomic(src: Path, dest: Path) -> None:
    write_atomic(dest, lambda p: shutil.copyfile(src, p))


def evaluate_stage(job: Job, protocol: ReportSpec, logs: Path, spawn: Spawn = spawn_process,
                   command: str = "maeact study run") -> None:  # fmt: skip
    """Evaluate the reported checkpoints (each resumed from its journal) and copy the results into the study."""
    run, dest = Path(job.run_dir), Path(job.result_dir)
    first = run / f"{job.checkpoints[0]}.pt"
    if not first.is_file():
        raise FileNotFoundError(f"{job.key}: {first} does not exist (was the recipe trained with selection "
                                "rollouts, train.eval_every > 0? else report best or last)")  # fmt: skip
    _evaluate(job, first, run / "eval", protocol.temporal_ensemble, protocol, logs, spawn, "eval")
    selected = json.loads((run / "eval" / "eval.json").read_text()).get("checkpoint_step")
    final = OmegaConf.load(run / "config.yaml").train.steps
    more = []  # (result subfolder, checkpoint, modes, flags): evaluated into eval_<sub>/, copied to <sub>/
    if "last" in job.checkpoints[1:] and selected != final:
        more.append(("last", run / "last.pt", protocol.last_temporal_ensemble, ()))
    if job.task_oracle:  # the same checkpoint and episodes, the true task routing the decoder
        more.append(("oracle", first, protocol.oracle_temporal_ensemble, ("--task-oracle",)))
    for sub, ckpt, te, flags in more:
        _evaluate(job, ckpt, run / f"eval_{sub}", te, protocol, logs, spawn, f"eval_{sub}", *flags)
    _copy_atomic(run / "eval" / "eval.json", dest / "eval.json")
    for sub, *_ in more:
        _copy_atomic(run / f"eval_{sub}" / "eval.json", dest / sub / "eval.json")
    _copy_atomic(run / "config.yaml", dest / "config.yaml")
    write_metrics_file(run, dest)
    write_timing(job, protocol, dest, command, selected, final)


def write_timing(job: Job, protocol: ReportSpec, dest: Path, command: str, selected, final) -> Path:
    """The job's timing record, last of its results (its presence marks the job done)."""
    wall = load_metrics(Path(job.run_dir)).get("train/wall_s", [])
    clock = _clock(Path(job.run_dir))
    record = {
        "recipe": job.recipe_name,
        "seed": job.seed,
        "overrides": list(job.overrides),
        "train_s": round(wall[-1][1]) if wall else None,
        "train_clock": "run" if wall else "unknown",
        "train_stage_s": round(clock["train_stage_s"]) if "train_stage_s" in clock else None,
        "eval_s": round(clock.get("eval_s", 0.0)),
        "eval_last_s": round(clock["eval_last_s"]) if "eval_last_s" in clock else None,
        "eval_oracle_s": round(clock["eval_oracle_s"]) if "eval_oracle_s" in clock else None,
        "eval_workers": protocol.workers,
        "threads": job.threads,
        "precision": job.precision,
        "selected_step": selected,
        "final_step": final,
        "protocol": asdict(protocol),
        "command": command,
    }
    path = dest / TIMING_NAME
    write_atomic(path, lambda p: p.write_text(json.dumps(record, indent=1) + "\n"))
    return path


def run_stage(job: Job, stage: str, protocol: ReportSpec, logs: Path, spawn: Spawn = spawn_process,
              command: str = "maeact study run") -> None:  # fmt: skip
    protocol = replace(protocol, group=job.group) if job.group is not None else protocol
    if stage == "train":
        train_stage(job, logs, spawn)
    elif stage == "evaluate":
        evaluate_stage(job, protocol, logs, spawn, command)
    else:
        raise ValueError(f"unknown stage {stage!r} (one of {', '.join(STAGES)})")
