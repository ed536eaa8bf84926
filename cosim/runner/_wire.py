"""The runner's two channels between parent and child: JSON lines on dedicated pipes, and a
small shared-memory progress cell.

Messages are one JSON object per line (UTF-8, ``\\n``-terminated) on pipes that are not
the child's stdin, stdout or stderr, so nothing a job or an FMU prints can corrupt them.

The progress cell is a 32-byte ``memfd`` both processes map: the child's master
observer writes the step counter, the simulated time and the stage code on every step
(a few hundred nanoseconds), the parent reads it whenever it likes, in particular
after the child died, so a crash is located to the exact communication step even
though progress *messages* are rate-limited.
"""

from __future__ import annotations

import json
import mmap
import os
import struct
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

#: Stage names the progress cell can hold (its stage code is the index); a job may report
#: other stages by message.
#: "freeing": the run's folder is published, the FMU instance is being freed (a crash there loses nothing).
STAGES: tuple[str, ...] = ("idle", "setup", "initialisation", "simulation", "closing", "writing", "job", "freeing")

# beat counter (uint64), step k (int64), simulated time t (float64), stage code (int64)
#: The line the child prints on its stdout after each job, once everything the job
#: printed is flushed: the parent's log reader has read the job's whole output when
#: it sees it. (The log and the message channel are separate pipes, so a "done"
#: message can arrive before the job's last log lines.)
JOB_END_LINE = "\x1ecosim-runner: end of job"

#: Name prefix of the temporary folder (the child's TMPDIR) the parent makes for each child.
CHILD_TMPDIR_PREFIX = "cosim-child-"
#: Modules a child imports before its first job (comma-separated; see Runner's ``preload``).
PRELOAD_VARIABLE = "COSIM_RUNNER_PRELOAD"

_CELL = struct.Struct("<Qqdq")
CELL_SIZE = 32


def write_message(fd: int, message: dict[str, Any]) -> None:
    """Write one message (a JSON object) as one line on ``fd``; retries partial writes."""
    data = (json.dumps(message, default=str) + "\n").encode("utf-8")
    view = memoryview(data)
    while view:
        written = os.write(fd, view)
        view = view[written:]


class LineReader:
    """Splits the bytes read from a pipe into JSON messages; ``feed`` returns the complete ones."""

    def __init__(self) -> None:
        self._buffer = b""

    def feed(self, data: bytes) -> list[dict[str, Any]]:
        self._buffer += data
        *lines, self._buffer = self._buffer.split(b"\n")
        return [json.loads(line) for line in lines if line.strip()]


class ProgressCell:
    """The shared progress cell over a file descriptor (a ``memfd``) of :data:`CELL_SIZE` bytes."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self._map = mmap.mmap(fd, CELL_SIZE)

    @classmethod
    def create(cls) -> ProgressCell:
        """A new anonymous cell (nothing on disk: the memory goes when both sides close it)."""
        fd = os.memfd_create("cosim-runner-progress", 0)
        os.ftruncate(fd, CELL_SIZE)
        os.set_inheritable(fd, False)
        return cls(fd)

    def write(self, beat: int, k: int, t: float, stage_code: int) -> None:
        _CELL.pack_into(self._map, 0, beat, k, t, stage_code)

    def views(self) -> tuple[np.ndarray, np.ndarray]:
        """``(ints, floats)``: two numpy views of the cell (int64 and float64, 4 items each),
        for a compiled loop to write in place: ``ints[0]`` the beat, ``ints[1]`` k,
        ``floats[2]`` t, ``ints[3]`` the stage code. Drop them before :meth:`close`."""
        import numpy as np

        return np.frombuffer(self._map, dtype="<i8", count=4), np.frombuffer(self._map, dtype="<f8", count=4)

    def read(self) -> tuple[int, int, float, str]:
        """``(beat, k, t, stage)`` as last written (all zero, stage "idle", before any write)."""
        beat, k, t, code = _CELL.unpack_from(self._map, 0)
        stage = STAGES[code] if 0 <= code < len(STAGES) else f"stage-{code}"
        return beat, k, t, stage

    def close(self) -> None:
        try:
            self._map.close()
        finally:
            try:
                os.close(self.fd)
            except OSError:
                pass
