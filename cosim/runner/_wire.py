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


#: The message types the channels carry (child to parent, and the parent's requests).
MESSAGE_TYPES = frozenset({"ready", "preload", "progress", "status", "note", "done", "error", "job"})
#: The longest line a message may be (bytes): a job's value is a run's summary, a few kB;
#: more without a line end is not a message (the channel is corrupted), and is not buffered.
MAX_MESSAGE_BYTES = 16 << 20
#: The environment variable that tags a child and everything it starts: the parent ends
#: every process carrying its child's tag (one left by a crashed child included).
TAG_VARIABLE = "COSIM_RUNNER_TAG"


class LineReader:
    """Splits the bytes read from a pipe into JSON messages; ``feed`` returns the complete ones.

    A line that is not a message (not JSON, not an object with a known ``type``, or longer
    than :data:`MAX_MESSAGE_BYTES`) means something other than the runner wrote into the
    channel, e.g. an FMU's code into a descriptor it took for its own: :attr:`corrupted`
    then says what was read, and nothing more is taken from this channel.
    """

    def __init__(self) -> None:
        self._buffer = b""
        #: None, or what made the channel untrustworthy (the bytes quoted, cut short)
        self.corrupted: str | None = None

    def feed(self, data: bytes) -> list[dict[str, Any]]:
        """The messages completed by ``data``, up to the first line that is not one."""
        if self.corrupted is not None:
            return []
        self._buffer += data
        *lines, self._buffer = self._buffer.split(b"\n")
        messages: list[dict[str, Any]] = []
        for line in lines:
            if not line.strip():
                continue
            try:
                message = json.loads(line)
            except ValueError:  # JSONDecodeError, or bytes that are not UTF-8
                message = None
            if not isinstance(message, dict) or message.get("type") not in MESSAGE_TYPES:
                self.corrupted = f"a line that is no message: {line[:120]!r}"
                self._buffer = b""
                return messages
            messages.append(message)
        if len(self._buffer) > MAX_MESSAGE_BYTES:
            self.corrupted = f"{len(self._buffer):,} bytes without a line end: {self._buffer[:120]!r}"
            self._buffer = b""
        return messages


class _MappedCell:
    """:data:`CELL_SIZE` bytes of a ``memfd`` mapped by the C library's ``mmap``: unlike
    :class:`mmap.mmap` (which keeps a duplicate of the descriptor, Python < 3.13), it needs
    no descriptor once mapped, so the child closes its one and no code in it (an FMU's)
    can write into the cell through a descriptor."""

    def __init__(self, fd: int) -> None:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.mmap.restype = ctypes.c_void_p
        libc.mmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_long]
        libc.munmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
        address = libc.mmap(None, CELL_SIZE, mmap.PROT_READ | mmap.PROT_WRITE, mmap.MAP_SHARED, fd, 0)
        if address in (None, ctypes.c_void_p(-1).value):
            raise OSError(ctypes.get_errno(), "mmap of the progress cell failed")
        self._libc, self._address = libc, address
        self.buffer = (ctypes.c_char * CELL_SIZE).from_address(address)

    def close(self) -> None:
        if self._address is not None:
            self._libc.munmap(self._address, CELL_SIZE)
            self._address = None


class ProgressCell:
    """The shared progress cell over a file descriptor (a ``memfd``) of :data:`CELL_SIZE` bytes.

    ``detach=True`` (the child): mapped without keeping any descriptor, ``fd`` closed at once.
    """

    def __init__(self, fd: int, *, detach: bool = False) -> None:
        self.fd: int | None = fd
        self._mapped: _MappedCell | None = None
        self._map: Any
        if detach:
            self._mapped = _MappedCell(fd)
            self._map = self._mapped.buffer
            os.close(fd)
            self.fd = None
        else:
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
            if self._mapped is not None:
                self._mapped.close()  # the views of a compiled loop are gone with the job
            else:
                self._map.close()
        finally:
            if self.fd is not None:
                try:
                    os.close(self.fd)
                except OSError:
                    pass
