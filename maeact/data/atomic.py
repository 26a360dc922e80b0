"""Atomic file writes: a crash never leaves a half-written episode, checkpoint or metadata file behind."""

from __future__ import annotations

import fcntl
import json
import os
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from fnmatch import fnmatch
from pathlib import Path
from typing import Any


def _slow_write_s(name: str) -> float:
    """Seconds the atomic write of a file called ``name`` waits before its rename: a test hook that widens the
    window of a kill. ``MAEACT_TEST_SLOW_WRITE_S`` sets it, ``MAEACT_TEST_SLOW_WRITE_GLOB`` (a name pattern)
    limits it to the file a test kills inside; read at each write, since a test's process may be forked from one
    that imported this module before the test set them."""
    seconds = float(os.environ.get("MAEACT_TEST_SLOW_WRITE_S", "0") or 0)
    return seconds if seconds and fnmatch(name, os.environ.get("MAEACT_TEST_SLOW_WRITE_GLOB", "") or "*") else 0.0


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to `path`; rename it onto `path` only if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    tmp_path.chmod(0o666 & ~umask)  # mkstemp makes it private; the final file gets the usual permissions
    try:
        yield tmp_path
        if delay := _slow_write_s(path.name):
            time.sleep(delay)
        os.replace(tmp_path, path)
    finally:
        tmp_path.unlink(missing_ok=True)


def write_atomic(path: str | Path, write: Callable[[Path], Any]) -> None:
    """Call `write(tmp_path)` and move the result onto `path`."""
    with atomic_path(path) as tmp:
        write(tmp)


def write_json(path: str | Path, data: Any) -> None:
    write_atomic(path, lambda p: p.write_text(json.dumps(data, indent=2) + "\n"))


def sweep_temp_files(folder: str | Path, extra: tuple[str, ...] = ()) -> list[Path]:
    """Remove what interrupted atomic writes left in `folder` (``.<name>.*.tmp``; kill -9 skips every
    ``finally``); returns the removed paths. Call it when a folder is opened for writing."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    leftovers = [p for p in folder.glob(".*.tmp") if p.is_file()]
    leftovers += [folder / name for name in extra if (folder / name).is_file()]
    for p in leftovers:
        p.unlink(missing_ok=True)
    return leftovers


def try_exclusive_lock(fd: int) -> bool:
    """Take an exclusive ``fcntl`` lock on the open descriptor `fd` without waiting: False when another process
    holds it. The kernel frees it when the descriptor closes, however the process ends (kill -9 included), so a
    stale lock never blocks a resume."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


def lock_held(path: str | Path) -> bool:
    """Whether a process holds an exclusive lock on ``path`` (a file or a folder) as :func:`try_exclusive_lock`
    takes them: a run's ``.lock`` while it trains, an evaluation's ``--out`` folder while it evaluates. False when
    the path does not exist. The probe holds the lock for an instant."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except (FileNotFoundError, NotADirectoryError):
        return False
    try:
        return not try_exclusive_lock(fd)
    finally:
        os.close(fd)  # frees the probe's lock
