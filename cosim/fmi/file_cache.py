"""What :mod:`cosim.fmi` works out once per FMU file and process, kept by the file's identity.

A :class:`FileCache` maps a key ``(path, stat signature, *options)`` to an answer: the
checks and parsed description of an FMU (:mod:`cosim.fmi.archive`) or its shared
extraction folder (:mod:`cosim.fmi.extraction`). The stat signature
(:func:`controller.lmi_cache.file_signature`: device, inode, size, modification and
change times to the nanosecond) makes a file replaced or rewritten in place miss. A
cache keeps the answers of its last :data:`FILES_KEPT` keys, the least recently
stored going first.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from controller.lmi_cache import file_signature

__all__ = ["FILES_KEPT", "FileCache"]

#: How many FMU files (per option set) a process keeps checked and extracted.
FILES_KEPT = 8


class FileCache:
    """A bounded map from a file's key (:meth:`key`) to what was worked out from it.

    ``lock`` is reentrant: hold it around a look-up and the store that depends on it
    (:meth:`get` and :meth:`store` take it too).
    """

    def __init__(self, size: int = FILES_KEPT) -> None:
        self.size = size
        self.lock = threading.RLock()
        self._entries: dict[tuple, Any] = {}

    @staticmethod
    def key(path: Path, *options: Any) -> tuple | None:
        """``(str(path), stat signature, *options)``; None if ``path`` cannot be stat'ed
        (nothing is kept for such a file)."""
        signature = file_signature(path)
        return None if signature is None else (str(path), signature, *options)

    def get(self, key: tuple | None) -> Any | None:
        """The answer stored under ``key``, or None."""
        if key is None:
            return None
        with self.lock:
            return self._entries.get(key)

    def store(self, key: tuple | None, value: Any) -> None:
        """Keep ``value`` under ``key`` (nothing for a None key), dropping the oldest beyond ``size``."""
        if key is None:
            return
        with self.lock:
            self._entries.pop(key, None)
            self._entries[key] = value
            while len(self._entries) > self.size:
                del self._entries[next(iter(self._entries))]

    def forget_path(self, path: str) -> None:
        """Drop every answer about the file at ``path`` (any signature, any options)."""
        with self.lock:
            for key in [k for k in self._entries if k[0] == path]:
                del self._entries[key]
