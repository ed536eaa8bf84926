"""Build the CartPendulum FMU (FMI 2.0 or 3.0, Co-Simulation + Model Exchange) from ``fmu/``.

The one table of variables, ``fmu/variables.toml``, is the source of the generated
files (:mod:`cosim.plant_fmu.description`): ``config.h`` (value references, bounds, start
values, GUID) for the C sources and ``modelDescription.xml`` for either FMI version
(plus ``buildDescription.xml`` for FMI 3.0). CMake (``fmu/CMakeLists.txt``) compiles
the shared library with the machine's C compiler; this module then packages the ``.fmu``::

    modelDescription.xml
    binaries/<platform>/CartPendulum.<so|dylib|dll>
    sources/  model.c model.h dopri5.c dopri5.h stepper.c stepper.h instance.c instance.h
              config.h fmi<2|3>Functions.c   (+ buildDescription.xml for FMI 3.0)
    documentation/CartPendulum.mo

The sources travel with the package (:func:`cosim.package_data.fmu_source_dir`), so
an installed wheel builds the FMU as a checkout does. Builds go to
``<build root>/fmi<version>/`` (:func:`cosim.package_data.fmu_build_root`: the
checkout's ``build/fmu``, else the user cache, or ``$COSIM_FMU_BUILD_DIR``). A build
is reused when the SHA-256 of every input (sources, table, CMakeLists, the generating
modules, FMI version, platform) matches the stamp stored beside the ``.fmu``; a change
of compiler alone does not trigger a rebuild (``make clean`` does). The ``.fmu`` is
reproducible: its entries carry a fixed time and mode, so the same inputs compiled
alike give the same bytes and SHA-256 in any checkout, on any day.

The FMI headers come from fmpy's ``c-code`` folder; an importer rebuilding the FMU
from ``sources/`` uses its own copy of the (standard) headers.
"""

from __future__ import annotations

import hashlib
import io
import os
import platform
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

from controller.build_cache import exclusive_lock
from cosim.errors import FmuBuildError
from cosim.package_data import fmu_build_root, fmu_source_dir
from cosim.plant_fmu import description as fmu_description
from cosim.plant_fmu.description import (
    HEADERS,
    MODEL_IDENTIFIER,
    SUPPORTED_VERSIONS,
    VariableTable,
    generate_build_description_fmi3,
    generate_config_h,
    generate_model_description_fmi2,
    generate_model_description_fmi3,
    load_variable_table,
    source_files,
)
from cosim.status import phase

__all__ = ["MODEL_IDENTIFIER", "build_fmu", "default_fmu_path", "load_variable_table"]

#: Lines of the build log quoted in a FmuBuildError.
_LOG_TAIL_LINES = 40


def _fmi_headers_dir() -> Path:
    import fmpy

    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (headers / "fmi2Functions.h").is_file() or not (headers / "fmi3Functions.h").is_file():
        raise FmuBuildError(f"the FMI headers are missing from fmpy's folder {headers}")
    return headers


def _platform_folder(fmi_version: int) -> str:
    import fmpy

    return fmpy.platform if fmi_version == 2 else fmpy.platform_tuple


def _shared_library_suffix() -> str:
    return {"Darwin": ".dylib", "Windows": ".dll"}.get(platform.system(), ".so")


def _check_version(fmi_version: int) -> int:
    if fmi_version not in SUPPORTED_VERSIONS:
        raise FmuBuildError(f"fmi_version = {fmi_version!r}; expected 2 or 3")
    return int(fmi_version)


def _input_files(source_dir: Path) -> list[Path]:
    files = [
        source_dir / "CMakeLists.txt",
        source_dir / "variables.toml",
        Path(__file__).resolve(),
        Path(fmu_description.__file__).resolve(),
    ]
    files += sorted((source_dir / "src").glob("*.[ch]"))
    return files


def _build_hash(fmi_version: int, source_dir: Path) -> str:
    digest = hashlib.sha256()
    digest.update(f"fmi{fmi_version}|{_platform_folder(fmi_version)}".encode())
    for path in _input_files(source_dir):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _log_tail(log_path: Path) -> str:
    try:
        lines = log_path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return "(no build log)"
    return "\n".join(lines[-_LOG_TAIL_LINES:])


def _run_logged(command: list[str], log_path: Path, what: str) -> None:
    with log_path.open("a", encoding="utf-8") as log:
        log.write("$ " + " ".join(command) + "\n")
        log.flush()
        try:
            completed = subprocess.run(command, stdout=log, stderr=subprocess.STDOUT, check=False)
        except OSError as exc:
            raise FmuBuildError(f"{what}: cannot run {command[0]!r}: {exc}") from exc
    if completed.returncode != 0:
        raise FmuBuildError(
            f"{what} failed (exit code {completed.returncode}); full log in {log_path}; last lines:\n"
            + _log_tail(log_path)
        )


def _write_atomically(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _package(fmi_version: int, table: VariableTable, library: Path, config_h: str, source_dir: Path) -> bytes:
    buffer = io.BytesIO()
    if fmi_version == 2:
        model_description = generate_model_description_fmi2(table)
    else:
        model_description = generate_model_description_fmi3(table)
    binary_name = MODEL_IDENTIFIER + _shared_library_suffix()
    entries: list[tuple[str, bytes | str, int]] = [
        ("modelDescription.xml", model_description, 0o644),
        (f"binaries/{_platform_folder(fmi_version)}/{binary_name}", library.read_bytes(), 0o755),
        *(
            (f"sources/{name}", (source_dir / "src" / name).read_bytes(), 0o644)
            for name in source_files(fmi_version) + HEADERS
        ),
        ("sources/config.h", config_h, 0o644),
    ]
    if fmi_version == 3:
        entries.append(("sources/buildDescription.xml", generate_build_description_fmi3(), 0o644))
    entries.append(("documentation/CartPendulum.mo", (source_dir / "CartPendulum.mo").read_bytes(), 0o644))
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, data, mode in entries:
            archive.writestr(_reproducible_entry(name, mode), data)
    return buffer.getvalue()


#: The time stamp of every entry of a built FMU: the earliest a ZIP file can hold.
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def _reproducible_entry(name: str, mode: int) -> zipfile.ZipInfo:
    """A ZIP entry whose metadata depends on nothing but ``name`` and ``mode``.

    ``ZipFile.write`` stamps an entry with its file's modification time, and ``writestr``
    of a name with the current time: the same sources built twice (another checkout,
    another day) gave FMUs of other bytes, hence another SHA-256, and so other sample
    keys in a sweep (:mod:`cosim.sweep`). With a fixed time and mode, the same inputs
    (and the same compiler output) give the same ``.fmu``.
    """
    entry = zipfile.ZipInfo(name, date_time=_ZIP_EPOCH)
    entry.compress_type = zipfile.ZIP_DEFLATED
    entry.create_system = 3  # Unix, so that the mode below is read as one
    entry.external_attr = (0o100000 | mode) << 16  # a regular file with these permissions
    return entry


def build_fmu(fmi_version: int = 2, *, output: Path | str | None = None, source_dir: Path | str | None = None) -> Path:
    """Build (or reuse an up-to-date build of) the CartPendulum FMU.

    Parameters
    ----------
    fmi_version : {2, 3}
        FMI version of the FMU; both carry Co-Simulation and Model Exchange.
    output : path, optional
        Where to put the ``.fmu``; default ``<build root>/fmi<version>/CartPendulum.fmu``
        (:func:`cosim.package_data.fmu_build_root`). With an ``output``, the FMU is
        still built (or reused) in the build folder and then copied there.
    source_dir : path, optional
        A folder laid out as ``fmu/`` (``CMakeLists.txt``, ``variables.toml``,
        ``CartPendulum.mo``, ``src/``) to build instead of the shipped sources, e.g. a
        modified copy; default :func:`cosim.package_data.fmu_source_dir`.

    Returns
    -------
    pathlib.Path
        The absolute path of the ``.fmu``, written atomically.

    Raises
    ------
    FmuBuildError
        CMake or a C compiler is missing, configuring or compiling failed (the
        message quotes the tail of the build log), or the variable table is invalid.
    """
    fmi_version = _check_version(fmi_version)
    sources = Path(source_dir).expanduser().resolve() if source_dir is not None else fmu_source_dir()
    build_dir = fmu_build_root() / f"fmi{fmi_version}"
    fmu_path = build_dir / f"{MODEL_IDENTIFIER}.fmu"
    stamp_path = build_dir / f"{MODEL_IDENTIFIER}.fmu.sha256"
    wanted_hash = _build_hash(fmi_version, sources)

    build_dir.mkdir(parents=True, exist_ok=True)
    # Several processes (parallel test runs, make fmu) may build at once: one at a time.
    with exclusive_lock(build_dir / ".lock"):
        up_to_date = (
            fmu_path.is_file()
            and stamp_path.is_file()
            and stamp_path.read_text(encoding="utf-8").strip() == wanted_hash
        )
        if not up_to_date:
            # CMake and the C compiler: about 20 s the first time (once per source version)
            with phase(f"building the CartPendulum FMU (FMI {fmi_version}) from its sources with CMake"):
                _build(fmi_version, sources, build_dir, fmu_path, stamp_path, wanted_hash)

    if output is None:
        return fmu_path
    target = Path(output).expanduser().resolve()
    if target.is_dir():
        raise FmuBuildError(f"output {target} is a directory; give the .fmu file's path")
    _write_atomically(target, fmu_path.read_bytes())
    return target


def _build(
    fmi_version: int, source_dir: Path, build_dir: Path, fmu_path: Path, stamp_path: Path, wanted_hash: str
) -> None:
    cmake = shutil.which("cmake")
    if cmake is None:
        raise FmuBuildError("CMake (cmake >= 3.16) is not on PATH; it is needed to build the FMU")
    table = load_variable_table(source_dir / "variables.toml")
    build_dir.mkdir(parents=True, exist_ok=True)
    generated_dir = build_dir / "generated"
    generated_dir.mkdir(exist_ok=True)
    config_h = generate_config_h(table, fmi_version)
    _write_atomically(generated_dir / "config.h", config_h.encode())
    cmake_dir = build_dir / "cmake"
    library_dir = build_dir / "lib"
    log_path = build_dir / "build.log"
    log_path.write_text(f"building the FMI {fmi_version} CartPendulum FMU\n", encoding="utf-8")
    _run_logged(
        [
            cmake,
            "-S",
            str(source_dir),
            "-B",
            str(cmake_dir),
            f"-DFMI_VERSION={fmi_version}",
            f"-DFMI_HEADERS_DIR={_fmi_headers_dir()}",
            f"-DCONFIG_DIR={generated_dir}",
            "-DCMAKE_BUILD_TYPE=Release",
            f"-DCMAKE_LIBRARY_OUTPUT_DIRECTORY={library_dir}",
            f"-DCMAKE_RUNTIME_OUTPUT_DIRECTORY={library_dir}",
        ],
        log_path,
        "configuring the FMU build (cmake)",
    )
    _run_logged(
        [cmake, "--build", str(cmake_dir), "--config", "Release"], log_path, "compiling the FMU (cmake --build)"
    )
    library = library_dir / (MODEL_IDENTIFIER + _shared_library_suffix())
    if not library.is_file():
        candidates = list(library_dir.rglob(MODEL_IDENTIFIER + _shared_library_suffix()))
        if not candidates:
            raise FmuBuildError(f"the build finished but produced no {library.name} under {library_dir}")
        library = candidates[0]
    _write_atomically(fmu_path, _package(fmi_version, table, library, config_h, source_dir))
    _write_atomically(stamp_path, (wanted_hash + "\n").encode())


def default_fmu_path(fmi_version: int = 2) -> Path:
    """Path of our CartPendulum FMU for ``fmi_version``, built on demand (see :func:`build_fmu`)."""
    return build_fmu(fmi_version)
