"""Process pools for episode work (collection, evaluation) that leave Ctrl-C to the parent.

A terminal's Ctrl-C sends SIGINT to the whole process group. A pool worker that gets it dies (``KeyboardInterrupt``
is no ``Exception``, so the pool does not hand it back as the task's result), the pool starts a new worker and the
task is lost: the parent's ``imap`` then waits forever. A training run's selection rollout would hang instead of
finishing the step and writing ``last.pt``. Workers from :func:`spawn_pool` ignore SIGINT and the parent decides:
``maeact eval`` and ``maeact collect`` stop (finished episodes are kept), training finishes the step.
``Pool.terminate`` (SIGTERM) still ends the workers.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
from collections.abc import Callable, Iterable, Iterator
from multiprocessing.pool import Pool
from typing import Any


def _init_worker(initializer: Callable[..., Any] | None, initargs: tuple) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if initializer is not None:
        initializer(*initargs)


def spawn_pool(processes: int, initializer: Callable[..., Any] | None = None, initargs: tuple = ()) -> Pool:
    """A ``spawn`` pool (MuJoCo's GL context and torch's threads do not survive a fork) whose workers ignore
    SIGINT; use it as a context manager, so that leaving the block early (an interrupt, an error) terminates it."""
    return mp.get_context("spawn").Pool(processes, initializer=_init_worker, initargs=(initializer, initargs))


def imap_polling(pool: Pool, fn: Callable, jobs: Iterable, poll: Callable[[], None], every_s: float = 0.5) -> Iterator:
    """``pool.imap(fn, jobs)``, calling ``poll()`` before each result and every ``every_s`` while waiting for
    one: ``poll`` raises to give up early (a training run asked to stop), and leaving the pool's block then
    terminates the workers."""
    results = pool.imap(fn, jobs)
    while True:
        poll()
        try:
            yield results.next(timeout=every_s)
        except mp.TimeoutError:
            continue
        except StopIteration:
            return
