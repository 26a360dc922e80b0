"""The episode journal: an evaluation killed half-way (a session's end, kill -9) resumes where it stopped.

Image-policy evaluations run for hours on a CPU (100 episodes per task and mode at ~20 s an episode), longer than
many sessions last. Every finished episode is appended to ``<out>/episodes.journal.jsonl`` as one JSON line, with
the job that produced it; a rerun of the same evaluation into the same folder keeps the journalled episodes of
its own jobs and runs only the rest. Rollouts are deterministic (`maeact.evaluation.rollout`), so the resumed
report equals an uninterrupted one. The journal is removed once ``eval.json`` is written.

Trust rules: the first line names the checkpoint's sha256 and the protocol's hash (`EvalProtocol.digest`), and a
journal of another checkpoint or protocol (another lockstep group size G among them) is ignored (and replaced); a
journal written before headers named the protocol is trusted only at G = 1 (its episodes were played alone). A
lockstep group is the unit: its episodes are appended together, and a group is reused only when every one of its
episodes is in the journal (`maeact.evaluation.driver`). An episode is reused only for a job equal in every field
(task, seed, episode, mode, render size, shadows, multisampling, episode length, precision); a line torn by a
kill is dropped. Recorded episodes always rerun (their frames are not journalled).

The header also counts the evaluation's episodes and each line carries the time it finished, so `maeact status`
can say how far a running evaluation is and when it will end (`maeact.evaluation.progress`).
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Iterator
from dataclasses import asdict
from pathlib import Path

from maeact.data.atomic import try_exclusive_lock, write_atomic
from maeact.evaluation.progress import JOURNAL_NAME, json_object
from maeact.evaluation.report import episode_record
from maeact.evaluation.rollout import EpisodeJob, EpisodeResult


class EvaluationFolderBusy(RuntimeError):
    """Another evaluation is writing into the folder: a second journal would replace the first's."""


@contextlib.contextmanager
def exclusive_folder(folder: str | Path) -> Iterator[None]:
    """One evaluation writing into ``folder`` at a time: an ``fcntl`` lock on the folder itself (no file is
    added to it; the kernel releases it however the process ends). A second one gets a one-line error."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder, os.O_RDONLY)
    try:
        if not try_exclusive_lock(fd):
            raise EvaluationFolderBusy(
                f"another evaluation is writing into {folder} (its episode journal); wait for it to finish, or "
                "give this one another --out"
            )
        yield
    finally:
        os.close(fd)


def job_key(job: EpisodeJob) -> str:
    """What makes two jobs the same episode (the checkpoint is the journal's, the record flags change nothing)."""
    skip = ("ckpt", "record", "record_frames")
    return json.dumps({k: v for k, v in asdict(job).items() if k not in skip}, sort_keys=True)


class EpisodeJournal:
    """Append-only record of one evaluation's finished episodes (see the module docstring)."""

    def __init__(self, folder: str | Path, checkpoint_sha256: str, protocol: str | None = None, group: int = 1) -> None:
        self.path = Path(folder) / JOURNAL_NAME
        self.checkpoint_sha256 = checkpoint_sha256
        self.protocol, self.group = protocol, group
        """The protocol's hash and lockstep group size G this journal is of."""
        self._file = None

    def load(self) -> dict[str, EpisodeResult]:
        """Journalled results of this checkpoint, by :func:`job_key`; empty when there is no usable journal."""
        if not self.path.is_file():
            return {}
        lines = self.path.read_text().splitlines()
        header = json_object(lines[0]) if lines else None
        if header is None or header.get("checkpoint_sha256") != self.checkpoint_sha256:
            return {}
        if self.protocol is not None and header.get("protocol", self.protocol) != self.protocol:
            return {}
        if header.get("group", 1) != self.group:
            return {}
        done: dict[str, EpisodeResult] = {}
        for line in lines[1:]:
            entry = json_object(line)
            try:
                done[entry["job"]] = EpisodeResult(**entry["result"])  # type: ignore[index]
            except (KeyError, TypeError):
                continue  # the line a kill tore in half: that episode runs again
        return done

    def open(self, kept: dict[str, EpisodeResult], total: int | None = None) -> None:
        """Start writing: the header (with the evaluation's ``total`` episodes, where known) and the episodes kept
        from an earlier run (drops what was not kept; they keep no finishing time, they were not run now)."""
        header = {"checkpoint_sha256": self.checkpoint_sha256} | ({"episodes": total} if total is not None else {})
        if self.protocol is not None:
            header |= {"protocol": self.protocol, "group": self.group}
        header["opened"] = time.time()  # the clock of this launch's rate (`maeact.evaluation.progress`)
        text = json.dumps(header) + "\n" + "".join(_line(key, result, None) for key, result in kept.items())
        write_atomic(self.path, lambda p: p.write_text(text))
        self._file = open(self.path, "a")  # noqa: SIM115 - held open across episodes, closed by close()

    def append(self, key: str, result: EpisodeResult) -> None:
        self.append_group([(key, result)])

    def append_group(self, entries: list[tuple[str, EpisodeResult]]) -> None:
        """A finished group's episodes, in one write and one fsync (the unit a rerun reuses or redoes)."""
        assert self._file is not None, "open() the journal first"
        now = time.time()
        self._file.write("".join(_line(key, result, now) for key, result in entries))
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self, *, remove: bool) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        if remove:
            self.path.unlink(missing_ok=True)


def _line(key: str, result: EpisodeResult, finished: float | None) -> str:
    entry = {"job": key, "result": episode_record(result)} | ({"time": finished} if finished is not None else {})
    return json.dumps(entry) + "\n"
