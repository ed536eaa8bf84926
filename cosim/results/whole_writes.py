"""Writes that an exit on purpose waits for: a streamed block is never cut in half by it.

A ``kill -9`` of ``cosim run`` closes its isolated child's request pipe, and the
child's lifeline thread then ends the process at once (:mod:`cosim.runner.child`).
Ending the process while the main thread is inside a ``write()`` of a CSV block would
cut the block at any byte (Linux stops a large write when the process is killed), and
leave a torn last line that pandas reads as a row of NaNs. The block writer holds
:func:`writing` around each block; the lifeline calls :func:`wait_for_writes` before
it ends the process. A crash (a signal) is not an exit on purpose: its torn line is
cut by :func:`cosim.results.streaming.repair_torn_csv` when the parent finishes the folder.
"""

from __future__ import annotations

import threading

__all__ = ["wait_for_writes", "writing"]

_LOCK = threading.Lock()


def writing() -> threading.Lock:
    """The lock to hold while writing one block (``with writing(): ...``)."""
    return _LOCK


def wait_for_writes(timeout: float) -> bool:
    """Wait (at most ``timeout`` s) until no block is being written, then keep new ones out.

    Returns False if a write was still going on at the timeout. Called by a thread
    that ends the process right after: the lock is never released.
    """
    return _LOCK.acquire(timeout=timeout)
