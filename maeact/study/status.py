"""``maeact study status``: each job's state from the runs' own files, as ``maeact status`` reads a run.

done (its results in the study folder), failed (the runner's record: stage, status, log), training (step k of
n, time left), evaluating (episodes i of n), stopped (a run folder no process works in, at its training's last
logged step or, trained, its interrupted evaluation's episodes: a rerun resumes it) or queued (nothing yet).
"""

from __future__ import annotations

import json
from pathlib import Path

from maeact.status import duration, run_status
from maeact.study.jobs import TIMING_NAME, is_done
from maeact.study.manifest import Job, Study
from maeact.study.runner import read_state, runner_info


def _done_line(job: Job) -> str:
    dest = Path(job.result_dir)
    timing = json.loads((dest / TIMING_NAME).read_text())
    report = json.loads((dest / "eval.json").read_text()) if (dest / "eval.json").is_file() else {}
    cells = []
    for task, modes in (report.get("summary") or {}).items():
        te = (modes.get("te") or {}).get("success", {}).get("mean")
        cells.append(f"{task} {te:.2f}" if te is not None else task)
    took = [f"train {duration(timing['train_s'])}" if timing.get("train_s") else "",
            f"eval {duration(timing['eval_s'])}" if timing.get("eval_s") else ""]  # fmt: skip
    took = ", ".join(t for t in took if t)
    return f"done       step {report.get('checkpoint_step', '?')}: {', '.join(cells)} (TE){'; ' + took if took else ''}"


def job_line(job: Job, state: dict) -> str:
    """One line: the job's state and its progress."""
    if is_done(job):
        return _done_line(job)
    record = state.get(job.key)
    if record and record.get("state") == "failed":
        return (
            f"failed     {record['stage']} exited with status {record['exit']} ({record['time']}); log {record['log']}"
        )
    run = Path(job.run_dir)
    if not (run / "config.yaml").is_file():
        return "queued"
    status = run_status(run)
    evaluating = [e for e in status.evaluations if e.running and e.progress is not None]
    if evaluating:
        p = evaluating[0].progress
        left = f", ~{duration(p.eta_s)} left" if p.eta_s is not None else ""
        return f"evaluating {evaluating[0].folder}: {p.done} / {p.total or '?'} episodes{left}"
    if status.training:
        step = status.step or 0
        left = f", ~{duration(status.train_left_s)} left" if status.train_left_s is not None else ""
        return f"training   step {step} / {status.steps}{left}"
    interrupted = [e for e in status.evaluations if e.progress is not None]  # journalled, no process in it
    if interrupted and status.trained:
        p = interrupted[0].progress
        where = f"evaluating {interrupted[0].folder}: {p.done} / {p.total or '?'} episodes"
    else:
        where = f"at step {status.step} / {status.steps}" if status.step is not None else "before its first step"
    return f"stopped    {where} (no process works in it: `maeact study run` resumes it)"


def study_status(study: Study) -> str:
    state = read_state(study)
    info = runner_info(study)
    head = (f"study {study.name}: running (pid {info.get('pid')} on {info.get('host')}, since {info.get('started')})"
            if info else f"study {study.name}: not running")  # fmt: skip
    jobs = list(study.jobs)
    done = sum(is_done(j) for j in jobs)
    lines = [f"{head}; {done} of {len(jobs)} jobs done"]
    width = max(len(j.key) for j in jobs)
    for job in jobs:
        lines.append(f"  {job.key:<{width}}  {job_line(job, state)}")
    return "\n".join(lines)
