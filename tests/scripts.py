"""Helpers for tests that run code outside the test session: a repository script (viz/, scripts/: not packages)
loaded as a module, and a snippet run in a fresh interpreter."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def load_script(relative: str) -> ModuleType:
    """The module of ``ROOT / relative`` (e.g. ``"scripts/insertion_endpoint.py"``), executed once per call."""
    path = ROOT / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def fresh_python(*lines: str) -> subprocess.CompletedProcess:
    """Run ``lines`` as a program in a new interpreter, where ``sys.modules`` holds only what that code imports
    (the test session has torch and most of maeact loaded); fails with its stderr unless it exits 0."""
    done = subprocess.run([sys.executable, "-c", "\n".join(lines)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return done
