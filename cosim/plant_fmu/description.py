"""The CartPendulum FMU's variable table and the files generated from it.

``fmu/variables.toml`` is the one table of the FMU's variables (see the comment at its
top). From it come ``config.h`` (value references, start values, min/max bounds, GUID)
for the C sources and ``modelDescription.xml`` for FMI 2.0 and FMI 3.0 (plus
``buildDescription.xml`` for FMI 3.0); :mod:`cosim.plant_fmu.build` compiles and packages.

What the model descriptions declare, for importers other than ours:

- ``ModelStructure``: every output and state derivative lists its ``dependencies``
  (the table's ``depends_on``). The outputs are states and depend on no input, so a
  master sees there is no direct feed-through and no algebraic loop.
- the states are outputs with ``initial="exact"`` and a ``start`` value, which is
  the initial state: an importer sets it before initialisation, as
  ``fmpy.simulate_fmu(fmu, start_values={"theta": 0.3})`` does (the Reference FMUs'
  VanDerPol ``x0`` works the same way). There are no separate initial-state parameters.
- ``min``/``max`` of the physical parameters; the C setters enforce the same bounds
  (the macros ``MIN_<name>``/``MAX_<name>`` of ``config.h``).
- display units (``deg`` for ``theta``, ``deg/s`` for its derivative, ...), declared
  under the SI unit in ``UnitDefinitions``.
- variables may be restricted to some FMI versions (``fmi_versions``): the independent
  variable ``time`` is declared in FMI 3.0 only, where it is required; in FMI 2.0 it is
  optional, and FMI-Library-based importers (libcosim) log a false "Start attribute is
  required" error on it. Value references are the same in both versions.
"""

from __future__ import annotations

import hashlib
import tomllib
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from cosim.errors import FmuBuildError
from cosim.package_data import fmu_source_dir
from cosim.version import __version__

MODEL_IDENTIFIER = "CartPendulum"
#: Compilation units shared by both FMI versions (``instance.c`` is the version-independent glue);
#: the version's API entry points ``fmi<v>Functions.c`` are added.
COMMON_C_SOURCES = ("model.c", "dopri5.c", "stepper.c", "instance.c")
HEADERS = ("model.h", "dopri5.h", "stepper.h", "instance.h")
SUPPORTED_VERSIONS = (2, 3)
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
    min: float | None = None
    max: float | None = None
    display_unit: str | None = None
    depends_on: tuple[str, ...] | None = None
    fmi_versions: tuple[int, ...] = SUPPORTED_VERSIONS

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

    def for_version(self, fmi_version: int) -> tuple[Variable, ...]:
        """The variables the FMI ``fmi_version`` model description declares, in table order."""
        return tuple(v for v in self.variables if fmi_version in v.fmi_versions)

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
        The TOML file; default ``variables.toml`` of :func:`cosim.package_data.fmu_source_dir`.

    Returns
    -------
    VariableTable

    Raises
    ------
    FmuBuildError
        The file is missing or not TOML, or a row has a missing or invalid key, a
        duplicate name or value reference, an unknown unit or display unit, a
        dangling ``derivative_of`` or ``depends_on``, a start outside ``[min, max]``, a
        state that is not an output with ``initial = "exact"`` and a start value;
        the message names the file, the row and the key.
    """
    path = Path(path) if path is not None else fmu_source_dir() / "variables.toml"
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise FmuBuildError(f"cannot read the variable table {path}: {exc}") from exc
    units = data.get("units", {})
    rows = data.get("variable", [])
    if not rows:
        raise FmuBuildError(f"{path}: no [[variable]] rows")
    known_keys = set(Variable.__dataclass_fields__)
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
            raise FmuBuildError(f"{where}: variability {row['variability']!r} is not one of {sorted(_VARIABILITIES)}")
        if not isinstance(row["vr"], int) or row["vr"] < 0:
            raise FmuBuildError(f"{where}: vr {row['vr']!r} must be a non-negative integer")
        if row.get("unit") is not None and row["unit"] not in units:
            raise FmuBuildError(f"{where}: unit {row['unit']!r} is not declared under [units]")
        if row.get("state") and not (
            row["causality"] == "output" and row.get("initial") == "exact" and isinstance(row.get("start"), float)
        ):
            raise FmuBuildError(
                f'{where}: a state must be an output with initial = "exact" and a Float64 start value '
                "(the one way its initial value is set)"
            )
        fields = dict(row)
        for key in ("depends_on", "fmi_versions"):
            if key in fields:
                if not isinstance(fields[key], list):
                    raise FmuBuildError(f"{where}: {key} = {fields[key]!r} must be a list")
                fields[key] = tuple(fields[key])
        if not set(fields.get("fmi_versions", SUPPORTED_VERSIONS)) <= set(SUPPORTED_VERSIONS):
            raise FmuBuildError(
                f"{where}: fmi_versions {row['fmi_versions']!r} must be a subset of {SUPPORTED_VERSIONS}"
            )
        if row.get("display_unit") is not None:
            display_units = units.get(row.get("unit"), {}).get("display", {})
            if row["display_unit"] not in display_units:
                raise FmuBuildError(
                    f"{where}: display_unit {row['display_unit']!r} is not declared under "
                    f"[units.{row.get('unit')!r}].display (declared: {sorted(display_units)})"
                )
        _check_bounds(where, row)
        variables.append(Variable(**fields))
    names = [v.name for v in variables]
    vrs = [v.vr for v in variables]
    columns: tuple[tuple[str, Sequence[object]], ...] = (("name", names), ("value reference", vrs))
    for label, values in columns:
        duplicates = sorted({str(x) for x in values if values.count(x) > 1})
        if duplicates:
            raise FmuBuildError(f"{path}: duplicate {label}(s) {duplicates}")
    for variable in variables:
        unknown_dependencies = sorted(set(variable.depends_on or ()) - set(names))
        if unknown_dependencies:
            raise FmuBuildError(f"{path}: {variable.name!r} depends_on {unknown_dependencies}, which are not variables")
        if variable.derivative_of is not None:
            if variable.derivative_of not in names:
                raise FmuBuildError(
                    f"{path}: {variable.name!r} is derivative_of {variable.derivative_of!r}, which is not a variable"
                )
    return VariableTable(model=data.get("model", {}), units=units, variables=tuple(variables), source_text=text)


def _check_bounds(where: str, row: dict[str, Any]) -> None:
    low, high, start = row.get("min"), row.get("max"), row.get("start")
    for key, value in (("min", low), ("max", high)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise FmuBuildError(f"{where}: {key} = {value!r} must be a number")
    if (low is not None or high is not None) and row.get("type") != "Float64":
        raise FmuBuildError(f"{where}: min/max apply to Float64 variables only")
    if low is not None and high is not None and low > high:
        raise FmuBuildError(f"{where}: min = {low!r} is above max = {high!r}")
    if isinstance(start, (int, float)) and not isinstance(start, bool):
        if (low is not None and start < low) or (high is not None and start > high):
            raise FmuBuildError(f"{where}: start = {start!r} lies outside [min, max] = [{low}, {high}]")


# ---------------------------------------------------------------------------------------------
# Generated files


def _c_double(value: float) -> str:
    text = repr(float(value))
    return text if any(c in text for c in ".en") else text + ".0"


def generate_config_h(table: VariableTable, fmi_version: int) -> str:
    """The C header of value references, start values and the GUID for one FMI version."""
    lines = [
        "/* Generated by cosim/plant_fmu/build.py from fmu/variables.toml: do not edit. */",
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
    declared = table.for_version(fmi_version)
    for variable in declared:
        lines.append(f"#define VR_{variable.c_identifier} {variable.vr}u")
    lines += ["", "/* bounds the setters enforce (min/max of the model description) */"]
    for variable in declared:
        for key in ("min", "max"):
            bound = getattr(variable, key)
            if bound is not None:
                lines.append(f"#define {key.upper()}_{variable.c_identifier} {_c_double(bound)}")
    lines += ["", "/* start values */"]
    for variable in declared:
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


def _unit_definitions(table: VariableTable, fmi_version: int, indent: str = "  ") -> list[str]:
    used = sorted({v.unit for v in table.for_version(fmi_version) if v.unit})
    lines = [f"{indent}<UnitDefinitions>"]
    for unit in used:
        base = table.units[unit].get("base", {})
        exponents = "".join(f' {key}="{value}"' for key, value in base.items())
        # display value = factor * value + offset (FMI 2.0 Sec. 2.2.2, FMI 3.0 Sec. 2.4.3)
        display = "".join(
            f'<DisplayUnit name={quoteattr(name)} factor="{_xml_number(factor)}"/>'
            for name, factor in table.units[unit].get("display", {}).items()
        )
        lines.append(f"{indent}  <Unit name={quoteattr(unit)}><BaseUnit{exponents}/>{display}</Unit>")
    lines.append(f"{indent}</UnitDefinitions>")
    return lines


def _real_attributes(v: Variable) -> str:
    """``displayUnit``, ``min`` and ``max`` of a Float64 variable (same names in FMI 2 and 3)."""
    attributes = f" displayUnit={quoteattr(v.display_unit)}" if v.display_unit else ""
    for key in ("min", "max"):
        if getattr(v, key) is not None:
            attributes += f' {key}="{_xml_number(getattr(v, key))}"'
    return attributes


_LOG_CATEGORIES = (
    ("logEvents", "Instantiation and other informative messages (only with debug logging on)"),
    ("logStatusError", "Errors: bad values, call-sequence violations, non-finite states"),
)


def source_files(fmi_version: int) -> tuple[str, ...]:
    """The C compilation units of the FMI ``fmi_version`` FMU."""
    return COMMON_C_SOURCES + (f"fmi{fmi_version}Functions.c",)


def _header_attributes(table: VariableTable) -> str:
    model = table.model
    return (
        f" modelName={quoteattr(model.get('name', MODEL_IDENTIFIER))}"
        f" description={quoteattr(model.get('description', ''))}"
        f" author={quoteattr(model.get('author', ''))}"
        f" version={quoteattr(model.get('version', __version__))}"
        ' generationTool="cartpendulum-cosim (cosim/plant_fmu/build.py)"'
        ' variableNamingConvention="structured"'
    )


def _initial_unknowns(table: VariableTable, fmi_version: int) -> list[Variable]:
    return [
        v
        for v in table.for_version(fmi_version)
        if (v.causality == "output" and v.initial in (None, "calculated", "approx")) or v.derivative_of is not None
    ]


def _variable_attributes(v: Variable) -> str:
    """The attributes a variable element has alike in FMI 2.0 and FMI 3.0."""
    attributes = (
        f'name={quoteattr(v.name)} valueReference="{v.vr}" causality="{v.causality}" variability="{v.variability}"'
    )
    if v.initial:
        attributes += f' initial="{v.initial}"'
    return attributes + f" description={quoteattr(v.description)}"


def _dependencies(v: Variable, key_of: dict[str, int]) -> str:
    """The ``dependencies`` attribute: the knowns (inputs, states) ``v`` depends on, sorted."""
    if v.depends_on is None:
        return ""  # absent: an importer must assume it depends on every known
    return f' dependencies="{" ".join(str(k) for k in sorted(key_of[name] for name in v.depends_on))}"'


def generate_model_description_fmi2(table: VariableTable) -> str:
    """``modelDescription.xml`` for FMI 2.0 (Co-Simulation + Model Exchange, with SourceFiles)."""
    files = "".join(f'<File name="{name}"/>' for name in source_files(2))
    variables = table.for_version(2)
    index_of = {v.name: i + 1 for i, v in enumerate(variables)}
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
        *_unit_definitions(table, 2),
        "  <LogCategories>",
        *[f'    <Category name="{n}" description={quoteattr(d)}/>' for n, d in _LOG_CATEGORIES],
        "  </LogCategories>",
        '  <DefaultExperiment startTime="0" stopTime="5" stepSize="0.001"/>',
        "  <ModelVariables>",
    ]
    for i, v in enumerate(variables):
        attributes = _variable_attributes(v)
        if v.type == "Boolean":
            element = f"<Boolean{_start_attribute(v)}/>"
        else:
            unit = f" unit={quoteattr(v.unit)}" if v.unit else ""
            derivative = f' derivative="{index_of[v.derivative_of]}"' if v.derivative_of else ""
            element = f"<Real{unit}{_real_attributes(v)}{derivative}{_start_attribute(v)}/>"
        lines.append(f"    <!-- index {i + 1} --><ScalarVariable {attributes}>{element}</ScalarVariable>")
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    lines += [
        f'      <Unknown index="{index_of[v.name]}"{_dependencies(v, index_of)}/>'
        for v in variables
        if v.causality == "output"
    ]
    lines += ["    </Outputs>", "    <Derivatives>"]
    lines += [
        f'      <Unknown index="{index_of[v.name]}"{_dependencies(v, index_of)}/>' for v in variables if v.derivative_of
    ]
    lines += ["    </Derivatives>", "    <InitialUnknowns>"]
    lines += [
        f'      <Unknown index="{index_of[v.name]}"/>'
        for v in sorted(_initial_unknowns(table, 2), key=lambda v: index_of[v.name])
    ]
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def generate_model_description_fmi3(table: VariableTable) -> str:
    """``modelDescription.xml`` for FMI 3.0; units through declared types (Float64Type)."""
    variables = table.for_version(3)
    used_units = sorted({v.unit for v in variables if v.unit})
    type_of_unit = {unit: table.units[unit]["quantity"] for unit in used_units}
    vr_of = {v.name: v.vr for v in variables}
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="3.0" instantiationToken="{table.guid}"{_header_attributes(table)}>',
        f'  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" canGetAndSetFMUState="true"/>',
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"'
        ' canGetAndSetFMUState="true"/>',
        *_unit_definitions(table, 3),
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
    for v in variables:
        attributes = _variable_attributes(v)
        if v.type == "Float64":
            if v.unit:
                attributes += f' declaredType="{type_of_unit[v.unit]}"'
            attributes += _real_attributes(v)
            if v.derivative_of:
                attributes += f' derivative="{vr_of[v.derivative_of]}"'
        lines.append(f"    <{v.type} {attributes}{_start_attribute(v)}/>")
    lines += ["  </ModelVariables>", "  <ModelStructure>"]
    lines += [
        f'    <Output valueReference="{v.vr}"{_dependencies(v, vr_of)}/>' for v in variables if v.causality == "output"
    ]
    lines += [
        f'    <ContinuousStateDerivative valueReference="{v.vr}"{_dependencies(v, vr_of)}/>'
        for v in variables
        if v.derivative_of
    ]
    lines += [f'    <InitialUnknown valueReference="{v.vr}"/>' for v in _initial_unknowns(table, 3)]
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def generate_build_description_fmi3() -> str:
    """``sources/buildDescription.xml`` (FMI 3.0, Sec. 2.5.2)."""
    files = "\n".join(f'      <SourceFile name="{name}"/>' for name in source_files(3))
    return "\n".join(
        [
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
        ]
    )
