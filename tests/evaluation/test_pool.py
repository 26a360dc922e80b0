"""Pool workers leave a terminal's Ctrl-C to the parent, and `imap_polling` can give up early (maeact/pool.py)."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time

import pytest

from maeact.pool import imap_polling, spawn_pool


def _worker_pids() -> set[int]:
    return {p.pid for p in mp.active_children()}


def test_pool_workers_survive_a_terminal_interrupt():
    """Ctrl-C reaches every process of the group; a worker that died of it would lose its task and hang the
    parent's imap. Ours ignore it, so the same workers go on and finish the work."""
    ready = mp.get_context("spawn").Queue()
    with spawn_pool(2, initializer=ready.put, initargs=("initialised",)) as pool:
        for _ in range(2):  # both workers are past their initializer (a Ctrl-C before it may still kill one)
            assert ready.get(timeout=60) == "initialised"
        before = _worker_pids()
        assert len(before) == 2
        for pid in before:
            os.kill(pid, signal.SIGINT)
        time.sleep(1.0)  # a default handler would have killed them by now and the pool replaced them
        assert pool.map(abs, range(-8, 0)) == list(range(8, 0, -1))
        assert _worker_pids() == before


def test_pool_still_terminates_its_workers():
    """Leaving the block (an interrupt in the parent, an error) ends the workers: SIGTERM is not ignored."""
    with spawn_pool(2) as pool:
        pool.map(abs, [-1, -2])
        workers = mp.active_children()
    for p in workers:
        p.join(timeout=10)
        assert not p.is_alive()


class _GiveUp(Exception):
    pass


def test_imap_polling_gives_up_between_results_and_otherwise_is_imap():
    """``poll`` runs before each result and while waiting: raising there leaves early (the block then
    terminates the workers); a poll that never raises yields ``imap``'s results in order."""
    with spawn_pool(2) as pool:
        assert list(imap_polling(pool, abs, range(-6, 0), lambda: None, every_s=0.05)) == [6, 5, 4, 3, 2, 1]
        got: list = []

        def poll() -> None:
            if got:
                raise _GiveUp

        with pytest.raises(_GiveUp):
            for r in imap_polling(pool, time.sleep, [0.2] * 20, poll, every_s=0.05):
                got.append(r)
        assert got == [None]  # stopped after the first of 20 results
