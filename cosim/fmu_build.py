"""Build the CartPendulum FMU (FMI 2.0 or 3.0, Co-Simulation + Model Exchange) from ``fmu/``.

The one table of variables, ``fmu/variables.toml``, is the source of the generated
files: ``config.h`` (value references, start values, GUID) for the C sources and
``modelDescription.xml`` for either FMI version (plus ``buildDescription.xml`` for
FMI 3.0). CMake (``fmu/CMakeLists.txt``) compiles the shared library with the
machine's C compiler; this module then packages the ``.fmu``::

    modelDescription.xml
    binaries/<platform>/CartPendulum.<so|dylib|dll>
    sources/  model.c model.h dopri5.c dopri5.h stepper.c stepper.h instance.c instance.h
              config.h fmi<2|3>Functions.c   (+ buildDescription.xml for FMI 3.0)

Builds go to ``build/fmu/fmi<version>/`` under the repository root. A build is
reused when the SHA-256 of every input (sources, table, CMakeLists, this module,
FMI version, platform) matches the stamp stored beside the ``.fmu``; a change of
compiler alone does not trigger a rebuild (``make clean`` does).

The FMI headers come from fmpy's ``c-code`` folder; an importer rebuilding the FMU
from ``sources/`` uses its own copy of the (standard) headers.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import os
import platform
import shutil
import subprocess
import tempfile
import tomllib
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import cosim
from cosim.errors import FmuBuildError

#: The repository checkout (parent of the ``cosim`` package).
REPO_ROOT = Path(cosim.__file__).resolve().parents[1]
#: Sources of the model: ``CartPendulum.mo``, ``variables.toml``, ``CMakeLists.txt``, ``src/``.
FMU_SOURCE_DIR = REPO_ROOT / "fmu"
#: Where builds go (git-ignored).
BUILD_ROOT = REPO_ROOT / "build" / "fmu"

MODEL_IDENTIFIER = "CartPendulum"
#: Compilation units shared by both FMI versions (``instance.c`` is the version-independent glue);
#: the version's API entry points ``fmi<v>Functions.c`` are added.
_COMMON_C_SOURCES = ("model.c", "dopri5.c", "stepper.c", "instance.c")
_HEADERS = ("model.h", "dopri5.h", "stepper.h", "instance.h")
#: Lines of the build log quoted in a FmuBuildError.
_LOG_TAIL_LINES = 40
_SUPPORTED_VERSIONS = (2, 3)
_VARIABLE_TYPES = {"Float64", "Boolean"}
_CAUSALITIES = {"parameter", "input", "output", "local", "independent"}
_VARIABILITIES = {"constant", "fixed", "tunable", "discrete", "continuous"}


@dataclass(frozen=True)
class Variable:
    """One row of ``fmu/variables.toml``; see the comment at the top of that file."""

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    description: str
    unit: str | None = None
    start: float | bool | None = None
    initial: str | None = None
    state: bool = False
    derivative_of: str | None = None
    c_name: str | None = None
    in_mo: bool = True

    @property
    def c_identifier(self) -> str:
        return self.c_name or self.name


@dataclass(frozen=True)
class VariableTable:
    """The parsed and checked variable table: model attributes, units, variables."""

    model: dict[str, str]
    units: dict[str, dict[str, Any]]
    variables: tuple[Variable, ...]
    source_text: str

    def by_name(self, name: str) -> Variable:
        for variable in self.variables:
            if variable.name == name:
                return variable
        raise KeyError(name)

    @property
    def guid(self) -> str:
        """GUID / instantiation token: changes whenever the table changes."""
        digest = hashlib.sha256(self.source_text.encode()).hexdigest()
        return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"cartpendulum-cosim:{digest}")) + "}"


def load_variable_table(path: Path | None = None) -> VariableTable:
    """Read and check the variable table.

    Parameters
    ----------
    path : pathlib.Path, optional
        The TOML file; default ``fmu/variables.toml`` of this checkout.

    Returns
    -------
    VariableTable

    Raises
    ------
    FmuBuildError
        The file is missing or not TOML, or a row has a missing or invalid key, a
        duplicate name or value reference, an unknown unit or a dangling
        ``derivative_of``; the message names the file, the row and the key.
    """
    path = Path(path) if path is not None else FMU_SOURCE_DIR / "variables.toml"
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise FmuBuildError(f"cannot read the variable table {path}: {exc}") from exc
    units = data.get("units", {})
    rows = data.get("variable", [])
    if not rows:
        raise FmuBuildError(f"{path}: no [[variable]] rows")
    known_keys = set(Variable.__dataclass_fields__) | {"start_from"}
    variables: list[Variable] = []
    for index, row in enumerate(rows):
        where = f"{path}: variable #{index + 1} ({row.get('name', '?')!r})"
        unknown = set(row) - known_keys
        if unknown:
            raise FmuBuildError(f"{where}: unknown key(s) {sorted(unknown)}")
        for key in ("name", "vr", "type", "causality", "variability", "description"):
            if key not in row:
                raise FmuBuildError(f"{where}: missing key {key!r}")
        if row["type"] not in _VARIABLE_TYPES:
            raise FmuBuildError(f"{where}: type {row['type']!r} is not one of {sorted(_VARIABLE_TYPES)}")
        if row["causality"] not in _CAUSALITIES:
            raise FmuBuildError(f"{where}: causality {row['causality']!r} is not one of {sorted(_CAUSALITIES)}")
        if row["variability"] not in _VARIABILITIES:
            raise FmuBuildError(
                f"{where}: variability {row['variability']!r} is not one of {sorted(_VARIABILITIES)}"
            )
        if not isinstance(row["vr"], int) or row["vr"] < 0:
            raise FmuBuildError(f"{where}: vr {row['vr']!r} must be a non-negative integer")
        if row.get("unit") is not None and row["unit"] not in units:
            raise FmuBuildError(f"{where}: unit {row['unit']!r} is not declared under [units]")
        fields = {key: value for key, value in row.items() if key != "start_from"}
        variables.append(Variable(**fields))
    names = [v.name for v in variables]
    vrs = [v.vr for v in variables]
    for label, values in (("name", names), ("value reference", vrs)):
        duplicates = sorted({str(x) for x in values if values.count(x) > 1})
        if duplicates:
            raise FmuBuildError(f"{path}: duplicate {label}(s) {duplicates}")
    for variable in variables:
        if variable.derivative_of is not None:
            if variable.derivative_of not in names:
                raise FmuBuildError(
                    f"{path}: {variable.name!r} is derivative_of {variable.derivative_of!r}, "
                    "which is not a variable"
                )
    return VariableTable(model=data.get("model", {}), units=units, variables=tuple(variables),
                         source_text=text)


# ---------------------------------------------------------------------------------------------
# Generated files


def _c_double(value: float) -> str:
    text = repr(float(value))
    return text if any(c in text for c in ".en") else text + ".0"


def generate_config_h(table: VariableTable, fmi_version: int) -> str:
    """The C header of value references, start values and the GUID for one FMI version."""
    lines = [
        "/* Generated by cosim/fmu_build.py from fmu/variables.toml: do not edit. */",
        "#ifndef CARTPENDULUM_CONFIG_H",
        "#define CARTPENDULUM_CONFIG_H",
        "",
        "#ifndef FMI_VERSION",
        f"#define FMI_VERSION {fmi_version}",
        "#endif",
        f'#define MODEL_IDENTIFIER "{MODEL_IDENTIFIER}"',
        f'#define MODEL_GUID "{table.guid}"',
        "",
        "/* value references */",
    ]
    for variable in table.variables:
        lines.append(f"#define VR_{variable.c_identifier} {variable.vr}u")
    lines += ["", "/* start values */"]
    for variable in table.variables:
        if variable.start is None:
            continue
        if variable.type == "Boolean":
            value = "true" if variable.start else "false"
        else:
            value = _c_double(variable.start)
        lines.append(f"#define START_{variable.c_identifier} {value}")
    lines += ["", "#endif /* CARTPENDULUM_CONFIG_H */", ""]
    return "\n".join(lines)


def _xml_number(value: float) -> str:
    return repr(float(value))


def _start_attribute(variable: Variable) -> str:
    if variable.start is None:
        return ""
    if variable.type == "Boolean":
        return f' start="{"true" if variable.start else "false"}"'
    return f' start="{_xml_number(variable.start)}"'


def _unit_definitions(table: VariableTable, indent: str = "  ") -> list[str]:
    used = sorted({v.unit for v in table.variables if v.unit})
    lines = [f"{indent}<UnitDefinitions>"]
    for unit in used:
        base = table.units[unit].get("base", {})
        exponents = "".join(f' {key}="{value}"' for key, value in base.items())
        lines.append(f"{indent}  <Unit name={quoteattr(unit)}><BaseUnit{exponents}/></Unit>")
    lines.append(f"{indent}</UnitDefinitions>")
    return lines


_LOG_CATEGORIES = (
    ("logEvents", "Instantiation and other informative messages (only with debug logging on)"),
    ("logStatusError", "Errors: bad values, call-sequence violations, non-finite states"),
)


def _source_files(fmi_version: int) -> tuple[str, ...]:
    return _COMMON_C_SOURCES + (f"fmi{fmi_version}Functions.c",)


def _header_attributes(table: VariableTable) -> str:
    model = table.model
    return (
        f' modelName={quoteattr(model.get("name", MODEL_IDENTIFIER))}'
        f' description={quoteattr(model.get("description", ""))}'
        f' author={quoteattr(model.get("author", ""))}'
        f' version={quoteattr(model.get("version", ""))}'
        ' generationTool="cartpendulum-cosim (cosim/fmu_build.py)"'
        ' variableNamingConvention="structured"'
    )


def _initial_unknowns(table: VariableTable) -> list[Variable]:
    return [
        v for v in table.variables
        if (v.causality == "output" and v.initial in (None, "calculated", "approx"))
        or v.derivative_of is not None
    ]


def _variable_attributes(v: Variable) -> str:
    """The attributes a variable element has alike in FMI 2.0 and FMI 3.0."""
    attributes = (
        f'name={quoteattr(v.name)} valueReference="{v.vr}" causality="{v.causality}"'
        f' variability="{v.variability}"'
    )
    if v.initial:
        attributes += f' initial="{v.initial}"'
    return attributes + f" description={quoteattr(v.description)}"


def generate_model_description_fmi2(table: VariableTable) -> str:
    """``modelDescription.xml`` for FMI 2.0 (Co-Simulation + Model Exchange, with SourceFiles)."""
    files = "".join(f'<File name="{name}"/>' for name in _source_files(2))
    index_of = {v.name: i + 1 for i, v in enumerate(table.variables)}
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" guid="{table.guid}"{_header_attributes(table)}'
        ' numberOfEventIndicators="0">',
        f'  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" canGetAndSetFMUstate="true"'
        ' canNotUseMemoryManagementFunctions="false">',
        f"    <SourceFiles>{files}</SourceFiles>",
        "  </ModelExchange>",
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"'
        ' canGetAndSetFMUstate="true">',
        f"    <SourceFiles>{files}</SourceFiles>",
        "  </CoSimulation>",
        *_unit_definitions(table),
        "  <LogCategories>",
        *[f'    <Category name="{n}" description={quoteattr(d)}/>' for n, d in _LOG_CATEGORIES],
        "  </LogCategories>",
        '  <DefaultExperiment startTime="0" stopTime="5" stepSize="0.001"/>',
        "  <ModelVariables>",
    ]
    for i, v in enumerate(table.variables):
        attributes = _variable_attributes(v)
        if v.type == "Boolean":
            element = f"<Boolean{_start_attribute(v)}/>"
        else:
            unit = f" unit={quoteattr(v.unit)}" if v.unit else ""
            derivative = f' derivative="{index_of[v.derivative_of]}"' if v.derivative_of else ""
            element = f"<Real{unit}{derivative}{_start_attribute(v)}/>"
        lines.append(f"    <!-- index {i + 1} --><ScalarVariable {attributes}>{element}</ScalarVariable>")
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    lines += [f'      <Unknown index="{index_of[v.name]}"/>' for v in table.variables if v.causality == "output"]
    lines += ["    </Outputs>", "    <Derivatives>"]
    lines += [f'      <Unknown index="{index_of[v.name]}"/>' for v in table.variables if v.derivative_of]
    lines += ["    </Derivatives>", "    <InitialUnknowns>"]
    lines += [
        f'      <Unknown index="{index_of[v.name]}"/>'
        for v in sorted(_initial_unknowns(table), key=lambda v: index_of[v.name])
    ]
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def generate_model_description_fmi3(table: VariableTable) -> str:
    """``modelDescription.xml`` for FMI 3.0; units through declared types (Float64Type)."""
    used_units = sorted({v.unit for v in table.variables if v.unit})
    type_of_unit = {unit: table.units[unit]["quantity"] for unit in used_units}
    vr_of = {v.name: v.vr for v in table.variables}
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="3.0" instantiationToken="{table.guid}"{_header_attributes(table)}>',
        f'  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" canGetAndSetFMUState="true"/>',
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"'
        ' canGetAndSetFMUState="true"/>',
        *_unit_definitions(table),
        "  <TypeDefinitions>",
        *[
            f'    <Float64Type name="{type_of_unit[u]}" quantity="{type_of_unit[u]}" unit={quoteattr(u)}/>'
            for u in used_units
        ],
        "  </TypeDefinitions>",
        "  <LogCategories>",
        *[f'    <Category name="{n}" description={quoteattr(d)}/>' for n, d in _LOG_CATEGORIES],
        "  </LogCategories>",
        '  <DefaultExperiment startTime="0" stopTime="5" stepSize="0.001"/>',
        "  <ModelVariables>",
    ]
    for v in table.variables:
        attributes = _variable_attributes(v)
        if v.type == "Float64":
            if v.unit:
                attributes += f' declaredType="{type_of_unit[v.unit]}"'
            if v.derivative_of:
                attributes += f' derivative="{vr_of[v.derivative_of]}"'
        lines.append(f"    <{v.type} {attributes}{_start_attribute(v)}/>")
    lines += ["  </ModelVariables>", "  <ModelStructure>"]
    lines += [f'    <Output valueReference="{v.vr}"/>' for v in table.variables if v.causality == "output"]
    lines += [
        f'    <ContinuousStateDerivative valueReference="{v.vr}"/>' for v in table.variables if v.derivative_of
    ]
    lines += [f'    <InitialUnknown valueReference="{v.vr}"/>' for v in _initial_unknowns(table)]
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def generate_build_description_fmi3() -> str:
    """``sources/buildDescription.xml`` (FMI 3.0, Sec. 2.5.2)."""
    files = "\n".join(f'      <SourceFile name="{name}"/>' for name in _source_files(3))
    return "\n".join([
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiBuildDescription fmiVersion="3.0">',
        f'  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}"'
        ' description="Portable C11; link with the math library where it is separate">',
        '    <SourceFileSet language="C11">',
        files,
        '      <PreprocessorDefinition name="FMI_VERSION" value="3"/>',
        '      <IncludeDirectory name="."/>',
        "    </SourceFileSet>",
        '    <Library name="m" description="C math library (libm on POSIX systems)"/>',
        "  </BuildConfiguration>",
        "</fmiBuildDescription>",
        "",
    ])


# ---------------------------------------------------------------------------------------------
# Building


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
    if fmi_version not in _SUPPORTED_VERSIONS:
        raise FmuBuildError(f"fmi_version = {fmi_version!r}; expected 2 or 3")
    return int(fmi_version)


def _input_files() -> list[Path]:
    files = [FMU_SOURCE_DIR / "CMakeLists.txt", FMU_SOURCE_DIR / "variables.toml", Path(__file__).resolve()]
    files += sorted((FMU_SOURCE_DIR / "src").glob("*.[ch]"))
    return files


def _build_hash(fmi_version: int) -> str:
    digest = hashlib.sha256()
    digest.update(f"fmi{fmi_version}|{_platform_folder(fmi_version)}".encode())
    for path in _input_files():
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


@contextlib.contextmanager
def _exclusive_lock(lock_path: Path):
    """Hold an exclusive advisory lock on ``lock_path`` (no-op where fcntl is missing)."""
    try:
        import fcntl
    except ImportError:  # Windows: builds are not serialised
        yield
        return
    with lock_path.open("a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _package(fmi_version: int, table: VariableTable, library: Path, config_h: str) -> bytes:
    buffer = io.BytesIO()
    source_dir = FMU_SOURCE_DIR / "src"
    if fmi_version == 2:
        model_description = generate_model_description_fmi2(table)
    else:
        model_description = generate_model_description_fmi3(table)
    binary_name = MODEL_IDENTIFIER + _shared_library_suffix()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("modelDescription.xml", model_description)
        archive.write(library, f"binaries/{_platform_folder(fmi_version)}/{binary_name}")
        for name in _source_files(fmi_version) + _HEADERS:
            archive.write(source_dir / name, f"sources/{name}")
        archive.writestr("sources/config.h", config_h)
        if fmi_version == 3:
            archive.writestr("sources/buildDescription.xml", generate_build_description_fmi3())
        archive.write(FMU_SOURCE_DIR / "CartPendulum.mo", "documentation/CartPendulum.mo")
    return buffer.getvalue()


def build_fmu(fmi_version: int = 2, *, output: Path | str | None = None) -> Path:
    """Build (or reuse an up-to-date build of) the CartPendulum FMU.

    Parameters
    ----------
    fmi_version : {2, 3}
        FMI version of the FMU; both carry Co-Simulation and Model Exchange.
    output : path, optional
        Where to put the ``.fmu``; default ``build/fmu/fmi<version>/CartPendulum.fmu``
        under the repository root. With an ``output``, the FMU is still built (or
        reused) in the build folder and then copied there.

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
    build_dir = BUILD_ROOT / f"fmi{fmi_version}"
    fmu_path = build_dir / f"{MODEL_IDENTIFIER}.fmu"
    stamp_path = build_dir / f"{MODEL_IDENTIFIER}.fmu.sha256"
    wanted_hash = _build_hash(fmi_version)

    build_dir.mkdir(parents=True, exist_ok=True)
    # Several processes (parallel test runs, make fmu) may build at once: one at a time.
    with _exclusive_lock(build_dir / ".lock"):
        up_to_date = (
            fmu_path.is_file() and stamp_path.is_file()
            and stamp_path.read_text(encoding="utf-8").strip() == wanted_hash
        )
        if not up_to_date:
            _build(fmi_version, build_dir, fmu_path, stamp_path, wanted_hash)

    if output is None:
        return fmu_path
    target = Path(output).expanduser().resolve()
    if target.is_dir():
        raise FmuBuildError(f"output {target} is a directory; give the .fmu file's path")
    _write_atomically(target, fmu_path.read_bytes())
    return target


def _build(fmi_version: int, build_dir: Path, fmu_path: Path, stamp_path: Path, wanted_hash: str) -> None:
    cmake = shutil.which("cmake")
    if cmake is None:
        raise FmuBuildError("CMake (cmake >= 3.16) is not on PATH; it is needed to build the FMU")
    table = load_variable_table()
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
            cmake, "-S", str(FMU_SOURCE_DIR), "-B", str(cmake_dir),
            f"-DFMI_VERSION={fmi_version}",
            f"-DFMI_HEADERS_DIR={_fmi_headers_dir()}",
            f"-DCONFIG_DIR={generated_dir}",
            "-DCMAKE_BUILD_TYPE=Release",
            f"-DCMAKE_LIBRARY_OUTPUT_DIRECTORY={library_dir}",
            f"-DCMAKE_RUNTIME_OUTPUT_DIRECTORY={library_dir}",
        ],
        log_path, "configuring the FMU build (cmake)",
    )
    _run_logged([cmake, "--build", str(cmake_dir), "--config", "Release"], log_path,
                "compiling the FMU (cmake --build)")
    library = library_dir / (MODEL_IDENTIFIER + _shared_library_suffix())
    if not library.is_file():
        candidates = list(library_dir.rglob(MODEL_IDENTIFIER + _shared_library_suffix()))
        if not candidates:
            raise FmuBuildError(f"the build finished but produced no {library.name} under {library_dir}")
        library = candidates[0]
    _write_atomically(fmu_path, _package(fmi_version, table, library, config_h))
    _write_atomically(stamp_path, (wanted_hash + "\n").encode())


def default_fmu_path(fmi_version: int = 2) -> Path:
    """Path of our CartPendulum FMU for ``fmi_version``, built on demand (see :func:`build_fmu`)."""
    return build_fmu(fmi_version)


# ---------------------------------------------------------------------------------------------
# CLI


def _run_build_fmu(args: argparse.Namespace) -> int:
    path = build_fmu(args.fmi, output=args.output)
    print(path)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``cosim build-fmu [--fmi 2|3] [-o PATH]``."""
    parser = subparsers.add_parser(
        "build-fmu",
        help="build (or reuse) the CartPendulum FMU; prints its path as the last line",
        description="Build the CartPendulum FMU from fmu/ with CMake and the C compiler, or reuse an "
        "up-to-date build. Prints the .fmu path as the last line.",
    )
    parser.add_argument("--fmi", type=int, choices=_SUPPORTED_VERSIONS, default=2,
                        help="FMI version (default: 2)")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="write the .fmu here (default: build/fmu/fmi<version>/CartPendulum.fmu)")
    parser.set_defaults(handler=_run_build_fmu)
