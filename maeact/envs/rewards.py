"""Reward stages (0-4) from contact pairs, computed each control step.

Contacts are looked up by geom id (resolved once per model), unordered: a pair (a, b) counts whichever of the
two MuJoCo lists first.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

LEFT_FINGER = "vx300s_left/10_left_gripper_finger"
RIGHT_FINGER = "vx300s_right/10_right_gripper_finger"
SOCKET_GEOMS = ("socket-1", "socket-2", "socket-3", "socket-4")


class ContactChecker:
    """Answers "does any geom of group A touch any geom of group B" for the current physics state."""

    def __init__(self, physics, groups: dict[str, Iterable[str]]):
        model = physics.model
        self._ids = {
            name: np.array([model.name2id(g, "geom") for g in geoms], dtype=np.int64) for name, geoms in groups.items()
        }
        self._pairs: np.ndarray = np.empty((0, 2), dtype=np.int64)

    def update(self, physics) -> ContactChecker:
        """Read the active contacts of this state (call once per step, before `touch`)."""
        n = physics.data.ncon
        contact = physics.data.contact
        self._pairs = np.stack([contact.geom1[:n], contact.geom2[:n]], axis=1)
        return self

    def touch(self, a: str, b: str) -> bool:
        ga, gb = self._ids[a], self._ids[b]
        g1, g2 = self._pairs[:, 0], self._pairs[:, 1]
        fwd = np.isin(g1, ga) & np.isin(g2, gb)
        bwd = np.isin(g1, gb) & np.isin(g2, ga)
        return bool((fwd | bwd).any())


def transfer_cube_groups() -> dict[str, tuple[str, ...]]:
    return {
        "cube": ("red_box",),
        "left": (LEFT_FINGER,),
        "right": (RIGHT_FINGER,),
        "table": ("table",),
    }


def transfer_cube_reward(c: ContactChecker) -> int:
    """1 right finger on cube; 2 and cube off the table; 3 left finger on cube; 4 and cube off the table."""
    right, left, table = c.touch("cube", "right"), c.touch("cube", "left"), c.touch("cube", "table")
    if left:
        return 4 if not table else 3
    if right:
        return 2 if not table else 1
    return 0


def insertion_groups() -> dict[str, tuple[str, ...]]:
    return {
        "peg": ("red_peg",),
        "socket": SOCKET_GEOMS,
        "pin": ("pin",),
        "left": (LEFT_FINGER,),
        "right": (RIGHT_FINGER,),
        "table": ("table",),
    }


def insertion_reward(c: ContactChecker) -> int:
    """1 left finger on socket and right finger on peg; 2 and both off the table; 3 peg touches socket with both
    off the table; 4 peg touches the pin."""
    if c.touch("peg", "pin"):
        return 4
    lifted = not c.touch("peg", "table") and not c.touch("socket", "table")
    if c.touch("peg", "socket") and lifted:
        return 3
    if c.touch("socket", "left") and c.touch("peg", "right"):
        return 2 if lifted else 1
    return 0
