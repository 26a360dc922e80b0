"""The command line in a process of its own, started from the preloaded fork server instead of a new interpreter.

A kill-and-resume test launches ``maeact train`` five or six times; a fresh interpreter spends ~5 s of CPU on
importing torch, tensordict and torchrl before the first line of the command runs, most of a tiny run's cost on two
shared cores. A process forked from :func:`maeact.pool.fresh_context`'s server (which imported maeact, torch and
tensordict once) starts in ~0.1 s and is otherwise what a user's shell starts: its own pid (kill -9 kills it
alone), signals, environment, working folder, file descriptors 1 and 2, and the exit status of
``python -m maeact.cli``. The tests that are about the interpreter's start itself (SIGINT ignored at start, the
torchrun launcher) keep a real ``subprocess``.
"""

from __future__ import annotations

import atexit
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import warnings
from multiprocessing import resource_tracker
from pathlib import Path

from maeact.pool import fresh_context


def _run(argv: list[str], env: dict[str, str], stdout: str, stderr: str) -> None:
    """The child: become the command's process (environment, streams), then exit as its CLI would."""
    os.environ.clear()
    os.environ.update(env)
    if env.get("PYTHONWARNINGS") == "ignore":  # read at an interpreter's start, which this process had not
        warnings.simplefilter("ignore")
    for fd, path in ((1, stdout), (2, stderr)):
        target = os.open(path, os.O_WRONLY | os.O_TRUNC)
        os.dup2(target, fd)
        os.close(target)
    tracker = resource_tracker._resource_tracker  # its own, as an interpreter has, not the test process's: what a
    # killed command leaves registered (tqdm's locks) is cleaned by its own tracker, which reports to its stderr
    if tracker._fd is not None:
        os.close(tracker._fd)
    tracker._fd = tracker._pid = None
    sys.argv = ["maeact", *argv]
    from maeact.cli import main

    try:
        code = main(argv)
    finally:
        atexit._run_exitfuncs()  # what an interpreter's exit runs; the fork server's child leaves by os._exit
    sys.exit(code)


class CliProcess:
    """A running ``maeact <argv>``, with the parts of :class:`subprocess.Popen` the tests use."""

    def __init__(self, argv: list[str], env: dict[str, str] | None = None):
        self.args = list(argv)
        self._folder = tempfile.mkdtemp(prefix="maeact-cli-")
        self._out, self._err = (os.path.join(self._folder, name) for name in ("stdout", "stderr"))
        for path in (self._out, self._err):
            Path(path).touch()
        env = dict(os.environ if env is None else env)
        self._process = fresh_context().Process(target=_run, args=(self.args, env, self._out, self._err), daemon=False)
        self._process.start()
        self.pid: int = self._process.pid

    @property
    def returncode(self) -> int | None:
        """The exit status, as Popen gives it: ``-N`` for a death by signal N, None while running."""
        return self._process.exitcode

    def poll(self) -> int | None:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        self._process.join(timeout)
        if self.returncode is None:
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def send_signal(self, signum: int) -> None:
        if self.returncode is None:
            os.kill(self.pid, signum)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def communicate(self, timeout: float | None = None) -> tuple[str, str]:
        """Wait for the exit; its stdout and stderr as text."""
        self.wait(timeout)
        texts = tuple(Path(path).read_text(errors="replace") for path in (self._out, self._err))
        for path in (self._out, self._err):
            os.unlink(path)
        os.rmdir(self._folder)
        return texts


def run_cli(argv: list[str], env: dict[str, str] | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """``subprocess.run([python, -m, maeact.cli, *argv], capture_output=True, text=True)``, forked."""
    proc = CliProcess(argv, env)
    try:
        stdout, stderr = proc.communicate(timeout)
    finally:
        proc.kill()
    return subprocess.CompletedProcess(argv, proc.returncode, stdout, stderr)


def kill_when(argv: list[str], ready, *, env: dict[str, str] | None = None, timeout: float = 120.0) -> None:
    """Start ``maeact <argv>``, SIGKILL it as soon as ``ready()`` holds (it must not finish first; a failed wait
    kills it too, so no process outlives the test)."""
    proc = CliProcess(argv, env)
    deadline = time.monotonic() + timeout
    try:
        while not ready():
            assert proc.poll() is None, f"{argv[0]} finished before the kill point"
            assert time.monotonic() < deadline, "kill point never reached"
            time.sleep(0.02)
    finally:
        proc.kill()
        proc.communicate(timeout=30)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now (a rendezvous or a viewer to start)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
