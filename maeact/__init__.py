"""maeact: multi-task bimanual imitation learning with MAE-ACT on TorchRL."""

import os

# dm_control picks its GL backend at import time; headless EGL unless the user chose otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
