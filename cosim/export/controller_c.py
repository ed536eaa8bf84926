"""The controller FMU in C (FMI 2.0 or 3.0 Co-Simulation): ``cosim export-controller``'s default form.

The controller is designed here, at export time (the LMI, Riccati or Ackermann design
runs once, on this machine); its packed parameters (the very array the compiled loop
hands to the controller's C core: H, E, A, B, h and every option of ``[controller]``),
the reference model's exact-step matrices and the terms of r(t) are written as numbers
into a generated C file. The FMU is compiled from three parts::

    controller/csrc/ccore_*.c, *.h       the controller's C core, the one cosim's loops run
    cosim/export/cfmu/src/               the FMI glue: cfmu.c/.h (state machine, checks,
                                         timing), fmi2Functions.c, fmi3Functions.c
    cfmu_config.h, cfmu_design.c         generated here: value references, sizes, the
                                         kind's functions, t0, h, GUID; the numbers

with CMake (``cosim/export/cfmu/CMakeLists.txt``: strict warnings as errors, hidden
symbols, no contraction of products and sums) and packaged as::

    modelDescription.xml
    binaries/<platform>/Controller.<so|dylib|dll>
    sources/   the files above and buildDescription.xml

The shared library needs the C library and libm only: no Python, no numpy, nothing of
this project at run time. Every variable comes from one table (:func:`variable_table`),
which gives both model descriptions and the value references of ``cfmu_config.h``.

Interface: inputs ``d, theta, d_dot, theta_dot`` (m, rad, m/s, rad/s: the plant's outputs
in SI), output ``u`` (N) and the controller's signals under its own names, the fixed
parameter ``h`` (s), and in FMI 3.0 the independent variable ``time``. Timing and what
is refused: see ``cosim/export/cfmu/src/cfmu.h``.

The build is reproducible: the same scenario exported twice, anywhere, gives the same
bytes (entries with a fixed time and mode; the same compiler output).

The parameters and the generated sources are in :mod:`cosim.export.controller_c_sources`
(imported here too); this module compiles and packages the FMU.
"""

from __future__ import annotations

import io
import platform
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

from cosim.export.controller_c_sources import (
    _CCORE_DIR,
    _PACKAGE_DIR,
    CCORE_HEADERS,
    CCORE_SOURCES,
    GLUE_HEADERS,
    INPUTS,
    MODEL_IDENTIFIER,
    SUPPORTED_VERSIONS,
    VR_H,
    VR_SIGNAL0,
    VR_TIME,
    VR_U,
    CFmuError,
    CForm,
    CVariable,
    c_form,
    generate_build_description,
    generate_config_h,
    generate_design_c,
    generate_model_description_fmi2,
    generate_model_description_fmi3,
    guid,
    source_files,
    variable_table,
)

# the parameters and the generated sources live in controller_c_sources; imported from here as before
__all__ = [
    "CCORE_HEADERS",
    "CCORE_SOURCES",
    "GLUE_HEADERS",
    "INPUTS",
    "MODEL_IDENTIFIER",
    "SUPPORTED_VERSIONS",
    "VR_H",
    "VR_SIGNAL0",
    "VR_TIME",
    "VR_U",
    "CFmuError",
    "CForm",
    "CVariable",
    "build_c_fmu",
    "c_form",
    "generate_build_description",
    "generate_config_h",
    "generate_design_c",
    "generate_model_description_fmi2",
    "generate_model_description_fmi3",
    "guid",
    "platform_folder",
    "source_files",
    "variable_table",
]


# --------------------------------------------------------------------------- build and package


def _fmi_headers_dir() -> Path:
    import fmpy

    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (headers / "fmi2Functions.h").is_file() or not (headers / "fmi3Functions.h").is_file():
        raise CFmuError(f"the FMI headers are missing from fmpy's folder {headers}")
    return headers


def platform_folder(fmi_version: int) -> str:
    """``binaries/<this folder>`` of an FMI ``fmi_version`` FMU on this machine."""
    import fmpy

    return str(fmpy.platform if fmi_version == 2 else fmpy.platform_tuple)


def _library_suffix() -> str:
    return {"Darwin": ".dylib", "Windows": ".dll"}.get(platform.system(), ".so")


def _run(command: list[str], log: Path, what: str) -> None:
    with log.open("a", encoding="utf-8") as stream:
        stream.write("$ " + " ".join(command) + "\n")
        stream.flush()
        try:
            done = subprocess.run(command, stdout=stream, stderr=subprocess.STDOUT, check=False)
        except OSError as exc:
            raise CFmuError(f"{what}: cannot run {command[0]!r}: {exc}") from exc
    if done.returncode != 0:
        tail = "\n".join(log.read_text(encoding="utf-8", errors="replace").splitlines()[-40:])
        raise CFmuError(f"{what} failed (exit code {done.returncode}); last lines of the build log:\n{tail}")


def _compile(form: CForm, fmi_version: int, work: Path, config_h: str, design_c: str) -> bytes:
    cmake = shutil.which("cmake")
    if cmake is None:
        raise CFmuError("CMake (cmake >= 3.16) is not on PATH; it is needed to build the controller FMU")
    generated = work / "generated"
    generated.mkdir(parents=True)
    (generated / "cfmu_config.h").write_text(config_h, encoding="utf-8")
    (generated / "cfmu_design.c").write_text(design_c, encoding="utf-8")
    build, lib = work / "cmake", work / "lib"
    log = work / "build.log"
    log.write_text(f"building the FMI {fmi_version} controller FMU\n", encoding="utf-8")
    _run(
        [
            cmake,
            "-S",
            str(_PACKAGE_DIR),
            "-B",
            str(build),
            f"-DFMI_VERSION={fmi_version}",
            f"-DFMI_HEADERS_DIR={_fmi_headers_dir()}",
            f"-DCONFIG_DIR={generated}",
            f"-DCCORE_DIR={_CCORE_DIR}",
            "-DCMAKE_BUILD_TYPE=Release",
            f"-DCMAKE_LIBRARY_OUTPUT_DIRECTORY={lib}",
            f"-DCMAKE_RUNTIME_OUTPUT_DIRECTORY={lib}",
        ],
        log,
        "configuring the controller FMU build (cmake)",
    )
    _run([cmake, "--build", str(build), "--config", "Release"], log, "compiling the controller FMU (cmake --build)")
    found = sorted(lib.rglob(MODEL_IDENTIFIER + _library_suffix()))
    if not found:
        raise CFmuError(f"the build finished but produced no {MODEL_IDENTIFIER}{_library_suffix()} under {lib}")
    return found[0].read_bytes()


#: The time stamp of every entry of the FMU: the earliest a ZIP file can hold.
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def _entry(name: str, mode: int) -> zipfile.ZipInfo:
    """A ZIP entry whose metadata depends on nothing but ``name`` and ``mode`` (reproducible FMUs)."""
    entry = zipfile.ZipInfo(name, date_time=_ZIP_EPOCH)
    entry.compress_type = zipfile.ZIP_DEFLATED
    entry.create_system = 3  # Unix, so that the mode is read as one
    entry.external_attr = (0o100000 | mode) << 16
    return entry


def build_c_fmu(form: CForm, fmi_version: int = 2) -> bytes:
    """Compile and package the controller FMU of ``form``; the ``.fmu`` file's bytes.

    Raises
    ------
    CFmuError
        ``fmi_version`` not 2 or 3, CMake or a C compiler missing, or the build failed
        (the message quotes the build log's last lines).
    """
    if fmi_version not in SUPPORTED_VERSIONS:
        raise CFmuError(f"fmi_version = {fmi_version!r}; expected 2 or 3")
    config_h, design_c = generate_config_h(form, fmi_version), generate_design_c(form)
    with tempfile.TemporaryDirectory(prefix="cosim_cfmu_") as tmp:
        library = _compile(form, fmi_version, Path(tmp), config_h, design_c)
    description = generate_model_description_fmi2(form) if fmi_version == 2 else generate_model_description_fmi3(form)
    glue = _PACKAGE_DIR / "src"
    sources: list[tuple[str, bytes | str]] = [
        *((n, (_CCORE_DIR / n).read_bytes()) for n in (*CCORE_SOURCES, *CCORE_HEADERS)),
        ("cfmu.c", (glue / "cfmu.c").read_bytes()),
        ("cfmu.h", (glue / "cfmu.h").read_bytes()),
        (f"fmi{fmi_version}Functions.c", (glue / f"fmi{fmi_version}Functions.c").read_bytes()),
        ("cfmu_config.h", config_h),
        ("cfmu_design.c", design_c),
        ("buildDescription.xml", generate_build_description(fmi_version)),
    ]
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(_entry("modelDescription.xml", 0o644), description)
        archive.writestr(
            _entry(f"binaries/{platform_folder(fmi_version)}/{MODEL_IDENTIFIER}{_library_suffix()}", 0o755), library
        )
        for name, data in sources:
            archive.writestr(_entry(f"sources/{name}", 0o644), data)
    return buffer.getvalue()
