"""Status lines: what a long phase is doing, said before it starts (building the FMU,
compiling the C libraries, drawing the figures).

A status line is a log record of level INFO on the logger :data:`STATUS_LOGGER`
(``"cosim.status"``), so a library says it and an application decides where it goes:
``cosim`` prints it on stderr when stderr is a terminal (or with ``-v``), a script or a
notebook shows it with ``logging.basicConfig(level=logging.INFO)``. :func:`phase` says
the line when the phase starts and how long it took when it ends.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Iterator

#: The logger of the status lines.
STATUS_LOGGER = "cosim.status"

_log = logging.getLogger(STATUS_LOGGER)


def status(message: str) -> None:
    """Say one status line (INFO on :data:`STATUS_LOGGER`)."""
    _log.info("%s", message)


@contextlib.contextmanager
def phase(what: str) -> Iterator[None]:
    """``with phase("drawing the figures"):`` says ``"drawing the figures ..."`` now and
    ``"drawing the figures: done in 4.2 s"`` (or ``"... failed after ..."``) at the end."""
    start = time.perf_counter()
    status(f"{what} ...")
    try:
        yield
    except BaseException:
        status(f"{what}: failed after {time.perf_counter() - start:.1f} s")
        raise
    status(f"{what}: done in {time.perf_counter() - start:.1f} s")
