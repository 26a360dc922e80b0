"""Numpy-level simulator of one task: physics, reward stages and rendering, joint or end-effector control.

`AlohaEnv` (TorchRL) and the demonstration collector both run on this; it renders only the cameras asked for,
at the size asked for.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from maeact.envs import robot
from maeact.envs.assets import load_physics, step_physics
from maeact.envs.render import DEFAULT_MULTISAMPLE
from maeact.envs.rewards import ContactChecker
from maeact.envs.tasks import TaskSpec


class Sim:
    """One task's physics.

    Args:
        task: the task spec.
        end_effector: load the mocap model (scripted demos) instead of the joint-position one.
        cameras: cameras rendered into each observation (none: no rendering at all).
        image_size: (height, width) of every rendered image.
        shadows: render shadows (about 3x slower in software GL).
        multisample: samples per pixel of the render (:func:`~maeact.envs.assets.load_physics`).
    """

    def __init__(
        self,
        task: TaskSpec,
        *,
        end_effector: bool = False,
        cameras: Sequence[str] = (),
        image_size: tuple[int, int] = (480, 640),
        shadows: bool = True,
        multisample: int = DEFAULT_MULTISAMPLE,
    ):
        unknown = [c for c in cameras if c not in task.cameras]
        if unknown:
            raise ValueError(f"unknown camera(s) {unknown}; available: {', '.join(task.cameras)}")
        self.task = task
        self.end_effector = end_effector
        self.cameras = tuple(cameras)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        model_file = task.ee_model_file if end_effector else task.model_file
        self.physics = load_physics(model_file, shadows=shadows, offscreen=self.image_size, multisample=multisample)
        model = self.physics.model
        self._object_adr = [int(model.jnt_qposadr[model.name2id(j, "joint")]) for j in task.objects]
        self._contacts = ContactChecker(self.physics, task.contact_groups())
        self.gripper_command = np.zeros(2)
        if end_effector:
            self._gripper_links = [model.name2id(f"vx300s_{s}/gripper_link", "body") for s in ("left", "right")]

    # -- state -------------------------------------------------------------------------------------------------
    def reset(self, env_state: np.ndarray) -> dict:
        """Start pose for the arms, `env_state` for the objects; returns the first observation."""
        env_state = np.asarray(env_state, dtype=np.float64)
        if env_state.shape != (self.task.env_state_dim,):
            raise ValueError(
                f"env_state for {self.task.name} must have shape ({self.task.env_state_dim},), got {env_state.shape}"
            )
        physics = self.physics
        with physics.reset_context():
            physics.data.qpos[: robot.N_ROBOT_QPOS] = robot.START_ARM_POSE
            for i, adr in enumerate(self._object_adr):
                physics.data.qpos[adr : adr + 7] = env_state[7 * i : 7 * i + 7]
            if self.end_effector:
                physics.data.ctrl[:] = robot.gripper_ctrl(0.0, 0.0)
            else:
                physics.data.ctrl[:] = robot.START_ARM_POSE
        if self.end_effector:
            # The reference's initial mocap pose: at the gripper link, neutral orientation (identity = the weld's
            # qpos0 orientation). The weld keeps its qpos0 offset, so the mocap marks the fingertip centre once
            # the arm settles; the scripted waypoints are written against exactly this convention.
            physics.data.mocap_pos[:] = physics.data.xpos[self._gripper_links]
            physics.data.mocap_quat[:] = (1.0, 0.0, 0.0, 0.0)
            physics.forward()
        self.gripper_command = np.zeros(2)
        return self.observe()

    def step(self, action: np.ndarray, *, render: bool = True) -> tuple[dict, int]:
        """Joint env: 14-D joint targets. End-effector env: 16-D [xyz, quat, gripper] per arm. ``render=False``
        leaves the images out of the observation (see :meth:`observe`)."""
        action = np.asarray(action, dtype=np.float64)
        if self.end_effector:
            left, right = action[:8], action[8:]
            self.physics.data.mocap_pos[0] = left[:3]
            self.physics.data.mocap_quat[0] = left[3:7]
            self.physics.data.mocap_pos[1] = right[:3]
            self.physics.data.mocap_quat[1] = right[3:7]
            self.gripper_command = np.array([left[7], right[7]])
            ctrl = robot.gripper_ctrl(left[7], right[7])
        else:
            ctrl = robot.joint_ctrl(action)
        step_physics(self.physics, ctrl)
        return self.observe(render=render), self.reward()

    def reward(self) -> int:
        return self.task.reward(self._contacts.update(self.physics))

    def mocap_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Current mocap (xyz, quat) of the left and right arm (end-effector env)."""
        d = self.physics.data
        return (
            np.concatenate([d.mocap_pos[0], d.mocap_quat[0]]),
            np.concatenate([d.mocap_pos[1], d.mocap_quat[1]]),
        )

    # -- observation -------------------------------------------------------------------------------------------
    def observe(self, *, render: bool = True) -> dict:
        """qpos, qvel, the objects' poses and, with ``render`` and cameras, one image per camera. Rendering is
        most of a step's cost in software GL, and a policy that plays a chunk between queries reads no image."""
        d = self.physics.data
        obs = {
            "qpos": robot.qpos14(d.qpos),
            "qvel": robot.qvel14(d.qvel),
            "env_state": self.env_state(),
        }
        if render and self.cameras:
            obs["images"] = {cam: self.render(cam) for cam in self.cameras}
        return obs

    def env_state(self) -> np.ndarray:
        q = self.physics.data.qpos
        return np.concatenate([q[adr : adr + 7] for adr in self._object_adr]).astype(np.float32)

    def render(self, camera: str) -> np.ndarray:
        """(H, W, 3) uint8 image of one camera."""
        h, w = self.image_size
        return self.physics.render(height=h, width=w, camera_id=camera)

    @property
    def joint_low(self) -> np.ndarray:
        """Lower bound of the 14-D joint action (raw units; grippers normalised)."""
        return joint_action_bounds(self.physics)[0]

    @property
    def joint_high(self) -> np.ndarray:
        return joint_action_bounds(self.physics)[1]


def joint_action_bounds(physics) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the 14-D action from the arm joint ranges; grippers span their normalised finger range."""
    model = physics.model
    low, high = np.zeros(robot.ACTION_DIM), np.zeros(robot.ACTION_DIM)
    for k, side in enumerate(("left", "right")):
        for j, name in enumerate(("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")):
            jid = model.name2id(f"vx300s_{side}/{name}", "joint")
            low[7 * k + j], high[7 * k + j] = model.jnt_range[jid]
        fid = model.name2id(f"vx300s_{side}/left_finger", "joint")
        flo, fhi = model.jnt_range[fid]
        low[7 * k + 6], high[7 * k + 6] = robot.normalize_gripper(flo), robot.normalize_gripper(fhi)
    return low.astype(np.float32), high.astype(np.float32)
