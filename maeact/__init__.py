"""maeact: multi-task bimanual imitation learning with MAE-ACT on TorchRL."""

import contextlib
import os

# dm_control picks its GL backend at import time; headless EGL unless the user chose otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")

# Mesa's EGL (llvmpipe) and triton (pulled in by tensordict/torch.compile) both carry LLVM; loading triton's
# native library AFTER an EGL context exists segfaults the process. Loading it first is safe (and cheap).
with contextlib.suppress(ImportError):
    from triton._C import libtriton  # noqa: F401

__version__ = "0.1.0"
