"""Build the controller's C core (``controller/csrc``) into a shared library: ``python -m controller.native_build``.

The library is built with the system C compiler (``$CC``, else ``cc``) into a per-user
build cache, once per key, under a file lock, published by an atomic rename (so
concurrent processes build it once and never load a torn file):

    <cache>/ccore-<key>/libccore.so      (+ build.json: what was built, how)

``<cache>`` is ``$COSIM_NATIVE_BUILD_DIR``, else ``<user cache>/native``
(:func:`controller.build_cache.user_cache_dir`, e.g. ``~/.cache/cartpendulum-cosim/native``).
``<key>`` is a SHA-256 prefix of every source file (names and bytes), the compiler and
linker flags, the compiler's command and its ``--version`` text, and the platform
(system, machine). A source edit, another flag or another compiler is a new build;
the :data:`KEPT_BUILDS` newest are kept.

Folders given to :func:`controller.build_cache.add_prebuilt_dir` are searched first for
a ready build of the same sources, flags and platform (their ``build.json`` says so;
the compiler is not asked): an exported controller FMU carries the exporting machine's
library, so a target without a compiler can load it.

A failed build raises :class:`NativeBuildError` with the compiler's command line and
its output. The flags make every warning an error (``-std=c99 -Wall -Wextra
-Wpedantic -Wconversion -Wshadow -Werror``), hide every symbol not marked ``CC_API``
(``-fvisibility=hidden``), keep IEEE arithmetic as written (no ``-ffast-math``, no
contraction into fused multiply-adds: the bits then equal numba's and the Python
reference's order of operations) and link only libm (and libc).

Command line::

    python -m controller.native_build                  # build if missing; print the library's path
    python -m controller.native_build --write-layout   # regenerate controller/core_layout.py
    python -m controller.native_build --check-layout   # exit 1 if core_layout.py is out of date
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from controller.build_cache import exclusive_lock, prebuilt_dirs, user_cache_dir

__all__ = [
    "BUILD_DIR_VARIABLE",
    "CFLAGS",
    "LAYOUT_HEADER",
    "LAYOUT_MODULE",
    "SOURCE_DIR",
    "LayoutEntry",
    "NativeBuildError",
    "Toolchain",
    "build",
    "build_dir",
    "compile_command",
    "find_prebuilt",
    "layout_entries",
    "library_filename",
    "library_path",
    "read_layout",
    "render_layout_module",
    "source_files",
    "sources_key",
    "toolchain",
]

#: The C sources of the core.
SOURCE_DIR = Path(__file__).resolve().with_name("csrc")
#: The one source of the parameter/state/signal layout.
LAYOUT_HEADER = "ccore_layout.h"
#: The Python module generated from :data:`LAYOUT_HEADER`.
LAYOUT_MODULE = Path(__file__).resolve().with_name("core_layout.py")
#: Overrides where the library is built.
BUILD_DIR_VARIABLE = "COSIM_NATIVE_BUILD_DIR"
#: The C compiler's command (split like a shell would); default ``cc``.
COMPILER_VARIABLE = "CC"
#: Builds kept in the build folder (the newest, by the time they were made).
KEPT_BUILDS = 3
#: The name of the build folder's entries: ``ccore-<key>``.
LIBRARY_NAME = "ccore"
_MANIFEST = "build.json"

#: Compiler flags (every platform): C99, warnings as errors, hidden symbols, IEEE arithmetic as written.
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
_LINK_FLAGS: dict[str, tuple[str, ...]] = {
    "Linux": ("-shared", "-Wl,--no-undefined"),
    "Darwin": ("-dynamiclib",),
}
_LIBRARIES: tuple[str, ...] = ("-lm",)


class NativeBuildError(RuntimeError):
    """The C core could not be built (the message has the compiler's command and output)."""


@dataclass(frozen=True)
class Toolchain:
    """The C compiler a build uses.

    Attributes
    ----------
    command : tuple of str
        The compiler's command, e.g. ``("cc",)`` or ``("ccache", "gcc-12")``.
    version : str
        Its ``--version`` output (part of the build key).
    """

    command: tuple[str, ...]
    version: str


_TOOLCHAINS: dict[tuple[str, ...], Toolchain] = {}


def _link_flags() -> tuple[str, ...]:
    system = platform.system()
    flags = _LINK_FLAGS.get(system)
    if flags is None:
        raise NativeBuildError(
            f"building the controller's C core is not supported on {system!r} (Linux and macOS are); use core='python'"
        )
    return flags


def library_filename(name: str = LIBRARY_NAME) -> str:
    """The library's file name on this platform (``libccore.so``, ``libccore.dylib``)."""
    return f"lib{name}.dylib" if platform.system() == "Darwin" else f"lib{name}.so"


def toolchain(command: Sequence[str] | None = None) -> Toolchain:
    """The C compiler ``command`` (default ``$CC``, else ``cc``) and its version, asked once per process.

    Raises
    ------
    NativeBuildError
        The compiler cannot be run.
    """
    if command is None:
        command = shlex.split(os.environ.get(COMPILER_VARIABLE) or "cc")
    key = tuple(command)
    known = _TOOLCHAINS.get(key)
    if known is not None:
        return known
    if not key:
        raise NativeBuildError(f"${COMPILER_VARIABLE} is empty: no C compiler to build the project's C code with")
    query = [*key, "--version"]
    try:
        done = subprocess.run(query, capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as exc:
        raise NativeBuildError(
            f"no C compiler to build the project's C code: `{shlex.join(query)}` failed ({exc}); "
            f"install one or set ${COMPILER_VARIABLE}"
        ) from exc
    if done.returncode != 0:
        raise NativeBuildError(
            f"no C compiler to build the project's C code: `{shlex.join(query)}` exited with "
            f"{done.returncode}:\n{done.stdout}{done.stderr}"
        )
    found = Toolchain(key, done.stdout.strip())
    _TOOLCHAINS[key] = found
    return found


def source_files(source_dir: Path = SOURCE_DIR) -> list[Path]:
    """The C sources and headers in ``source_dir``, sorted by name."""
    files = sorted([*source_dir.glob("*.c"), *source_dir.glob("*.h")], key=lambda p: p.name)
    if not any(p.suffix == ".c" for p in files):
        raise NativeBuildError(f"no C sources in {source_dir}")
    return files


def build_dir() -> Path:
    """Where the libraries are built: ``$COSIM_NATIVE_BUILD_DIR``, else ``<user cache>/native``."""
    override = os.environ.get(BUILD_DIR_VARIABLE)
    if override:
        return Path(override).expanduser().resolve()
    return user_cache_dir() / "native"


@dataclass(frozen=True)
class CLibrary:
    """One shared library of the project's C sources: its name and its files.

    ``sources`` are the ``.c`` files compiled and the ``.h`` files they include: all of
    them are in the key, so an edited header is a new build. The controller's core is
    :data:`CORE`; :mod:`cosim` builds its own libraries (the loop's kernel, the Model
    Exchange step) the same way.
    """

    name: str
    sources: tuple[Path, ...]
    #: What it is, for messages ("the controller's C core")
    description: str = ""

    def sources_key(self) -> str:
        """A SHA-256 prefix of the sources, the flags and the platform: what a ready build must match."""
        digest = hashlib.sha256()
        for part in (
            platform.system(),
            platform.machine(),
            *CFLAGS,
            *_LINK_FLAGS.get(platform.system(), ()),
            *_LIBRARIES,
        ):
            digest.update(part.encode())
            digest.update(b"\0")
        for path in sorted(self.sources, key=lambda p: p.name):
            digest.update(path.name.encode())
            digest.update(b"\0")
            digest.update(path.read_bytes())
            digest.update(b"\0")
        return digest.hexdigest()[:16]

    def path(self, *, build_root: Path | None = None, tools: Toolchain | None = None) -> Path:
        """Where this build of the library lives in the build folder (it may not exist yet)."""
        tools = toolchain() if tools is None else tools
        root = build_dir() if build_root is None else build_root
        return root / f"{self.name}-{_build_key(self.sources_key(), tools)}" / library_filename(self.name)

    def find_prebuilt(self) -> Path | None:
        """A ready build of these sources, flags and platform in a folder of
        :func:`controller.build_cache.add_prebuilt_dir` (no compiler asked), or None."""
        wanted = self.sources_key()
        for folder in prebuilt_dirs():
            for manifest in sorted(folder.glob(f"{self.name}-*/{_MANIFEST}")):
                try:
                    facts = json.loads(manifest.read_text(encoding="utf-8"))
                except (OSError, ValueError):
                    continue
                candidate = manifest.with_name(library_filename(self.name))
                if isinstance(facts, dict) and facts.get("sources_key") == wanted and candidate.is_file():
                    return candidate
        return None

    def build(self, *, build_root: Path | None = None, tools: Toolchain | None = None) -> Path:
        """Build the library unless this build exists; return its path.

        Raises
        ------
        NativeBuildError
            No compiler, an unsupported platform, or the compiler failed (its command and
            output are in the message; nothing is left in the build folder).
        """
        tools = toolchain() if tools is None else tools
        path = self.path(build_root=build_root, tools=tools)
        if path.is_file():
            return path
        root = path.parent.parent
        root.mkdir(parents=True, exist_ok=True)
        with exclusive_lock(root / f".{self.name}.lock"):
            if path.is_file():  # built by another process while this one waited
                return path
            staging = Path(tempfile.mkdtemp(prefix=f".{self.name}-", dir=root))
            try:
                self._compile(staging / path.name, tools)
                with contextlib.suppress(FileNotFoundError):
                    shutil.rmtree(path.parent)  # a torn earlier attempt: never loaded, since it had no library
                os.replace(staging, path.parent)
                _remove_old_builds(path.parent, self.name)
            finally:
                shutil.rmtree(staging, ignore_errors=True)
        return path

    def _compile(self, built: Path, tools: Toolchain) -> None:
        command = compile_command(self.sources, built, tools)
        what = f"building {self.description or library_filename(self.name)}"
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=built.parent)
        except (OSError, subprocess.SubprocessError) as exc:
            raise NativeBuildError(f"{what} failed:\n  $ {shlex.join(command)}\n{exc}") from exc
        output = (done.stdout + done.stderr).strip()
        if done.returncode != 0 or not built.is_file():
            raise NativeBuildError(f"{what} failed (exit code {done.returncode}):\n  $ {shlex.join(command)}\n{output}")
        manifest = {
            "sources_key": self.sources_key(),
            "sources": [p.name for p in self.sources],
            "compiler": list(tools.command),
            "flags": [*CFLAGS, *_link_flags(), *_LIBRARIES],
            "compiler_version": tools.version,
            "platform": [platform.system(), platform.machine()],
        }
        (built.parent / _MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")


def _build_key(source_key: str, tools: Toolchain) -> str:
    digest = hashlib.sha256()
    for part in (source_key, *tools.command, tools.version):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()[:16]


def _core(source_dir: Path) -> CLibrary:
    return CLibrary(LIBRARY_NAME, tuple(source_files(source_dir)), "the controller's C core")


def sources_key(source_dir: Path = SOURCE_DIR) -> str:
    """The controller core's :meth:`CLibrary.sources_key` (of the sources in ``source_dir``)."""
    return _core(source_dir).sources_key()


def library_path(
    *, source_dir: Path = SOURCE_DIR, build_root: Path | None = None, tools: Toolchain | None = None
) -> Path:
    """Where this build of the controller core lives (:meth:`CLibrary.path`)."""
    return _core(source_dir).path(build_root=build_root, tools=tools)


def find_prebuilt(*, source_dir: Path = SOURCE_DIR) -> Path | None:
    """A ready build of the controller core (:meth:`CLibrary.find_prebuilt`), or None."""
    return _core(source_dir).find_prebuilt()


def compile_command(sources: Sequence[Path], output: Path, tools: Toolchain) -> list[str]:
    """The compiler's command line that builds ``output`` from ``sources`` (the ``.c`` files)."""
    c_files = [str(p) for p in sources if p.suffix == ".c"]
    return [*tools.command, *CFLAGS, *_link_flags(), "-o", str(output), *c_files, *_LIBRARIES]


def build(*, source_dir: Path = SOURCE_DIR, build_root: Path | None = None, tools: Toolchain | None = None) -> Path:
    """Build the controller core unless this build exists; return its path (:meth:`CLibrary.build`)."""
    return _core(source_dir).build(build_root=build_root, tools=tools)


def _remove_old_builds(current: Path, name: str) -> None:
    """Keep the :data:`KEPT_BUILDS` newest builds of ``name`` (``current`` among them); a
    removed build still loaded by a running process stays mapped there."""
    builds = sorted(
        (p for p in current.parent.glob(f"{name}-*") if p.is_dir() and p != current),
        key=lambda p: p.stat().st_mtime,
        reverse=True,
    )
    for old in builds[KEPT_BUILDS - 1 :]:
        shutil.rmtree(old, ignore_errors=True)


# ----------------------------------------------------------------------------- the layout


@dataclass(frozen=True)
class LayoutEntry:
    """One ``X(CC_NAME, value)`` entry of :data:`LAYOUT_HEADER`.

    Attributes
    ----------
    name : str
        Without the ``CC_`` prefix, e.g. ``"PROPOSED_P_A"``.
    value : int
    comment : str
        Its comment in the header ("" if none).
    section : str
        The header's section title above it.
    """

    name: str
    value: int
    comment: str
    section: str


_ENTRY = re.compile(r"X\(\s*CC_(\w+)\s*,\s*(-?\d+)\s*\)\s*(?:/\*(.*?)\*/)?")
_SECTION = re.compile(r"^/\*\s*---\s*(.*?)\s*-*\s*\*/\s*$")


def layout_entries(header_text: str) -> list[LayoutEntry]:
    """The entries of the layout header ``header_text``, in order.

    Raises
    ------
    ValueError
        A name appears twice, or a line of an ``X(...)`` list is not of the form
        ``X(CC_NAME, integer)``.
    """
    entries: list[LayoutEntry] = []
    section = ""
    in_list = False  # inside a `#define CC_LAYOUT_...(X) \` list
    for line in header_text.splitlines():
        text = line.strip()
        if not in_list:
            heading = _SECTION.match(text)
            if heading:
                section = heading.group(1)
            in_list = text.startswith("#define CC_LAYOUT_") and text.endswith("\\")
            continue
        in_list = text.endswith("\\")
        if "X(" not in text:
            continue
        match = _ENTRY.fullmatch(text.rstrip("\\").strip())
        if match is None:
            raise ValueError(f"{LAYOUT_HEADER}: not of the form X(CC_NAME, integer) /* comment */: {text!r}")
        entries.append(LayoutEntry(match.group(1), int(match.group(2)), (match.group(3) or "").strip(), section))
    names = [e.name for e in entries]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"{LAYOUT_HEADER}: entries named twice: {repeated}")
    return entries


def read_layout(source_dir: Path = SOURCE_DIR) -> dict[str, int]:
    """The layout of ``source_dir``'s header, name (without ``CC_``) to value."""
    text = (source_dir / LAYOUT_HEADER).read_text(encoding="utf-8")
    return {e.name: e.value for e in layout_entries(text)}


def render_layout_module(entries: Sequence[LayoutEntry]) -> str:
    """The text of :data:`LAYOUT_MODULE` for ``entries``."""
    lines = [
        '"""The C core\'s layout: offsets into each controller\'s ``par``, ``state`` and ``sig``, and the sign codes.',
        "",
        f"Generated from ``controller/csrc/{LAYOUT_HEADER}`` by ``python -m controller.native_build",
        "--write-layout``; do not edit. tests/test_controller_core.py checks that it is up to date,",
        "and :func:`controller.native.load` that the built library agrees with it.",
        '"""',
        "",
        "from typing import Final",
    ]
    section = None
    for entry in entries:
        if entry.section != section:
            section = entry.section
            lines += ["", f"# --- {section}"]
        comment = f"  # {entry.comment}" if entry.comment else ""
        lines.append(f"{entry.name}: Final = {entry.value}{comment}")
    return "\n".join(lines) + "\n"


def _layout_module_text(source_dir: Path = SOURCE_DIR) -> str:
    return render_layout_module(layout_entries((source_dir / LAYOUT_HEADER).read_text(encoding="utf-8")))


def main(argv: Sequence[str]) -> int:
    """The command line (see the module docstring); returns the exit code."""
    if list(argv) == ["--write-layout"]:
        LAYOUT_MODULE.write_text(_layout_module_text(), encoding="utf-8")
        print(f"wrote {LAYOUT_MODULE}")
        return 0
    if list(argv) == ["--check-layout"]:
        if LAYOUT_MODULE.read_text(encoding="utf-8") != _layout_module_text():
            print(f"{LAYOUT_MODULE} is out of date: run python -m controller.native_build --write-layout")
            return 1
        return 0
    if argv:
        print("usage: python -m controller.native_build [--write-layout | --check-layout]", file=sys.stderr)
        return 2
    try:
        print(build())
    except NativeBuildError as exc:
        print(f"controller.native_build: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
