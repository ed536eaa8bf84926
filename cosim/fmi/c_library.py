"""The project's C sources in cosim built into shared libraries and loaded with ctypes.

:func:`c_library` builds a set of C sources as the controller's core is built
(:class:`controller.native_build.CLibrary`: once per key of their bytes, the strict
flags, the compiler and the platform, into the per-user build cache, under a file lock,
published by an atomic rename; no fused multiply-add, so a product and a sum round in C
as they do in the Python reference), or takes a ready build of the same key from a
folder of :func:`controller.build_cache.add_prebuilt_dir`, and loads it once per
process.

The compiled loop's kernel (:mod:`cosim.loop.kernel`) and the Model Exchange step with
its Dormand-Prince arithmetic (:mod:`cosim.fmi.compiled_step`) are built this way.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from pathlib import Path

from controller.native_build import CLibrary, NativeBuildError
from cosim.status import phase

__all__ = ["NativeBuildError", "c_library"]

_LOADED: dict[Path, ctypes.CDLL] = {}


def c_library(name: str, sources: Sequence[Path], description: str) -> ctypes.CDLL:
    """The library ``name`` of ``sources`` (``.c`` compiled, ``.h`` in the key), loaded.

    Raises
    ------
    controller.native_build.NativeBuildError
        No ready build, and the compiler is missing or fails (its command line and
        output in the message).
    """
    library = CLibrary(name, tuple(sources), description)
    path = library.find_prebuilt()
    if path is None:
        path = library.path()
        if path.is_file():
            path = library.build()  # a no-op: built already
        else:
            with phase(f"compiling {description or name} (once per machine and source version)"):
                path = library.build()
    loaded = _LOADED.get(path)
    if loaded is None:
        loaded = _LOADED[path] = ctypes.CDLL(str(path))
    return loaded
