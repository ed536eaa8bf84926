"""The project's C sources built into shared libraries and loaded with ctypes.

:func:`c_library` compiles a set of C sources once per key (their bytes, the flags, the
compiler and the platform) into the per-user build cache, under a file lock, publishes
the library by an atomic rename and loads it (once per process). The flags are the
controller core's (:data:`controller.native_build.CFLAGS`: C99, every warning an
error, hidden symbols, no fused multiply-add), so a product and a sum round in C as
they do in the Python reference.

The compiled loop's kernel (:mod:`cosim.loop.kernel`) and the Model Exchange step with
its Dormand-Prince arithmetic (:mod:`cosim.fmi.compiled_step`) are built this way.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shlex
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from controller.aot import exclusive_lock, user_cache_dir

__all__ = ["BUILD_DIR_VARIABLE", "CFLAGS", "CLibraryError", "c_library", "library_path"]

#: Overrides where the libraries are built.
BUILD_DIR_VARIABLE = "COSIM_NATIVE_BUILD_DIR"
#: C99, warnings as errors, hidden symbols, IEEE arithmetic as written.
CFLAGS: tuple[str, ...] = (
    "-std=c99",
    "-O2",
    "-fPIC",
    "-fvisibility=hidden",
    "-ffp-contract=off",
    "-fno-fast-math",
    "-Wall",
    "-Wextra",
    "-Wpedantic",
    "-Wconversion",
    "-Wshadow",
    "-Werror",
)
_LINK = ("-shared", "-Wl,--no-undefined", "-lm")
_LOADED: dict[Path, ctypes.CDLL] = {}


class CLibraryError(RuntimeError):
    """A C library of the project could not be built (the compiler's command and output)."""


def _compiler() -> list[str]:
    return shlex.split(os.environ.get("CC") or "cc")


def _compiler_version(command: Sequence[str]) -> str:
    try:
        done = subprocess.run([*command, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as exc:
        raise CLibraryError(f"no C compiler: `{shlex.join([*command, '--version'])}` failed ({exc}); set $CC") from exc
    return done.stdout.strip()


def library_path(name: str, sources: Sequence[Path]) -> Path:
    """Where the library ``name`` of ``sources`` is (or will be) built: ``<cache>/<name>-<key>/lib<name>.so``."""
    command = _compiler()
    digest = hashlib.sha256()
    for part in (
        *CFLAGS,
        *_LINK,
        shlex.join(command),
        _compiler_version(command),
        platform.system(),
        platform.machine(),
    ):
        digest.update(part.encode() + b"\0")
    for source in sorted(sources, key=lambda p: p.name):
        digest.update(source.name.encode() + b"\0" + source.read_bytes() + b"\0")
    root = Path(os.environ.get(BUILD_DIR_VARIABLE) or user_cache_dir() / "native")
    return root / f"{name}-{digest.hexdigest()[:16]}" / f"lib{name}.so"


def c_library(name: str, sources: Sequence[Path]) -> ctypes.CDLL:
    """The library ``name`` compiled from ``sources`` (``.c`` compiled, ``.h`` in the key), loaded.

    Raises
    ------
    CLibraryError
        The compiler is missing or fails (its command line and output in the message).
    """
    path = library_path(name, sources)
    loaded = _LOADED.get(path)
    if loaded is not None:
        return loaded
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        with exclusive_lock(path.parent / ".lock"):
            if not path.is_file():
                _build(path, sources)
    library = ctypes.CDLL(str(path))
    _LOADED[path] = library
    return library


def _build(path: Path, sources: Sequence[Path]) -> None:
    fd, partial = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    os.close(fd)
    command = [*_compiler(), *CFLAGS, *(str(s) for s in sources if s.suffix == ".c"), "-o", partial, *_LINK]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=300)
        if done.returncode != 0:
            raise CLibraryError(
                f"building {path.name} failed: `{shlex.join(command)}` exited with {done.returncode}:\n"
                f"{done.stdout}{done.stderr}"
            )
        os.replace(partial, path)
    finally:
        if os.path.exists(partial):
            os.unlink(partial)
