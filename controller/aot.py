"""numba kernels compiled ahead of time, loaded without numba.

Even with numba's on-disk cache (``cache=True``), a process pays about 2.5 s before
its first kernel call: importing numba (which imports ``scipy.linalg`` for its BLAS
check) and building numba's typing and target contexts. That is most of a whole
``cosim run``. An extension module built by ``numba.pycc`` from the very same
functions (the same source, the same LLVM, the same floating-point order) loads in a
few milliseconds, and numba is then needed only to build it.

An :class:`AotModule` names such a module: its table module (the numba source), the
functions it exports with their signatures (written in a small notation, so that
checking arguments needs no numba either), and the modules whose files make up its
code. :meth:`AotModule.load` returns

- the built extension, when a build of exactly these sources (SHA-256 of the files,
  numba's and Python's versions, the platform) exists;
- otherwise it builds one first (in a child process, under a file lock, published by
  an atomic rename, so concurrent processes build it once and never load a torn
  file), then loads it;
- the table module itself (numba's JIT, the reference), when
  ``$COSIM_KERNELS=jit``, or when the build failed (a warning names its log).

Either way the caller gets an object with the exported names as attributes, called
alike. An exported function checks nothing about its arguments (a wrong dtype, a
strided array or a list where an array is declared reads memory as the wrong type), so
callers pass exactly the declared types; :meth:`AotModule.check_arguments` verifies
them once per run where they are assembled.

Signature notation: ``(result, (argument, ...))`` with the types ``f8``, ``i8`` and
``bool`` (scalars), ``f8[:]``, ``i8[:]``, ``f8[:,:]`` (C-contiguous arrays), prefixed
``readonly`` for an array the function only reads (it then also takes a read-only
array); a result is a type, ``none`` or a tuple such as ``(i8, i8, i8)``.

Builds go to ``$COSIM_KERNEL_BUILD_DIR``, else ``<checkout>/build/kernels`` in a checkout
(removed by ``make clean``), else the user cache (``$XDG_CACHE_HOME/cartpendulum-cosim/kernels``).
``make kernels`` builds them (:mod:`controller.build_kernels`) before ``make run`` and ``make test``.
Folders given to :func:`add_prebuilt_dir` are searched first for a build of the same key
(read-only: nothing is built there): an exported controller FMU carries the build of the
machine it was exported on.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.machinery
import importlib.util
import os
import platform
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from controller.build_cache import DISTRIBUTION, add_prebuilt_dir, exclusive_lock, prebuilt_dirs, user_cache_dir

__all__ = [
    "AotBuildError",
    "AotModule",
    "add_prebuilt_dir",
    "build_dir",
    "exclusive_lock",
    "parse_kernel_type",
    "prebuilt_dirs",
    "user_cache_dir",
]

#: ``$COSIM_KERNELS=jit`` makes every AotModule load numba's JIT functions instead.
BACKEND_VARIABLE = "COSIM_KERNELS"
#: Overrides where the modules are built.
BUILD_DIR_VARIABLE = "COSIM_KERNEL_BUILD_DIR"
#: Builds of one module kept in the build folder (the newest, by the time they were made).
KEPT_BUILDS = 3
_LOG_TAIL_LINES = 30


def build_dir() -> Path:
    """Where the ahead-of-time modules are built (see the module docstring for the order)."""
    override = os.environ.get(BUILD_DIR_VARIABLE)
    if override:
        return Path(override).expanduser().resolve()
    root = Path(__file__).resolve().parents[1]
    try:
        in_checkout = f'name = "{DISTRIBUTION}"' in (root / "pyproject.toml").read_text(encoding="utf-8")
    except OSError:
        in_checkout = False
    if in_checkout:
        return root / "build" / "kernels"
    return user_cache_dir() / "kernels"


def _module_file(name: str) -> Path:
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        raise ImportError(f"no source file for the kernel module {name!r}")
    return Path(spec.origin)


@dataclass(frozen=True)
class AotModule:
    """An ahead-of-time compiled kernel module.

    Parameters
    ----------
    name : str
        The extension's name (a valid identifier; its file is ``<name><EXT_SUFFIX>``).
    table : str
        The numba source module: it defines each exported function (``@njit``).
    sources : sequence of str
        Every module whose code is compiled into the extension (the table first); a
        change to any of their files makes a new build.
    exports : mapping
        Exported name to signature ``(result, (argument, ...))`` in the notation of the
        module docstring, e.g. ``("f8", ("readonly f8[:]", "f8"))``.
    """

    name: str
    table: str
    sources: Sequence[str]
    exports: Mapping[str, tuple[str, Sequence[str]]]

    def key(self) -> str:
        """The build key: a SHA-256 prefix of the sources, this file and the toolchain versions."""
        digest = hashlib.sha256()
        numba_spec = importlib.util.find_spec("numba")
        numba_version = ""
        if numba_spec is not None and numba_spec.origin is not None:
            version_file = Path(numba_spec.origin).with_name("_version.py")
            with contextlib.suppress(OSError):
                numba_version = version_file.read_text(encoding="utf-8")
        for part in (sys.version, sys.platform, platform.machine(), numba_version, self.name, repr(self.exports)):
            digest.update(part.encode())
            digest.update(b"\0")
        for path in [Path(__file__), *(_module_file(m) for m in self.sources)]:
            digest.update(path.read_bytes())
            digest.update(b"\0")
        return digest.hexdigest()[:16]

    def path(self) -> Path:
        """Where this build of the extension lives (it may not exist yet)."""
        suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
        return build_dir() / f"{self.name}-{self.key()}" / f"{self.name}{suffix}"

    def prebuilt_path(self, path: Path | None = None) -> Path | None:
        """This build (:meth:`path`, or ``path``) in a folder of :func:`add_prebuilt_dir`, if one holds it."""
        path = self.path() if path is None else path
        for folder in prebuilt_dirs():
            candidate = folder / path.parent.name / path.name
            if candidate.is_file():
                return candidate
        return None

    def load(self) -> Any:
        """The built extension (built first if missing), or the JIT table module (see the module docstring)."""
        if os.environ.get(BACKEND_VARIABLE, "").strip().lower() == "jit":
            return importlib.import_module(self.table)
        cached = _LOADED.get(self.name)
        if cached is not None:
            return cached
        path = self.path()
        prebuilt = self.prebuilt_path(path)
        if prebuilt is not None:
            try:
                module = _import_extension(self.name, prebuilt)
            except ImportError as exc:  # built elsewhere: e.g. against a newer C library than this one
                warnings.warn(
                    f"the ready build of the compiled kernels {self.name!r} at {prebuilt} does not load here "
                    f"({exc}); using this machine's own build instead",
                    RuntimeWarning,
                    stacklevel=2,
                )
            else:
                _LOADED[self.name] = module
                return module
        if not path.is_file():
            try:
                self.build(path)
            except AotBuildError as exc:
                warnings.warn(f"{exc}; using numba's JIT instead", RuntimeWarning, stacklevel=2)
                module = importlib.import_module(self.table)
                _LOADED[self.name] = module  # not tried again by this process (a sweep's child: every sample)
                return module
        module = _import_extension(self.name, path)
        _LOADED[self.name] = module
        return module

    def ensure_built(self) -> bool:
        """Build the extension now if it is missing (nothing with ``COSIM_KERNELS=jit``);
        False if that failed (a later :meth:`load` then warns and runs the JIT).

        For a process that is about to start children which load it: a child building
        it (a minute on a slow machine) would look hung to a watchdog."""
        if os.environ.get(BACKEND_VARIABLE, "").strip().lower() == "jit" or self.path().is_file():
            return True
        try:
            self.build()
        except AotBuildError:
            return False
        return True

    def build(self, path: Path | None = None) -> Path:
        """Build the extension at ``path`` (default :meth:`path`) unless it is there already."""
        path = self.path() if path is None else path
        path.parent.parent.mkdir(parents=True, exist_ok=True)
        with exclusive_lock(path.parent.parent / f".{self.name}.lock"):
            if path.is_file():  # built by another process while this one waited
                return path
            python = _python_interpreter()
            if python is None:  # e.g. an FMU's Python embedded in another program
                raise AotBuildError(
                    f"building the compiled kernels {self.name!r} needs a Python interpreter to run; "
                    f"sys.executable is {sys.executable!r}"
                )
            staging = Path(tempfile.mkdtemp(prefix=f".{self.name}-", dir=path.parent.parent))
            try:
                scratch = staging / "tmp"
                scratch.mkdir()
                log = staging / "build.log"
                with log.open("w") as handle:
                    done = subprocess.run(
                        [python, "-m", "controller.build_kernels", "--compile", repr(self), str(staging)],
                        stdout=handle,
                        stderr=subprocess.STDOUT,
                        env={
                            **os.environ,
                            "PYTHONPATH": _import_root() + os.pathsep + os.environ.get("PYTHONPATH", ""),
                            # numba.pycc's compiler check leaves its temporary folders behind
                            # (temp.c, temp.o): they go into this folder, removed below
                            "TMPDIR": str(scratch),
                            "PYTHONUNBUFFERED": "1",  # a killed build still leaves its log
                        },
                    )
                built = staging / path.name
                if done.returncode != 0 or not built.is_file():
                    kept = path.parent.parent / f"{self.name}-failed.log"
                    shutil.copyfile(log, kept)
                    tail = "".join(log.read_text(errors="replace").splitlines(keepends=True)[-_LOG_TAIL_LINES:])
                    raise AotBuildError(
                        f"building the compiled kernels {self.name!r} failed (exit code {done.returncode}); "
                        f"log: {kept}\n{tail}"
                    )
                log.unlink()
                shutil.rmtree(scratch, ignore_errors=True)
                with contextlib.suppress(FileNotFoundError):
                    shutil.rmtree(path.parent)  # a torn earlier attempt: never loaded, since it had no file
                os.replace(staging, path.parent)
                self._remove_old_builds(path.parent)
            finally:
                shutil.rmtree(staging, ignore_errors=True)
        return path

    def _remove_old_builds(self, current: Path) -> None:
        """Keep the :data:`KEPT_BUILDS` newest builds of this module (``current`` among
        them): each edit of a kernel's source, or a new numba, is a new build (about
        1.5 MB), and they had piled up. An older build still loaded by a running process
        stays usable there (a removed file stays mapped); on Windows it stays put."""
        builds = sorted(
            (p for p in current.parent.glob(f"{self.name}-*") if p.is_dir() and p != current),
            key=lambda p: p.stat().st_mtime,
            reverse=True,
        )
        for old in builds[KEPT_BUILDS - 1 :]:
            shutil.rmtree(old, ignore_errors=True)

    def check_arguments(self, function: str, arguments: Sequence[Any]) -> None:
        """Raise TypeError unless ``arguments`` have the types ``function`` declares.

        Where the arguments of an exported function are assembled (once per run, not
        per call): the compiled code would misread anything else.
        """
        import numpy as np

        _, declared = self.exports[function]
        if len(arguments) != len(declared):
            raise TypeError(f"{function}: {len(declared)} arguments declared, {len(arguments)} given")
        for position, (value, spec) in enumerate(zip(arguments, declared, strict=True)):
            kind = parse_kernel_type(spec)
            where = f"{function}: argument {position} ({spec})"
            if kind.ndim == 0:
                if isinstance(value, np.ndarray) or not isinstance(value, (int, float, bool, np.number, np.bool_)):
                    raise TypeError(f"{where} must be a scalar, got {type(value).__name__}")
                continue
            if not isinstance(value, np.ndarray):
                raise TypeError(f"{where} must be a numpy array, got {type(value).__name__}")
            if value.dtype != np.dtype(kind.dtype) or value.ndim != kind.ndim or not value.flags.c_contiguous:
                raise TypeError(
                    f"{where} must be a C-contiguous {kind.dtype} array of {kind.ndim} dimension(s), got "
                    f"{value.dtype} of {value.ndim} (contiguous: {value.flags.c_contiguous})"
                )
            if not kind.readonly and not value.flags.writeable:
                raise TypeError(f"{where} is written by the kernel, but the array is read-only")


@dataclass(frozen=True)
class KernelType:
    dtype: str  # "float64", "int64", "bool"
    ndim: int
    readonly: bool


_SCALARS = {"f8": "float64", "i8": "int64", "bool": "bool"}


def parse_kernel_type(spec: str) -> KernelType:
    """The dtype, dimensions and read-only flag of one type in the signature notation."""
    text = spec.strip()
    readonly = text.startswith("readonly ")
    if readonly:
        text = text[len("readonly ") :].strip()
    base, _, dims = text.partition("[")
    if base not in _SCALARS or (readonly and not dims):
        raise ValueError(f"unknown kernel type {spec!r}")
    ndim = 0 if not dims else dims.count(":")
    if dims and dims.rstrip("]").replace(" ", "") not in (":", ":,:"):
        raise ValueError(f"unknown kernel type {spec!r}")
    return KernelType(_SCALARS[base], ndim, readonly)


class AotBuildError(RuntimeError):
    """numba.pycc could not build a kernel module (the message names the log)."""


_LOADED: dict[str, ModuleType] = {}


def _python_interpreter() -> str | None:
    """``sys.executable`` if it is a Python interpreter (not a program embedding Python)."""
    executable = sys.executable
    return executable if executable and Path(executable).name.lower().startswith("python") else None


def _import_root() -> str:
    """The folder from which ``controller`` is importable (for the build's child process)."""
    return str(Path(__file__).resolve().parents[1])


def _import_extension(name: str, path: Path) -> ModuleType:
    loader = importlib.machinery.ExtensionFileLoader(name, str(path))
    spec = importlib.util.spec_from_file_location(name, path, loader=loader)
    if spec is None:
        raise ImportError(f"cannot load the compiled kernels at {path}")
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module
