"""Reading a saved ``.rrd`` back (tests, `viz/task_probs.py`).

rerun 0.41 has no ``rerun.dataframe`` module any more, and its DataFusion reader (``ChunkStore.reader``) needs
the optional ``datafusion`` package; `Recording` reads through the chunk API (``rerun.chunk.RrdReader``),
which needs only pyarrow.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr

from maeact.recording.blueprint import JOINT_NAMES, episode_prefix


class Recording:
    """A saved ``.rrd`` read back through rerun's chunk API (chunks load lazily, only for the entity asked for).

    Examples:
        >>> import tempfile
        >>> from maeact.recording import EpisodeRecorder
        >>> out = Path(tempfile.mkdtemp()) / "r.rrd"
        >>> with EpisodeRecorder(out) as rec:
        ...     _ = rec.begin_episode(task="insertion")
        ...     rec.log_step(0, qpos=np.arange(14), reward=1)
        >>> rec = Recording(out)
        >>> rec.scalars("episode_0/qpos/left_shoulder")[1].tolist(), rec.metadata(0)["task"]
        ([1.0], 'insertion')
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"recording {self.path} does not exist; write one with `maeact view` or eval")
        self._reader = rr.chunk.RrdReader(self.path)
        self._store = self._reader.store()

    def entities(self) -> dict[str, int]:
        """Entity path (no leading slash) -> number of rows on the ``step`` timeline (reads every chunk)."""
        rows: dict[str, int] = {}
        for chunk in self._store.stream().filter(has_timeline="step"):
            path = chunk.entity_path.lstrip("/")
            rows[path] = rows.get(path, 0) + chunk.num_rows
        return rows

    def episodes(self) -> list[int]:
        """Episode indices k present (``episode_<k>/...``)."""
        found = {int(p.split("/")[0].removeprefix("episode_")) for p in self.entities() if p.startswith("episode_")}
        return sorted(found)

    def column(self, entity: str, component: str) -> tuple[np.ndarray, list]:
        """(steps, values) of one component (e.g. ``"Scalars:scalars"``) of one entity, ordered by step."""
        steps: list[int] = []
        values: list = []
        for batch in self._batches(entity, has_timeline="step"):
            if component not in batch.schema.names:
                continue
            steps.extend(batch.column("step").to_pylist())
            values.extend(batch.column(component).to_pylist())
        order = np.argsort(np.asarray(steps, dtype=np.int64), kind="stable")
        return np.asarray(steps, dtype=np.int64)[order], [values[i] for i in order]

    def scalars(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        """(steps, values) of a `rr.Scalars` entity such as ``episode_0/qpos/left_waist``."""
        steps, values = self.column(entity, "Scalars:scalars")
        return steps, np.asarray([v[0] for v in values], dtype=np.float64)

    def task_probs(self, episode: int = 0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(steps, task name -> probabilities) of one episode; empty when none were logged."""
        prefix = f"{episode_prefix(episode)}/task_probs/"
        names = sorted(p.removeprefix(prefix) for p in self.entities() if p.startswith(prefix))
        series = {name: self.scalars(prefix + name) for name in names}
        steps = next(iter(series.values()))[0] if series else np.zeros(0, dtype=np.int64)
        return steps, {name: values for name, (_, values) in series.items()}

    def action_chunk(self, episode: int, step: int) -> np.ndarray:
        """The (C, 14) chunk predicted at `step` (rows: steps ``step .. step + C - 1``)."""
        cols = []
        for name in JOINT_NAMES:
            steps, charts = self.column(f"{episode_prefix(episode)}/action_chunk/{name}", "BarChart:values")
            hits = [c for s, c in zip(steps, charts, strict=True) if s == step]
            if not hits:
                raise KeyError(f"{self.path}: no action chunk at step {step} of episode {episode}")
            cols.append(hits[-1][0]["buffer"])
        return np.asarray(cols, dtype=np.float32).T

    def metadata(self, episode: int = 0) -> dict[str, Any]:
        """The static metadata of one episode (task, seed, success, ...)."""
        meta: dict[str, Any] = {}
        for batch in self._batches(f"{episode_prefix(episode)}/meta", is_static=True):
            for name in batch.schema.names:
                if not name.startswith(("rerun.", "TextDocument:")):
                    meta[name] = batch.column(name).to_pylist()[-1][0]
        return meta

    def blueprint_names(self) -> list[str]:
        """Display names of the views and containers in the recording's blueprint."""
        names: list[str] = []
        for store in self._reader.blueprints():
            for chunk in rr.chunk.RrdReader(self.path).stream(store=store):
                batch = chunk.to_record_batch()
                for col in batch.schema.names:
                    if col.endswith(":display_name"):
                        names.extend(v[0] for v in batch.column(col).to_pylist() if v)
        return names

    def _batches(self, entity: str, **where: Any) -> Iterator[pa.RecordBatch]:
        for chunk in self._store.stream().filter(content=f"/{entity.lstrip('/')}", **where):
            yield chunk.to_record_batch()
