"""One training process per run folder: ``<out>/.lock``, held for the whole run.

Two launches into one folder (a study queue started twice, a resume typed while the first run still trains)
would sweep each other's half-written checkpoints and interleave two runs' steps in one ``last.pt``. The lock is
an ``fcntl`` lock, so the kernel releases it however the process ends (kill -9 included) and a stale file never
blocks a resume; the file keeps the holder's pid for the message.
"""

from __future__ import annotations

import os
from pathlib import Path

from maeact.data.atomic import try_exclusive_lock
from maeact.training.resume import RunFolderError

LOCK_NAME = ".lock"


class RunFolderLock:
    """Exclusive, non-blocking: :meth:`acquire` raises a one-line :class:`RunFolderError` when another process
    trains into the folder."""

    def __init__(self, folder: str | Path) -> None:
        self.path = Path(folder) / LOCK_NAME
        self._fd: int | None = None

    def acquire(self) -> RunFolderLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        if not try_exclusive_lock(fd):
            holder = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise RunFolderError(
                f"run folder {self.path.parent} is being trained by another process (pid {holder}); wait for it, "
                f"stop it (kill -TERM {holder} writes last.pt and stops it), or train into another out= folder"
            )
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases the lock; the file stays (removing it would race)
            self._fd = None
