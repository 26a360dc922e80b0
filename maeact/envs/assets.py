"""MuJoCo model files shipped in the gym-aloha wheel, found through importlib.resources (no hard-coded path)."""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import numpy as np
from dm_control import mujoco as dm_mujoco

from maeact.envs.robot import N_SUBSTEPS, PHYSICS_DT

MOCAP_WELD_SOLIMP = (0.9, 0.95, 0.001)
"""Stiffer mocap weld than the model files' (.25 .25 .001), which newer MuJoCo treats as far softer: the gripper
lags and tilts and the cube slips out (REFERENCE.md, scripted demonstrations, item 6)."""


def asset_path(filename: str) -> Path:
    """Path of a model file inside the installed gym_aloha package."""
    try:
        root = importlib.resources.files("gym_aloha") / "assets"
    except ModuleNotFoundError as e:  # pragma: no cover - dependency missing
        raise RuntimeError("gym-aloha is not installed; run `make setup`") from e
    path = Path(str(root / filename))
    if not path.is_file():
        raise FileNotFoundError(f"model file {filename!r} not found in gym_aloha assets ({path.parent})")
    return path


def load_physics(filename: str, *, shadows: bool = True, offscreen: tuple[int, int] = (480, 640)):
    """Load a model as dm_control Physics, with the project's fixes applied.

    Args:
        filename: model file in gym_aloha/assets.
        shadows: keep the one shadow-casting light (shadows cost ~3x in software GL).
        offscreen: largest (height, width) that will be rendered.
    """
    physics = dm_mujoco.Physics.from_xml_path(str(asset_path(filename)))
    model = physics.model
    if abs(model.opt.timestep - PHYSICS_DT) > 1e-9:
        raise RuntimeError(f"{filename}: timestep {model.opt.timestep} != {PHYSICS_DT}")
    weld = model.eq_type == 1  # mjEQ_WELD
    if weld.any():
        model.eq_solimp[weld, :3] = MOCAP_WELD_SOLIMP
    if not shadows:
        model.light_castshadow[:] = 0
    elif max(offscreen) < 480:
        model.vis.quality.shadowsize = 1024  # the 4096 shadow map dominates small renders (~55 -> ~35 ms)
    height, width = offscreen
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    return physics


def step_physics(physics, ctrl: np.ndarray) -> None:
    """One 50 Hz control step: set actuator targets, advance 10 physics steps."""
    np.copyto(physics.data.ctrl, ctrl)
    physics.step(N_SUBSTEPS)
