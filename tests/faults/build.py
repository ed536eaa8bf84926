"""Build the faulty test FMU ``FaultyPlant`` (Co-Simulation, Linux x86_64) from C.

One shared library per FMI version is compiled from ``faulty_core.h`` and
``faulty_fmi<N>.c`` with ``gcc -fvisibility=hidden`` (only the ``fmi2*``/``fmi3*`` API,
marked by the standard headers bundled with fmpy, is exported) and cached under
``<out_dir>/lib-<source hash>/``. Each call of :func:`build_faulty_fmu` packs that same
binary with the standard ``modelDescription.xml`` and a ``resources/fault.txt`` naming
the mode, the fault time and the slow-mode delay into
``<out_dir>/FaultyPlant-fmi<N>-<mode>-<hash>.fmu``; the hash covers the sources, this
file and the fault settings, so an archive is reused only while all are unchanged.
Archives are written atomically (temporary name, then rename), so parallel test
processes never see a torn file.
"""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
import zipfile
from pathlib import Path

import fmpy

HERE = Path(__file__).resolve().parent
MODEL_IDENTIFIER = "FaultyPlant"
CORE_SOURCE = HERE / "faulty_core.h"
FRONT_ENDS = {2: HERE / "faulty_fmi2.c", 3: HERE / "faulty_fmi3.c"}
MODEL_DESCRIPTIONS = {2: HERE / "modelDescription2.xml", 3: HERE / "modelDescription3.xml"}
#: fmpy's bundled FMI 2.0 and 3.0 headers.
FMI_HEADERS = Path(fmpy.__file__).resolve().parent / "c-code"

#: The fault modes, in the order of the ``fault_mode`` parameter's codes (0, 1, ...).
FAULT_MODES: tuple[str, ...] = (
    "none",
    "crash",
    "abort",
    "hang",
    "nan",
    "warning",
    "discard",
    "error",
    "fatal",
    "crash_in_free",
    "hang_in_instantiate",
    "slow",
)


class FaultyBuildError(RuntimeError):
    """Compiling or packaging the faulty test FMU failed."""


def _digest(*parts: bytes) -> str:
    digest = hashlib.sha256()
    for part in parts:
        digest.update(len(part).to_bytes(8, "little"))
        digest.update(part)
    return digest.hexdigest()[:16]


def _source_hash(fmi_version: int) -> str:
    paths = (CORE_SOURCE, FRONT_ENDS[fmi_version], MODEL_DESCRIPTIONS[fmi_version], Path(__file__))
    return _digest(*(p.name.encode() + b"\0" + p.read_bytes() for p in paths), fmpy.platform.encode())


def _check_platform() -> None:
    if fmpy.platform != "linux64":
        raise FaultyBuildError(f"the faulty test FMU is built for linux64 only; this platform is {fmpy.platform}")


def build_library(fmi_version: int, out_dir: Path) -> Path:
    """Compile the shared library of the FMI version ``fmi_version`` (cached).

    Returns
    -------
    Path
        ``out_dir/lib-<hash>/FaultyPlant.so``.

    Raises
    ------
    FaultyBuildError
        On an unsupported version or platform, or a compiler failure (its output quoted).
    """
    if fmi_version not in FRONT_ENDS:
        raise FaultyBuildError(f"fmi_version = {fmi_version!r}: expected 2 or 3")
    _check_platform()
    folder = Path(out_dir) / f"lib{fmi_version}-{_source_hash(fmi_version)}"
    library = folder / f"{MODEL_IDENTIFIER}{fmpy.sharedLibraryExtension}"
    if library.is_file():
        return library
    folder.mkdir(parents=True, exist_ok=True)
    partial = folder / f".{library.name}.{os.getpid()}.partial"
    command = [
        "gcc",
        "-std=c99",
        "-D_POSIX_C_SOURCE=200809L",
        "-O2",
        "-g",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-fPIC",
        "-shared",
        "-fvisibility=hidden",
        f"-I{FMI_HEADERS}",
        f"-I{HERE}",
        str(FRONT_ENDS[fmi_version]),
        "-o",
        str(partial),
        "-lm",
    ]
    completed = subprocess.run(command, capture_output=True, text=True, check=False)
    if completed.returncode != 0:
        partial.unlink(missing_ok=True)
        raise FaultyBuildError(
            f"compiling {FRONT_ENDS[fmi_version].name} failed (exit {completed.returncode}):\n"
            f"{' '.join(command)}\n{completed.stdout}{completed.stderr}"
        )
    os.replace(partial, library)
    return library


def fault_file_text(mode: str, *, fault_time: float, slow_ms: float) -> str:
    """The text of ``resources/fault.txt`` for these settings."""
    return (
        "# FaultyPlant fault settings, read by fmi*Instantiate (tests/faults/build.py)\n"
        f"mode = {mode}\nfault_time = {float(fault_time)!r}\nslow_ms = {float(slow_ms)!r}\n"
    )


def build_faulty_fmu(
    mode: str = "none", *, fault_time: float = 1.0, slow_ms: float = 0.0, fmi_version: int = 2, out_dir: Path
) -> Path:
    """Package ``FaultyPlant`` with the fault mode ``mode``; return the ``.fmu`` path.

    Parameters
    ----------
    mode : str
        One of :data:`FAULT_MODES`.
    fault_time : float
        Simulated time (s) of the fault: the first doStep whose end reaches it misbehaves.
    slow_ms : float
        Mode ``slow``: wall-clock sleep (ms) in every doStep from ``fault_time`` on.
    fmi_version : int
        2 (FMI 2.0 CS) or 3 (FMI 3.0 CS).
    out_dir : Path
        Cache folder (created if missing), e.g. ``build/faults``.

    Raises
    ------
    FaultyBuildError
        On an unknown mode or version, a non-finite time, or a failed build.
    """
    if mode not in FAULT_MODES:
        raise FaultyBuildError(f"mode = {mode!r}: expected one of {', '.join(FAULT_MODES)}")
    for name, value in (("fault_time", fault_time), ("slow_ms", slow_ms)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise FaultyBuildError(f"{name} = {value!r}: expected a finite number >= 0")
    out_dir = Path(out_dir)
    library = build_library(fmi_version, out_dir)
    fault_text = fault_file_text(mode, fault_time=fault_time, slow_ms=slow_ms)
    key = _digest(_source_hash(fmi_version).encode(), fault_text.encode())
    target = out_dir / f"{MODEL_IDENTIFIER}-fmi{fmi_version}-{mode}-{key}.fmu"
    if target.is_file():
        return target
    binary_folder = "binaries/linux64" if fmi_version == 2 else "binaries/x86_64-linux"
    partial = out_dir / f".{target.name}.{os.getpid()}.partial"
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.write(MODEL_DESCRIPTIONS[fmi_version], "modelDescription.xml")
        archive.write(library, f"{binary_folder}/{library.name}")
        archive.writestr("resources/fault.txt", fault_text)
        for source in (CORE_SOURCE, FRONT_ENDS[fmi_version]):
            archive.write(source, f"sources/{source.name}")
    os.replace(partial, target)
    return target


def _main() -> None:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=FAULT_MODES)
    parser.add_argument("--fault-time", type=float, default=1.0)
    parser.add_argument("--slow-ms", type=float, default=0.0)
    parser.add_argument("--fmi", type=int, default=2, choices=(2, 3))
    parser.add_argument("-o", "--out-dir", type=Path, default=HERE.parents[1] / "build" / "faults")
    args = parser.parse_args()
    print(
        build_faulty_fmu(
            args.mode, fault_time=args.fault_time, slow_ms=args.slow_ms, fmi_version=args.fmi, out_dir=args.out_dir
        )
    )


if __name__ == "__main__":
    _main()
