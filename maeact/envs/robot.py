"""The two ViperX 300s arms: constants and the 14-D joint layout shared by every part of the project.

Physics qpos is ``[left arm 6, left fingers 2, right arm 6, right fingers 2, objects...]``; the policy-facing
14-D layout is ``[left arm 6, left gripper, right arm 6, right gripper]`` with grippers normalised to [0, 1]
(1 = open). One definition here, imported everywhere (the reference repeated these in several files).
"""

from __future__ import annotations

import numpy as np

PHYSICS_DT = 0.002
"""MuJoCo timestep (s)."""
CONTROL_DT = 0.02
"""Control period (s): 50 Hz."""
N_SUBSTEPS = round(CONTROL_DT / PHYSICS_DT)

PUPPET_GRIPPER_OPEN = 0.05800
"""Finger position (m) of a fully open puppet gripper."""
PUPPET_GRIPPER_CLOSED = 0.01844
"""Finger position (m) of a closed puppet gripper."""

START_ARM_POSE = np.array(
    [0, -0.96, 1.16, 0, -0.3, 0, 0.02239, -0.02239, 0, -0.96, 1.16, 0, -0.3, 0, 0.02239, -0.02239]
)
"""Start pose of both arms, finger joints included (16 physics joints)."""

ARM_DOF = 6
ACTION_DIM = 14
_ARM_JOINTS = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate", "gripper")
JOINT_NAMES: tuple[str, ...] = tuple(f"{side}_{joint}" for side in ("left", "right") for joint in _ARM_JOINTS)
"""Names of the 14 qpos / action entries, in the policy-facing order."""
N_ROBOT_QPOS = 16
_LEFT_ARM, _RIGHT_ARM = slice(0, 6), slice(8, 14)
_LEFT_FINGER, _RIGHT_FINGER = 6, 14


def normalize_gripper(position: np.ndarray | float) -> np.ndarray | float:
    """Finger position (m) -> normalised gripper opening (0 closed, 1 open)."""
    return (position - PUPPET_GRIPPER_CLOSED) / (PUPPET_GRIPPER_OPEN - PUPPET_GRIPPER_CLOSED)


def unnormalize_gripper(value: np.ndarray | float) -> np.ndarray | float:
    """Normalised gripper opening -> finger position (m)."""
    return value * (PUPPET_GRIPPER_OPEN - PUPPET_GRIPPER_CLOSED) + PUPPET_GRIPPER_CLOSED


def qpos14(physics_qpos: np.ndarray) -> np.ndarray:
    """Physics qpos -> policy qpos (14)."""
    q = physics_qpos
    return np.concatenate(
        [
            q[_LEFT_ARM],
            [normalize_gripper(q[_LEFT_FINGER])],
            q[_RIGHT_ARM],
            [normalize_gripper(q[_RIGHT_FINGER])],
        ]
    ).astype(np.float32)


def qvel14(physics_qvel: np.ndarray) -> np.ndarray:
    """Physics qvel -> policy qvel (14); gripper velocity normalised by the open-closed range."""
    v = physics_qvel
    span = PUPPET_GRIPPER_OPEN - PUPPET_GRIPPER_CLOSED
    return np.concatenate([v[_LEFT_ARM], [v[_LEFT_FINGER] / span], v[_RIGHT_ARM], [v[_RIGHT_FINGER] / span]]).astype(
        np.float32
    )


def joint_ctrl(action: np.ndarray) -> np.ndarray:
    """14-D joint action (normalised grippers) -> 16 position-actuator targets (both fingers driven)."""
    left_g = unnormalize_gripper(action[6])
    right_g = unnormalize_gripper(action[13])
    return np.concatenate([action[0:6], [left_g, -left_g], action[7:13], [right_g, -right_g]])


def gripper_ctrl(left: float, right: float) -> np.ndarray:
    """Normalised gripper commands -> the 4 finger actuator targets of the end-effector model."""
    lg, rg = unnormalize_gripper(left), unnormalize_gripper(right)
    return np.array([lg, -lg, rg, -rg])
