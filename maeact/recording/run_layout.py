"""What a training run's recording holds (selection steps, tasks, cameras, metrics) and its blueprint.

Entity paths (``<n>`` a training step, ``<task>`` a task name, ``<joint>`` one of `JOINT_NAMES`):

==============================================  =============================================================
``metrics/<split>/<name>``                       a scalar the run logs (``train/total_loss``, ``val/...``,
                                                 ``eval/success_<task>``, ...), on ``train_step`` only
``selection/step_<n>/<task>/qpos/<joint>``       the first selection episode of ``task`` at step n: measured
``selection/step_<n>/<task>/action/<joint>``     joints, commanded targets,
``selection/step_<n>/<task>/reward``, ``success``  reward stage, 0/1 solved,
``selection/step_<n>/<task>/task_probs/<task>``  the prototype's psi (policies with one),
``selection/step_<n>/<task>/camera/<cam>``       the frames an image policy saw (JPEG),
``selection/step_<n>/<task>/meta``               static: task, seed, success, return
==============================================  =============================================================

Episode rows carry the episode's own ``step`` and ``sim_time`` and ``train_step`` = n, so scrubbing
``train_step`` shows each selection episode's last frame beside the curves, and scrubbing ``step`` plays every
selection point's episode of a task side by side (episode 0 of the selection seeds: the same start every time).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from maeact.envs.robot import JOINT_NAMES

TRAIN_STEP = "train_step"
"""The timeline of training (optimiser) steps."""
RECENT = 8
"""Selection points the training tab shows per task (a task's own tab overlays them all)."""
_SELECTION = re.compile(r"^/?selection/step_(\d+)/([^/]+)/(?:camera/([^/]+))?")


def selection_prefix(step: int, task: str) -> str:
    """Entity prefix of the selection episode of ``task`` at training step ``step``."""
    return f"selection/step_{step}/{task}"


@dataclass
class RunLayout:
    """What the recording holds so far: the blueprint shows exactly that."""

    steps: list[int] = field(default_factory=list)
    tasks: list[str] = field(default_factory=list)
    cameras: list[str] = field(default_factory=list)
    metrics: list[str] = field(default_factory=list)

    def add(self, *, step: int | None = None, task: str | None = None, camera: str | None = None,
            metric: str | None = None) -> None:  # fmt: skip
        for items, item in ((self.tasks, task), (self.cameras, camera), (self.metrics, metric)):
            if item is not None and item not in items:
                items.append(item)
        if step is not None and step not in self.steps:
            self.steps = sorted([*self.steps, step])

    @classmethod
    def read(cls, path: Path) -> RunLayout:
        """The layout of an existing recording (a resumed run's blueprint shows what earlier launches logged)."""
        layout = cls()
        for chunk in rr.chunk.RrdReader(path).store().stream():
            entity = chunk.entity_path
            match = _SELECTION.match(entity)
            if match:
                layout.add(step=int(match[1]), task=match[2], camera=match[3])
            elif entity.lstrip("/").startswith("metrics/"):
                layout.add(metric=entity.lstrip("/").removeprefix("metrics/"))
        return layout

    def blueprint(self) -> rrb.Blueprint:
        """A "training" tab (selection success, losses, each selection point's episode per task) and one tab per
        task (its selection episodes' joints, reward and frames, one colour per training step)."""
        tabs = [self._training_tab(), *[self._task_tab(task) for task in self.tasks]]
        return rrb.Blueprint(rrb.Tabs(*tabs), rrb.TimePanel(state="expanded", timeline=TRAIN_STEP), auto_views=False)

    def _training_tab(self) -> rrb.Container:
        success = [f"/metrics/{m}" for m in self.metrics if m.startswith("eval/success_")]
        losses = [f"/metrics/{m}" for m in self.metrics if m.startswith("train/") and m.endswith("loss")]
        val = [f"/metrics/{m}" for m in self.metrics if m == "val/total_loss"]
        curves: list[rrb.View] = [
            rrb.TimeSeriesView(name="selection success", contents=success or "/metrics/eval/**",
                               axis_y=rrb.ScalarAxis(range=(0.0, 1.0))),
            rrb.TimeSeriesView(name="losses", contents=losses or "/metrics/train/**"),
        ]  # fmt: skip
        if val:
            curves.append(rrb.TimeSeriesView(name="validation loss", contents=val))
        rows: list[rrb.Container | rrb.View] = [rrb.Horizontal(*curves)]
        for task in self.tasks:
            rows.append(rrb.Horizontal(*self._episode_views(task), name=task))
        return rrb.Vertical(*rows, name="training")

    def _episode_views(self, task: str) -> list[rrb.View]:
        """One view per recent selection point: its frames, or (state-only) its reward and success."""
        views: list[rrb.View] = []
        for step in self.steps[-RECENT:]:
            root = f"/{selection_prefix(step, task)}"
            if self.cameras:
                views.append(rrb.Spatial2DView(name=f"{task} @ {step}", origin=f"{root}/camera/{self.cameras[0]}"))
            else:
                contents = [f"{root}/reward", f"{root}/success"]
                views.append(rrb.TimeSeriesView(name=f"{task} @ {step}", contents=contents))
        return views or [rrb.TextDocumentView(name=task, contents=[])]

    def _task_tab(self, task: str) -> rrb.Container:
        roots = [f"/{selection_prefix(step, task)}" for step in self.steps]
        joints = rrb.Grid(
            *[rrb.TimeSeriesView(name=j, contents=[f"{r}/qpos/{j}" for r in roots]) for j in JOINT_NAMES],
            grid_columns=len(JOINT_NAMES) // 2,  # one row per arm
        )
        bottom = [
            rrb.TimeSeriesView(name="reward", contents=[f"{r}/reward" for r in roots]),
            rrb.TimeSeriesView(name="task probabilities", contents=[f"{r}/task_probs/**" for r in roots],
                               axis_y=rrb.ScalarAxis(range=(0.0, 1.0))),
        ]  # fmt: skip
        return rrb.Vertical(joints, rrb.Horizontal(*bottom), row_shares=[3.0, 1.5], name=task)
