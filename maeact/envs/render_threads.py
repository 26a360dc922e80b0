"""Mesa's software rasteriser (llvmpipe) and worker pools: one rendering process per core, not N threads each.

llvmpipe starts one rasteriser thread per CPU in every process that creates a GL context, so N rendering worker
processes on N cores run N x N rasteriser threads beside the workers' own (physics, a one-thread policy), and
every frame waits on threads the other processes keep busy. A pool worker calls :func:`share_render_threads`
before its first context to take its share of the cores instead. ``LP_NUM_THREADS`` set by the user always wins;
GPU GL drivers ignore it.
"""

from __future__ import annotations

import os

RENDER_THREADS_ENV = "LP_NUM_THREADS"


def available_cores() -> int:
    """Cores this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def share_render_threads(workers: int) -> None:
    """Give llvmpipe this process's share of the cores (cores // workers, at least 1) when ``workers`` > 1, unless
    ``LP_NUM_THREADS`` is already set. Call it in a pool worker before anything renders."""
    if workers > 1:
        os.environ.setdefault(RENDER_THREADS_ENV, str(max(1, available_cores() // workers)))
