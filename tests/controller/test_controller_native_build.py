"""The controller's C core as a library: its one layout, its build, its binary.

- the layout of ``controller/csrc/ccore_layout.h`` is the one source: the generated
  ``controller/core_layout.py`` and the built library's table agree with it, and a change
  on either side is caught;
- the build is keyed, made once, fails with the compiler's command and output, and the
  library needs only libc and libm and exports only ``cc_*``.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import controller.build_cache as build_cache
from controller import core_layout as CL
from controller import native, native_build
from controller.native_build import LAYOUT_HEADER, SOURCE_DIR, NativeBuildError, Toolchain

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def library() -> native.NativeLibrary:
    return native.load()


def _copy_sources(tmp_path: Path) -> Path:
    copy = tmp_path / "csrc"
    shutil.copytree(SOURCE_DIR, copy)
    return copy


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text(encoding="utf-8")
    assert text.count(old) == 1, (path.name, old)
    path.write_text(text.replace(old, new), encoding="utf-8")


# ------------------------------------------------------------------------------ the layout


def test_the_generated_layout_module_is_up_to_date():
    entries = native_build.layout_entries((SOURCE_DIR / LAYOUT_HEADER).read_text(encoding="utf-8"))
    assert native_build.render_layout_module(entries) == native_build.LAYOUT_MODULE.read_text(encoding="utf-8")
    assert native.python_layout() == {e.name: e.value for e in entries}
    assert len(entries) > 80 and CL.PROPOSED_P_A == 0 and CL.PROPOSED_PAR_SIZE == 81


def test_a_changed_header_is_caught_by_the_generated_module_check(tmp_path):
    copy = _copy_sources(tmp_path)
    _edit(copy / LAYOUT_HEADER, "X(CC_PROPOSED_P_UMAX, 79)", "X(CC_PROPOSED_P_UMAX, 78)")
    changed = native_build.read_layout(copy)
    assert native.layout_differences(changed, native.python_layout()) == [
        "PROPOSED_P_UMAX: 78 in the header, 79 in Python"
    ]
    entries = native_build.layout_entries((copy / LAYOUT_HEADER).read_text(encoding="utf-8"))
    assert native_build.render_layout_module(entries) != native_build.LAYOUT_MODULE.read_text(encoding="utf-8")


def test_layout_differences_name_missing_and_changed_entries():
    header = {"A": 1, "B": 2, "C": 3}
    assert native.layout_differences(header, dict(header)) == []
    assert native.layout_differences(header, {"A": 1, "B": 5, "D": 4}) == [
        "B: 2 in the header, 5 in Python",
        "C: 3 in the header, missing in Python",
        "D: 4 in Python, missing in the header",
    ]


def test_a_malformed_layout_line_is_refused():
    text = "#define CC_LAYOUT_X(X) \\\n    X(CC_A, 0) \\\n    X(CC_B, two)\n"
    with pytest.raises(ValueError, match=r"not of the form X\(CC_NAME, integer\).*CC_B, two"):
        native_build.layout_entries(text)
    with pytest.raises(ValueError, match="named twice"):
        native_build.layout_entries("#define CC_LAYOUT_X(X) \\\n    X(CC_A, 0) \\\n    X(CC_A, 1)\n")


def test_the_built_library_carries_the_header_layout(library):
    assert library.layout() == native_build.read_layout()
    assert library.abi_version() == native.ABI_VERSION


def test_a_library_of_another_layout_is_refused_at_load(tmp_path, library, monkeypatch):
    # a Python copy that differs from the library: the load check names it
    monkeypatch.setattr(CL, "SMC_P_KS", 11)
    with pytest.raises(native.NativeLayoutError, match=r"SMC_P_KS: 10 in the header, 11 in Python"):
        native.open_library(library.path)
    monkeypatch.undo()
    # a library built from a changed header: refused likewise
    copy = _copy_sources(tmp_path)
    _edit(copy / LAYOUT_HEADER, "X(CC_LINEAR_SIG_SIZE, 1)", "X(CC_LINEAR_SIG_SIZE, 2)")
    built = native_build.build(source_dir=copy, build_root=tmp_path / "builds")
    with pytest.raises(native.NativeLayoutError, match=r"LINEAR_SIG_SIZE: 2 in the header, 1 in Python"):
        native.open_library(built)


# ------------------------------------------------------------------------------- the build


def test_a_build_failure_names_the_command_and_the_compiler_output(tmp_path):
    copy = _copy_sources(tmp_path)
    # an unused variable: a warning, so an error under -Werror
    _edit(
        copy / "ccore_baselines.c",
        "    (void)state;\n    (void)r;\n    const double *H",
        "    int unused_here = 1;\n    (void)state;\n    (void)r;\n    const double *H",
    )
    root = tmp_path / "builds"
    with pytest.raises(NativeBuildError) as failure:
        native_build.build(source_dir=copy, build_root=root)
    message = str(failure.value)
    assert "building the controller's C core failed (exit code 1)" in message
    assert re.search(r"\$ cc .*-std=c99 .*-Werror .*ccore_baselines\.c .*-lm", message), message
    assert "unused_here" in message and "ccore_baselines.c" in message  # the compiler's own diagnostic
    assert [p.name for p in root.iterdir()] == [".ccore.lock"]  # nothing half-built left behind


def test_a_missing_compiler_is_named():
    with pytest.raises(NativeBuildError, match=r"no C compiler .*`/nonexistent/cc --version` failed"):
        native_build.toolchain(["/nonexistent/cc"])


def test_the_build_key_covers_sources_flags_and_compiler(tmp_path, monkeypatch):
    tools = native_build.toolchain()
    base = native_build.library_path(build_root=tmp_path, tools=tools)
    assert base.parent.name.startswith("ccore-") and base.name == "libccore.so"
    assert native_build.library_path(build_root=tmp_path, tools=tools) == base  # stable
    other_compiler = Toolchain(tools.command, tools.version + " (patched)")
    assert native_build.library_path(build_root=tmp_path, tools=other_compiler) != base
    assert native_build.library_path(build_root=tmp_path, tools=Toolchain(("gcc-12",), tools.version)) != base
    copy = _copy_sources(tmp_path)
    assert native_build.library_path(source_dir=copy, build_root=tmp_path, tools=tools) == base
    (copy / "ccore_blocks.c").write_text((copy / "ccore_blocks.c").read_text() + "\n", encoding="utf-8")
    assert native_build.library_path(source_dir=copy, build_root=tmp_path, tools=tools) != base
    monkeypatch.setattr(native_build, "CFLAGS", (*native_build.CFLAGS, "-O3"))
    assert native_build.library_path(build_root=tmp_path, tools=tools) != base


def test_the_flags_are_the_strict_ones():
    for flag in ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wshadow", "-Werror"):
        assert flag in native_build.CFLAGS
    assert "-fvisibility=hidden" in native_build.CFLAGS and "-ffp-contract=off" in native_build.CFLAGS


_BUILD_IN = """
import sys
from pathlib import Path
from controller import native_build
print(native_build.build(build_root=Path(sys.argv[1])))
"""


def test_concurrent_builds_build_once(tmp_path):
    root = tmp_path / "shared"
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    children = [
        subprocess.Popen([sys.executable, "-c", _BUILD_IN, str(root)], stdout=subprocess.PIPE, text=True, env=env)
        for _ in range(2)
    ]
    paths = {child.communicate(timeout=300)[0].strip() for child in children}
    assert all(child.returncode == 0 for child in children)
    assert len(paths) == 1
    built = Path(paths.pop())
    assert built.is_file()
    assert sorted(p.name for p in root.iterdir()) == [".ccore.lock", built.parent.name]  # no staging left
    facts = json.loads((built.parent / "build.json").read_text())
    assert facts["sources_key"] == native_build.sources_key()
    assert "-Werror" in facts["flags"] and facts["compiler"] == ["cc"]
    mtime = built.stat().st_mtime_ns
    assert native_build.build(build_root=root) == built and built.stat().st_mtime_ns == mtime  # not rebuilt


def test_the_make_style_entry_point_builds_and_prints_the_library(library, tmp_path):
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "COSIM_NATIVE_BUILD_DIR": str(tmp_path / "b")}
    done = subprocess.run(
        [sys.executable, "-m", "controller.native_build"], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stderr
    printed = Path(done.stdout.strip())
    assert printed.is_file() and printed.parent.parent == tmp_path / "b"
    check = subprocess.run(
        [sys.executable, "-m", "controller.native_build", "--check-layout"], capture_output=True, env=env, timeout=60
    )
    assert check.returncode == 0


def test_a_ready_build_is_used_only_for_the_same_sources(library, tmp_path, monkeypatch):
    monkeypatch.setattr(build_cache, "_PREBUILT_DIRS", [])
    ready = tmp_path / "ready"
    shutil.copytree(library.path.parent, ready / library.path.parent.name)
    other = tmp_path / "other"
    shutil.copytree(library.path.parent, other / "ccore-0000000000000000")
    manifest = other / "ccore-0000000000000000" / "build.json"
    manifest.write_text(json.dumps({**json.loads(manifest.read_text()), "sources_key": "0" * 16}))
    build_cache.add_prebuilt_dir(other)
    assert native_build.find_prebuilt() is None
    build_cache.add_prebuilt_dir(ready)
    assert native_build.find_prebuilt() == ready / library.path.parent.name / library.path.name


# ------------------------------------------------------------------------------ the binary


def _readelf(*args: str) -> str:
    if shutil.which("readelf") is None:
        pytest.skip("readelf (binutils) is not installed")
    return subprocess.run(["readelf", *args], capture_output=True, text=True, check=True).stdout


def _needed(path: Path) -> list[str]:
    """The NEEDED entries of the ELF file ``path``'s dynamic section."""
    return re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", _readelf("-d", str(path)))


def test_the_library_needs_only_libc_and_libm(library):
    needed = _needed(library.path)
    assert needed and set(needed) <= {"libc.so.6", "libm.so.6"}, needed
    assert "libm.so.6" in needed
    # the check can fail: ctypes' own extension needs libffi besides libc
    import _ctypes

    other = _needed(Path(_ctypes.__file__))
    assert other and not set(other) <= {"libc.so.6", "libm.so.6"}, other


def test_the_library_exports_only_its_interface(library):
    defined = set()
    for line in _readelf("--dyn-syms", "-W", str(library.path)).splitlines():
        fields = line.split()
        # Num: Value Size Type Bind Vis Ndx Name
        if len(fields) >= 8 and fields[3] == "FUNC" and fields[4] == "GLOBAL" and fields[6] != "UND":
            defined.add(fields[7])
    expected = {
        "cc_abi_version",
        "cc_layout",
        "cc_sign",
        "cc_sym4_min_eigenvalue",
        "cc_reference_step",
        "cc_reference_trajectory",
        *(f"cc_{kind}_{what}" for kind in ("proposed", "linear", "smc") for what in ("reset", "step")),
    }
    assert defined == expected
