"""Stop a run cleanly on SIGTERM or SIGINT: finish the step, write ``last.pt`` there, stop.

A scheduler's preemption (Slurm sends SIGTERM before it kills), the end of a session or a first Ctrl-C would
otherwise cost every step since the last periodic checkpoint (~5 minutes of an image row here). The handler only
records the signal; :class:`StopOnSignal`, the last hook after each step, writes ``last.pt`` at that step and asks
the Trainer to stop (``Trainer.request_stop``), and :func:`maeact.training.train` then raises
:class:`TrainingStopped`. A second signal acts at once, as if no handler were installed; a signal the process
inherited as ignored (SIGINT under ``nohup`` or ``cmd &`` from a script) stays ignored. A resume from that
``last.pt`` continues bit-identically (tests/training/test_reliability.py).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

from torchrl.trainers import Trainer

from maeact.training.dist import DistContext
from maeact.training.state import RunState, _Hook

log = logging.getLogger(__name__)

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class TrainingStopped(KeyboardInterrupt):
    """Training stopped at a step boundary on a signal, ``last.pt`` written there. An interruption, not an error
    (so no ``except Exception`` swallows it); the exit status is the shell's for that signal (128 + its number)."""

    def __init__(self, signum: int, step: int, steps: int, out: Path) -> None:
        name = signal.Signals(signum).name
        super().__init__(
            f"stopped by {name} at step {step}/{steps}; {out / 'last.pt'} holds that step: rerun the same command "
            "with resume=true to continue"
        )
        self.signum, self.step = signum, step
        self.exit_code = 128 + signum


@contextlib.contextmanager
def stop_on_signals(state: RunState) -> Iterator[None]:
    """Record the first SIGTERM / SIGINT in ``state.stop_signal`` while the block runs (the main thread only:
    Python delivers signals there); a second one gets the handler that was there before.

    A signal the process inherited as ignored stays ignored: a process started by ``nohup`` or as ``cmd &`` from
    a script ignores SIGINT so that a Ctrl-C meant for the shell does not reach it (SIGTERM still stops it)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}  # the signals handled here, with the handler each had
    for s in STOP_SIGNALS:
        handler = signal.getsignal(s)
        if handler is not signal.SIG_IGN:  # None: set outside Python, not returnable; the default stands for it
            previous[s] = handler if handler is not None else signal.SIG_DFL

    def record(signum: int, frame) -> None:
        if state.stop_signal is not None:  # the second: what the signal did before this block
            signal.signal(signum, previous[signum])
            os.kill(os.getpid(), signum)
            return
        state.stop_signal = signum
        log.warning("%s: stopping after this step, with last.pt written there (send it again to stop at once)",
                    signal.Signals(signum).name)  # fmt: skip

    for s in previous:
        signal.signal(s, record)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


class StopOnSignal(_Hook):
    """After every step (registered last): on a recorded signal, write ``last.pt`` at this step (unless the
    periodic save just did) and stop the Trainer. Under DDP every rank agrees first (one scalar all-reduce a
    step), so all of them stop at the same step and join the checkpoint's collective."""

    stage = "post_steps"

    def __init__(self, state: RunState, every: int, save: Callable[[str], Path | None], trainer: Trainer,
                 dist: DistContext) -> None:  # fmt: skip
        self.state, self.every, self.save, self.trainer, self.dist = state, every, save, trainer, dist

    def __call__(self) -> None:
        signum = self.state.stop_signal or 0
        if self.dist.distributed and self.dist.mean({"signal": float(signum)})["signal"] > 0:
            signum = signum or signal.SIGTERM  # another rank's (torchrun forwards SIGTERM to every rank)
        if not signum or self.state.step >= self.state.steps:
            return
        self.state.stop_signal = signum
        if not self.state.due(self.every):
            self.save("last.pt")
        self.state.stopped_at = self.state.step
        self.trainer.request_stop(f"{signal.Signals(signum).name} at step {self.state.step}")
