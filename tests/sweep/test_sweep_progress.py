"""cosim sweep's progress bar: k of N, elapsed, ETA and failed so far on a terminal (a pty here),
nothing at all on a pipe."""

from __future__ import annotations

import os
import pty
import select

from cosim.sweep.progress import SweepProgress

LINES = [
    {"index": 0, "key": "k0", "status": "completed", "failure": None},
    {"index": 2, "key": "k2", "status": "failed", "failure": {"message": "the FMU crashed (SIGSEGV)"}},
    {"index": 1, "key": "k1", "status": "completed", "failure": None},
]


def _drain(fd: int) -> bytes:
    data = b""
    while select.select([fd], [], [], 0.2)[0]:
        try:
            chunk = os.read(fd, 65536)
        except OSError:  # the pty's other end is closed
            break
        if not chunk:
            break
        data += chunk
    return data


def test_on_a_terminal_the_bar_counts_samples_and_failures():
    master, slave = pty.openpty()
    with os.fdopen(slave, "w", encoding="utf-8") as stream:
        assert stream.isatty()
        with SweepProgress(3, stream=stream) as bar:
            for line in LINES:
                bar.sample_done(line)
        stream.flush()
        text = _drain(master).decode("utf-8", "replace")
    os.close(master)
    assert bar.done == 3 and bar.failed == 1
    assert "3/3" in text and "1 failed" in text and "elapsed" in text and "eta" in text
    assert "sample 2 (k2) failed: the FMU crashed (SIGSEGV)" in text


def test_on_a_pipe_nothing_is_drawn():
    read_end, write_end = os.pipe()
    with os.fdopen(write_end, "w", encoding="utf-8") as stream:
        with SweepProgress(3, stream=stream) as bar:
            for line in LINES:
                bar.sample_done(line)
    with os.fdopen(read_end, "rb") as handle:
        assert handle.read() == b""
    assert bar.done == 3 and bar.failed == 1 and not bar.enabled
