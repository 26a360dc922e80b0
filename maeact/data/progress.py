"""Progress bars for long data jobs whose errors print below the bar, not onto its line."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

from tqdm.auto import tqdm


@contextmanager
def progress_bar(total: int, desc: str, unit: str, enabled: bool = True) -> Iterator[tqdm]:
    """A tqdm bar closed when the block ends; when the block raises, a newline goes out first so that the
    one-line error the command prints starts on a line of its own."""
    bar = tqdm(total=total, desc=desc, unit=unit, disable=not enabled)
    try:
        yield bar
    except BaseException:
        bar.close()
        if enabled:
            print(file=sys.stderr, flush=True)
        raise
    bar.close()
