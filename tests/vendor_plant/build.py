"""Build the vendor-style test FMU ``VendorCart.fmu`` (FMI 2.0, Model Exchange only).

The archive holds ``modelDescription.xml``, its C source in ``sources/`` and the
binary for this platform, compiled with CMake through fmpy's build support
(:func:`fmpy.build.build_platform_binary`, which uses the FMI headers bundled with
fmpy). The result must pass :func:`fmpy.validate_fmu`.

Builds are cached by the SHA-256 of the source files: ``build_vendor_fmu(out_dir)``
returns ``out_dir/VendorCart-<hash>.fmu`` at once when it already exists, and writes a
new archive atomically (temporary name, then rename) otherwise.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import fmpy
from fmpy.build import build_platform_binary
from fmpy.util import create_zip_archive
from fmpy.validation import validate_fmu

HERE = Path(__file__).resolve().parent
SOURCE_FILES = (HERE / "vendor_cart.c",)
MODEL_DESCRIPTION = HERE / "modelDescription.xml"
MAPPING_FILE = HERE / "mapping.toml"
MODEL_IDENTIFIER = "VendorCart"


class VendorBuildError(RuntimeError):
    """Compiling or packaging the vendor test FMU failed."""


def _source_hash() -> str:
    digest = hashlib.sha256()
    for path in (MODEL_DESCRIPTION, *SOURCE_FILES, Path(__file__)):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    digest.update(fmpy.platform.encode())
    return digest.hexdigest()[:16]


def build_vendor_fmu(out_dir: Path) -> Path:
    """Compile and package ``VendorCart.fmu`` into ``out_dir``; return its path.

    Parameters
    ----------
    out_dir : Path
        Folder for the ``.fmu`` (created if missing), e.g. ``build/vendor_plant``.

    Returns
    -------
    Path
        ``out_dir / "VendorCart-<source hash>.fmu"``.

    Raises
    ------
    VendorBuildError
        If CMake or the compiler fails (their output is quoted), or the packaged FMU
        does not pass :func:`fmpy.validation.validate_fmu`.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{MODEL_IDENTIFIER}-{_source_hash()}.fmu"
    if target.is_file():
        return target
    with tempfile.TemporaryDirectory(prefix="vendorcart-build-") as work:
        work_dir = Path(work)
        stage = work_dir / "fmu"
        (stage / "sources").mkdir(parents=True)
        shutil.copy2(MODEL_DESCRIPTION, stage / "modelDescription.xml")
        for source in SOURCE_FILES:
            shutil.copy2(source, stage / "sources" / source.name)
        cmake_build = work_dir / "cmake"
        cmake_build.mkdir()
        try:
            _quiet(build_platform_binary, stage, cmake_build)
        except subprocess.CalledProcessError as exc:
            raise VendorBuildError(f"building {MODEL_IDENTIFIER} failed: {exc}\n{exc.output}") from exc
        binary = stage / "binaries" / fmpy.platform / f"{MODEL_IDENTIFIER}{fmpy.sharedLibraryExtension}"
        if not binary.is_file():
            raise VendorBuildError(f"building {MODEL_IDENTIFIER} produced no {binary}")
        partial = out_dir / f".{target.name}.{os.getpid()}.partial"
        create_zip_archive(partial, stage)
        problems = validate_fmu(str(partial))
        if problems:
            partial.unlink(missing_ok=True)
            raise VendorBuildError(f"{MODEL_IDENTIFIER}.fmu fails fmpy.validate_fmu: " + "; ".join(problems))
        os.replace(partial, target)
    return target


def _quiet(function, *args) -> None:
    """Run fmpy's CMake build with its output captured (quoted only on failure)."""
    original = subprocess.check_call

    def check_call_captured(command, **kwargs):
        completed = subprocess.run(command, capture_output=True, text=True, **kwargs)
        if completed.returncode != 0:
            raise subprocess.CalledProcessError(
                completed.returncode, command, output=completed.stdout + completed.stderr
            )
        return 0

    subprocess.check_call = check_call_captured
    try:
        function(*args)
    finally:
        subprocess.check_call = original


if __name__ == "__main__":
    import sys

    destination = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE.parents[1] / "build" / "vendor_plant"
    print(build_vendor_fmu(destination))
