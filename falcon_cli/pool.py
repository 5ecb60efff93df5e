"""The process pool of the local runs (episodes, expert rollouts): spawned workers that ignore Ctrl-C.

Why: Ctrl-C in a terminal sends SIGINT to every process of the foreground group, so each worker would print its own
KeyboardInterrupt traceback over the driver's one-line message. Workers ignore it; the driver's KeyboardInterrupt
leaves the ``with`` block, which terminates them, and what finished is already in the episode log.
"""

from __future__ import annotations

import signal
from multiprocessing import get_context
from multiprocessing.pool import Pool


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_pool(workers: int) -> Pool:
    """A spawn-context pool of ``workers`` processes that leave Ctrl-C to the driver (use it as a context manager).

    >>> with worker_pool(1) as pool:
    ...     pool.apply(abs, (-3,))
    3
    """
    return get_context("spawn").Pool(workers, initializer=_ignore_sigint)


__all__ = ["worker_pool"]
