"""One ``.rrd`` file grown a segment at a time, so that whatever kills its writer leaves a complete recording.

rerun's own reader (``rerun.chunk.RrdReader``) reads a file that ends in its footer: it refuses a truncated tail
(what a killed ``rr.save`` stream leaves) and two complete recordings' bytes written one after the other (what
appending would leave). So a long recording is never streamed into its file: each segment is a complete rrd of
its own (a `rerun.BinaryStream` read: header, messages, footer); the file's recording and the segment's are
written as one (rerun's chunk streams, ``write_rrd``), ``rerun rrd merge`` adds the one blueprint (an older
file's is dropped: the viewer would pick any of several), and the result replaces the file. The file is always
the last complete merge; a kill loses at most the segment being merged.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from maeact.data.atomic import atomic_path


def rerun_cli() -> list[str]:
    """The command of the ``rerun`` binary that rerun-sdk installs (its Python launcher if the binary moved)."""
    import rerun_cli as package

    exe = Path(package.__file__).parent / "rerun"
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "rerun_cli"]


def recording_id(path: str | Path) -> str | None:
    """The recording id of an existing ``.rrd`` (None: there is no such file), so a resumed writer continues it."""
    path = Path(path)
    if not path.is_file():
        return None
    found = rr.chunk.RrdReader(path).recordings()
    return found[0].recording_id if found else None


def append_segment(
    path: str | Path, segment: bytes | None, blueprint: rrb.Blueprint, *, application_id: str, recording: str
) -> None:
    """Make ``path`` its own recording plus ``segment``'s (a complete rrd) with ``blueprint``, atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _temp(path, segment or b"") as seg, _temp(path) as data, _temp(path) as layout:
        readers = [rr.chunk.RrdReader(p) for p in (path, seg) if p.is_file() and p.stat().st_size]
        sources = [r.stream() for r in readers if r.recordings()]  # (a segment may hold only a blueprint)
        rr.chunk.LazyChunkStream.merge(*sources).write_rrd(data, application_id=application_id, recording_id=recording)
        blueprint.save(application_id, layout)
        with atomic_path(path) as tmp:
            tmp.unlink()  # rerun writes the merge itself
            done = subprocess.run([*rerun_cli(), "rrd", "merge", str(data), str(layout), "-o", str(tmp)],
                                  capture_output=True, text=True, check=False)  # fmt: skip
            if done.returncode != 0 or not tmp.is_file():
                tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
                raise RuntimeError(f"rerun rrd merge into {path} failed (exit {done.returncode}): {tail[0]}")


@contextmanager
def _temp(beside: Path, content: bytes | None = None) -> Iterator[Path]:
    """A temporary file next to ``beside`` (named so that opening the run folder sweeps a killed one's)."""
    fd, name = tempfile.mkstemp(prefix=f".{beside.name}.", suffix=".tmp", dir=beside.parent)
    with os.fdopen(fd, "wb") as f:
        f.write(content or b"")
    try:
        yield Path(name)
    finally:
        Path(name).unlink(missing_ok=True)
