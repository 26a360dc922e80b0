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
import os
import signal
from collections.abc import Callable, Iterable, Iterator
from multiprocessing.pool import Pool
from typing import Any

PRELOAD = ["maeact", "torch", "tensordict"]
"""What the fork server imports once, so that a worker starts in ~0.1 s instead of ~5 s of imports (torch and
tensordict, which pulls in torch._dynamo, are most of it). ``maeact`` first: it loads triton before anything
can create an EGL context (the other order segfaults). Nothing here creates a GL context or starts a thread."""


def _init_worker(initializer: Callable[..., Any] | None, initargs: tuple, environ: dict[str, str]) -> None:
    os.environ.clear()  # the pool owner's environment now, not the fork server's from when it started
    os.environ.update(environ)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if initializer is not None:
        initializer(*initargs)


def fresh_context() -> mp.context.BaseContext:
    """The ``forkserver`` context whose server imports :data:`PRELOAD` once: fresh processes without the owner's
    GL context or threads, started in ~0.1 s (pool workers here; the tests' gloo ranks)."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


def spawn_pool(processes: int, initializer: Callable[..., Any] | None = None, initargs: tuple = ()) -> Pool:
    """A pool of fresh workers whose workers ignore SIGINT; use it as a context manager, so that leaving the block
    early (an interrupt, an error) terminates it.

    Workers fork from a ``forkserver`` that has imported only :data:`PRELOAD` (MuJoCo's GL context and torch's
    threads do not survive a fork of the pool's owner, which may hold both); each then prepares itself like a
    ``spawn`` worker (the owner's ``sys.path``, working folder and, through the initializer, environment)."""
    return fresh_context().Pool(processes, initializer=_init_worker, initargs=(initializer, initargs, dict(os.environ)))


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
