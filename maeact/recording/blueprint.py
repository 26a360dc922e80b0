"""What a recording's episodes hold (their layout) and the default blueprint built from it.

Entity names: `JOINT_NAMES` for the 14 joints, `episode_prefix` for an episode's root.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import rerun.blueprint as rrb

from maeact.envs.robot import JOINT_NAMES


def episode_prefix(index: int) -> str:
    """Entity prefix of the `index`-th episode of a recording."""
    return f"episode_{index}"


@dataclass
class EpisodeLayout:
    """What one episode logged, so the blueprint shows exactly that."""

    index: int
    meta: dict[str, Any] = field(default_factory=dict)
    cameras: list[str] = field(default_factory=list)
    tasks: list[str] = field(default_factory=list)
    has_chunk: bool = False
    has_reward: bool = False
    has_success: bool = False

    @property
    def prefix(self) -> str:
        return episode_prefix(self.index)


def default_blueprint(episodes: Sequence[EpisodeLayout]) -> rrb.Blueprint:
    """One tab per episode: cameras in a row, qpos vs action per joint (a 2 x 7 grid), task probs and reward."""
    tabs = [_episode_view(ep) for ep in episodes]
    return rrb.Blueprint(rrb.Tabs(*tabs), rrb.TimePanel(state="expanded"), auto_views=False)


def _episode_view(ep: EpisodeLayout) -> rrb.Container:
    root = f"/{ep.prefix}"
    rows: list[rrb.Container | rrb.View] = []
    shares: list[float] = []
    if ep.cameras:
        rows.append(rrb.Horizontal(*[rrb.Spatial2DView(name=c, origin=f"{root}/camera/{c}") for c in ep.cameras]))
        shares.append(2.0)
    joints: rrb.Container = rrb.Grid(
        *[
            rrb.TimeSeriesView(name=j, origin=root, contents=[f"$origin/qpos/{j}", f"$origin/action/{j}"])
            for j in JOINT_NAMES
        ],
        grid_columns=len(JOINT_NAMES) // 2,  # one row per arm
        name="qpos vs action",
    )
    if ep.has_chunk:
        chunks = rrb.Grid(
            *[rrb.BarChartView(name=j, origin=f"{root}/action_chunk/{j}") for j in JOINT_NAMES],
            grid_columns=len(JOINT_NAMES) // 2,  # one row per arm
            name="predicted chunk",
        )
        joints = rrb.Tabs(joints, chunks)
    rows.append(joints)
    shares.append(3.0)
    bottom: list[rrb.View] = []
    if ep.tasks:
        probs_axis = rrb.ScalarAxis(range=(0.0, 1.0))
        bottom.append(rrb.TimeSeriesView(name="task probabilities", origin=f"{root}/task_probs", axis_y=probs_axis))
    if ep.has_reward or ep.has_success:
        contents = [p for p, has in (("$origin/reward", ep.has_reward), ("$origin/success", ep.has_success)) if has]
        bottom.append(rrb.TimeSeriesView(name="reward", origin=root, contents=contents))
    bottom.append(rrb.TextDocumentView(name="episode", origin=f"{root}/meta"))
    rows.append(rrb.Horizontal(*bottom))
    shares.append(1.5)
    return rrb.Vertical(*rows, row_shares=shares, name=ep.prefix.replace("_", " "))
