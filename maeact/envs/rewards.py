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
        self._member: dict[str, np.ndarray] = {}
        """group -> [ngeom] bool: geom id -> in the group (a table lookup per contact instead of a set search)."""
        for name, geoms in groups.items():
            member = np.zeros(model.ngeom, dtype=bool)
            member[[model.name2id(g, "geom") for g in geoms]] = True
            self._member[name] = member
        self._geom1 = self._geom2 = np.empty(0, dtype=np.int64)

    def update(self, physics) -> ContactChecker:
        """Read the active contacts of this state (call once per step, before `touch`)."""
        n = physics.data.ncon
        contact = physics.data.contact
        self._geom1, self._geom2 = contact.geom1[:n].copy(), contact.geom2[:n].copy()  # this state's, not a view
        return self

    def touch(self, a: str, b: str) -> bool:
        in_a, in_b = self._member[a], self._member[b]
        g1, g2 = self._geom1, self._geom2
        return bool(((in_a[g1] & in_b[g2]) | (in_b[g1] & in_a[g2])).any())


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


LEFT_FINGERS = (LEFT_FINGER, "vx300s_left/10_right_gripper_finger")
"""Both finger geoms of the left gripper."""
RIGHT_FINGERS = ("vx300s_right/10_left_gripper_finger", RIGHT_FINGER)
"""Both finger geoms of the right gripper."""
BIN_WALLS = ("bin_wall-1", "bin_wall-2", "bin_wall-3", "bin_wall-4")


def stack_cube_groups() -> dict[str, tuple[str, ...]]:
    return {
        "top": ("red_box",),
        "bottom": ("blue_box",),
        "left": LEFT_FINGERS,
        "right": RIGHT_FINGERS,
        "table": ("table",),
    }


def stack_cube_reward(c: ContactChecker) -> int:
    """1 a finger of the right gripper on the red (top) cube; 2 and the red cube off the table; 3 the red cube
    touches the blue (lower) cube, off the table; 4 the red cube rests on the blue one: it touches the blue cube,
    not the table, and no finger of either gripper touches it (the gripper has let go)."""
    top_on_table = c.touch("top", "table")
    if c.touch("top", "bottom") and not top_on_table:
        held = c.touch("top", "right") or c.touch("top", "left")
        return 3 if held else 4
    if c.touch("top", "right"):
        return 1 if top_on_table else 2
    return 0


def cube_to_bin_groups() -> dict[str, tuple[str, ...]]:
    return {
        "cube": ("red_box",),
        "bin": ("bin_floor", *BIN_WALLS),
        "bin_floor": ("bin_floor",),
        "left": LEFT_FINGERS,
        "right": RIGHT_FINGERS,
        "table": ("table",),
    }


def cube_to_bin_reward(c: ContactChecker) -> int:
    """1 a finger of the right gripper on the cube; 2 and the cube off the table; 3 the cube touches the bin (floor
    or a wall), off the table; 4 the cube lies in the bin: it touches the bin's floor, not the table, and no finger
    of either gripper touches it (dropped, not held)."""
    cube_on_table = c.touch("cube", "table")
    if not cube_on_table:
        held = c.touch("cube", "right") or c.touch("cube", "left")
        if c.touch("cube", "bin_floor") and not held:
            return 4
        if c.touch("cube", "bin"):
            return 3
    if c.touch("cube", "right"):
        return 1 if cube_on_table else 2
    return 0
