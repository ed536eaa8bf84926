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
"""

from __future__ import annotations

import hashlib
import io
import math
import platform
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

import controller as controller_package
from cosim.errors import CosimError
from cosim.version import __version__

MODEL_IDENTIFIER = "Controller"
SUPPORTED_VERSIONS = (2, 3)
#: The controller FMU's inputs, in value-reference order: the plant's outputs, SI.
INPUTS: tuple[tuple[str, str, str], ...] = (
    ("d", "m", "cart position d_k (the plant's output at t_k)"),
    ("theta", "rad", "pendulum angle theta_k (the plant's output at t_k)"),
    ("d_dot", "m/s", "cart velocity (the plant's output at t_k)"),
    ("theta_dot", "rad/s", "pendulum angular velocity (the plant's output at t_k)"),
)
VR_U, VR_H, VR_TIME, VR_SIGNAL0 = 4, 5, 6, 7
_PACKAGE_DIR = Path(__file__).resolve().with_name("cfmu")
_CCORE_DIR = Path(controller_package.__file__).resolve().with_name("csrc")
#: The controller core's files compiled into the FMU.
CCORE_SOURCES = ("ccore_blocks.c", "ccore_proposed.c", "ccore_baselines.c", "ccore_reference.c")
CCORE_HEADERS = ("ccore.h", "ccore_layout.h", "ccore_internal.h")
GLUE_HEADERS = ("cfmu.h",)
#: SI units the model descriptions declare: base-unit exponents.
_UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.s": {"kg": 1, "m": 1, "s": -1},
    "s": {"s": 1},
}
_LOG_CATEGORIES = (
    ("logEvents", "Instantiation and other informative messages (only with debug logging on)"),
    ("logStatusError", "Errors: non-finite inputs or outputs, a step other than h, call-sequence violations"),
)


class CFmuError(CosimError):
    """The C controller FMU cannot be made for this controller, or building it failed."""


@dataclass(frozen=True)
class CForm:
    """What the C FMU compiles in: one designed controller with its reference model.

    Attributes
    ----------
    kind : {"proposed", "linear", "smc"}
        Which step of the controller core (``cc_<kind>_step``) the FMU calls.
    par : tuple of float
        The packed parameters (``controller/csrc/ccore_layout.h``), as the loops hand them over.
    state_size, sig_size : int
        The kind's state and signal vector lengths.
    signal_names : tuple of str
        The recorded signals, in the order of the signal vector.
    signal_info : dict
        Name to (unit, description).
    reference_par : tuple of float
        ``CC_REFERENCE_*``: Phi, Gamma, the angular frequencies of r(t).
    r_sin, r_cos : tuple of float
        r(t) = r_offset + sum a_i sin(w_i t) + b_i cos(w_i t).
    r_offset : float
    t0, h, t_stop : float
        Start time, step and stop time (s) of the scenario.
    method, scenario : str
        The scenario's ``[controller].method`` and name, for the description.
    """

    kind: str
    par: tuple[float, ...]
    state_size: int
    sig_size: int
    signal_names: tuple[str, ...]
    signal_info: dict[str, tuple[str, str]]
    reference_par: tuple[float, ...]
    r_sin: tuple[float, ...]
    r_cos: tuple[float, ...]
    r_offset: float
    t0: float
    h: float
    t_stop: float
    method: str
    scenario: str

    @property
    def description(self) -> str:
        """The model description's ``description``: what it is and what a target needs."""
        return (
            f"cosim controller {self.method!r} of scenario {self.scenario!r} with its reference model, "
            f"compiled C (the controller core cosim runs); fixed step h = {self.h!r} s; needs on the target: "
            "nothing but this FMU (its binary links the C library and libm only; sources/ rebuilds it)"
        )


def c_form(controller: Any, *, reference: Any, t0: float, h: float, t_stop: float, method: str, scenario: str) -> CForm:
    """The :class:`CForm` of a designed controller (its C core's arrays) and reference model.

    Parameters
    ----------
    controller : controller object
        A :class:`controller.ProposedController`, :class:`controller.StateFeedbackController`
        or :class:`controller.SlidingModeController` stepping in the C core.
    reference : cosim.loop.blocks.ReferenceModel
        The reference model z_r' = A z_r + B r(t), z_r(t0) = 0.

    Raises
    ------
    CFmuError
        The controller has no C form (another class, or ``core = "python"``), or its
        numbers are not finite; the message says which.
    """
    from controller import core_layout as CL
    from controller import native
    from controller.baselines import SlidingModeController, StateFeedbackController
    from controller.proposed import PROPOSED_SIGNAL_OFFSETS, ProposedController

    kinds: dict[type, tuple[str, dict[str, int]]] = {
        ProposedController: ("proposed", PROPOSED_SIGNAL_OFFSETS),
        StateFeedbackController: ("linear", {"u_n": CL.LINEAR_G_UN}),
        SlidingModeController: ("smc", {"sigma": CL.SMC_G_SIGMA, "u_eq": CL.SMC_G_UEQ, "u_sw": CL.SMC_G_USW}),
    }
    entry = kinds.get(type(controller))
    step = controller.native_step() if entry is not None and hasattr(controller, "native_step") else None
    if entry is None or step is None:
        raise CFmuError(
            f"[controller].method = {method!r}: the controller {type(controller).__name__} has no C form here "
            "(the C FMU carries the proposed controllers, state feedback, LQR and SMC stepping in the C core; "
            "for a controller that exists only in Python use --form python)"
        )
    kind, offsets = entry
    names = tuple(controller.signal_names)
    misplaced = [n for i, n in enumerate(names) if offsets.get(n) != i]
    if misplaced:
        raise CFmuError(f"{kind}: the signals {misplaced} are not where the C core writes them")
    par = np.asarray(step.par, dtype=float)
    _, state_size, sig_size = native.KINDS[kind]
    Phi, Gamma = reference.augmented_step(h)
    terms = reference.signal.terms
    if len(terms) > CL.REFERENCE_MAX_TERMS:
        raise CFmuError(
            f"[reference]: {len(terms)} terms; the C reference model takes at most {CL.REFERENCE_MAX_TERMS}"
        )
    ref = np.zeros(CL.REFERENCE_PAR_SIZE)
    ref[CL.REFERENCE_P_N_TERMS] = len(terms)
    ref[CL.REFERENCE_P_PHI : CL.REFERENCE_P_PHI + 16] = np.asarray(Phi, dtype=float).reshape(16)
    gamma = ref[CL.REFERENCE_P_GAMMA : CL.REFERENCE_P_GAMMA + 4 * CL.REFERENCE_MAX_EXO].reshape(4, CL.REFERENCE_MAX_EXO)
    gamma[:, : 2 * len(terms) + 1] = Gamma
    ref[CL.REFERENCE_P_OMEGA : CL.REFERENCE_P_OMEGA + len(terms)] = [t.angular_frequency for t in terms]
    coefficients = [t.sin_cos_coefficients() for t in terms]
    pad = CL.REFERENCE_MAX_TERMS - len(terms)
    r_sin = tuple(float(a) for a, _ in coefficients) + (0.0,) * pad
    r_cos = tuple(float(b) for _, b in coefficients) + (0.0,) * pad
    numbers = [*par.tolist(), *ref.tolist(), *r_sin, *r_cos, float(reference.signal.offset), t0, h]
    # u_max = inf (no output limit) is the one non-finite number a design holds
    bad = [x for i, x in enumerate(numbers) if math.isnan(x) or (math.isinf(x) and not _is_umax(kind, i))]
    if bad:
        raise CFmuError(f"{kind}: the designed numbers hold non-finite values {bad[:4]}; nothing to compile")
    info = getattr(controller, "signal_info", {}) or {}
    return CForm(
        kind=kind,
        par=tuple(par.tolist()),
        state_size=int(state_size),
        sig_size=int(sig_size),
        signal_names=names,
        signal_info={n: (str(info.get(n, ("", n))[0]), str(info.get(n, ("", n))[1])) for n in names},
        reference_par=tuple(ref.tolist()),
        r_sin=r_sin,
        r_cos=r_cos,
        r_offset=float(reference.signal.offset),
        t0=float(t0),
        h=float(h),
        t_stop=float(t_stop),
        method=method,
        scenario=scenario,
    )


def _is_umax(kind: str, index: int) -> bool:
    from controller import core_layout as CL

    return kind == "proposed" and index == CL.PROPOSED_P_UMAX


# --------------------------------------------------------------------------- the variable table


@dataclass(frozen=True)
class CVariable:
    """One variable of the controller FMU (both model descriptions and cfmu_config.h)."""

    name: str
    vr: int
    causality: str
    variability: str
    description: str
    unit: str | None = None
    start: float | None = None
    initial: str | None = None
    fmi_versions: tuple[int, ...] = SUPPORTED_VERSIONS


def variable_table(form: CForm) -> tuple[CVariable, ...]:
    """The FMU's variables: inputs, u, h, time (FMI 3.0 only), the signals, in this order."""
    rows = [CVariable(n, i, "input", "continuous", text, unit, start=0.0) for i, (n, unit, text) in enumerate(INPUTS)]
    rows.append(CVariable("u", VR_U, "output", "discrete", "control force u_k, held over [t_k, t_k + h)", "N"))
    rows.append(
        CVariable(
            "h", VR_H, "parameter", "fixed", "communication step the controller is designed for", "s", form.h, "exact"
        )
    )
    rows.append(CVariable("time", VR_TIME, "independent", "continuous", "simulation time", "s", fmi_versions=(3,)))
    for i, name in enumerate(form.signal_names):
        unit, text = form.signal_info[name]
        declared = unit if unit in _UNITS else None
        if unit and declared is None:
            text = f"{text} [{unit}]"
        rows.append(CVariable(name, VR_SIGNAL0 + i, "output", "discrete", text, declared))
    return tuple(rows)


def guid(form: CForm, fmi_version: int) -> str:
    """GUID / instantiation token: changes with any number, name or source of the FMU."""
    digest = hashlib.sha256(repr((form, fmi_version, __version__)).encode())
    for path in _source_paths(fmi_version):
        digest.update(path.read_bytes())
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"cartpendulum-cosim-controller:{digest.hexdigest()}")) + "}"


def _c_double(value: float) -> str:
    if math.isinf(value):
        return "HUGE_VAL" if value > 0 else "-HUGE_VAL"
    text = repr(float(value))  # the shortest text that reads back as the same double
    return text if any(c in text for c in ".en") else text + ".0"


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def generate_config_h(form: CForm, fmi_version: int) -> str:
    """``cfmu_config.h``: FMI version, GUID, value references, sizes, the kind's functions, t0, h."""
    lines = [
        "/* Generated by cosim/export/controller_c.py at export: do not edit. */",
        "#ifndef CFMU_CONFIG_H",
        "#define CFMU_CONFIG_H",
        "",
        "#ifndef FMI_VERSION",
        f"#define FMI_VERSION {fmi_version}",
        "#endif",
        f'#define CFMU_MODEL_IDENTIFIER "{MODEL_IDENTIFIER}"',
        f'#define CFMU_GUID "{guid(form, fmi_version)}"',
        "",
        f"/* the controller: cc_{form.kind}_reset / cc_{form.kind}_step of the controller core */",
        f"#define CFMU_CONTROLLER_RESET cc_{form.kind}_reset",
        f"#define CFMU_CONTROLLER_STEP cc_{form.kind}_step",
        f"#define CFMU_PAR_SIZE {len(form.par)}",
        f"#define CFMU_STATE_SIZE_ALLOC {max(form.state_size, 1)}",
        f"#define CFMU_N_SIGNALS {len(form.signal_names)}",
        f"#define CFMU_N_SIGNALS_ALLOC {max(form.sig_size, len(form.signal_names), 1)}",
        "",
        "/* the grid t_k = t0 + k h (s) */",
        f"#define CFMU_T0 {_c_double(form.t0)}",
        f"#define CFMU_STEP_SIZE {_c_double(form.h)}",
        "",
        "/* value references */",
    ]
    for v in variable_table(form):
        if fmi_version in v.fmi_versions or v.name == "time":
            macro = {"u": "U", "h": "H", "time": "TIME"}.get(v.name)
            if macro is not None:
                lines.append(f"#define CFMU_VR_{macro} {v.vr}u")
            elif v.causality == "input":
                lines.append(f"#define CFMU_VR_INPUT_{v.name.upper()} {v.vr}u")
    lines += [f"#define CFMU_VR_SIGNAL0 {VR_SIGNAL0}u", "", "#endif /* CFMU_CONFIG_H */", ""]
    return "\n".join(lines)


def _c_array(values: Sequence[float], per_line: int = 3) -> str:
    items = [_c_double(v) for v in values]
    rows = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return "{\n    " + ",\n    ".join(rows) + ",\n}" if rows else "{0}"


def generate_design_c(form: CForm) -> str:
    """``cfmu_design.c``: the designed numbers, each the shortest decimal of its double (exact)."""
    names = list(form.signal_names) or [""]
    return "\n".join(
        [
            "/* Generated by cosim/export/controller_c.py at export: do not edit.",
            f" * The designed numbers of the controller {form.method!r} of scenario {form.scenario!r}:",
            " * its packed parameters (controller/csrc/ccore_layout.h, the layout the compiled loop",
            " * hands to the same C core), the reference model's exact step and r(t). */",
            "#include <math.h>",
            "",
            '#include "cfmu.h"',
            "",
            f"/* CC_{form.kind.upper()}_P_* */",
            f"const double cfmu_par[CFMU_PAR_SIZE] = {_c_array(form.par)};",
            "",
            "/* CC_REFERENCE_P_*: number of sinusoids, Phi = expm(A h), Gamma, angular frequencies (rad/s) */",
            f"const double cfmu_reference_par[CC_REFERENCE_PAR_SIZE] = {_c_array(form.reference_par)};",
            "",
            "/* r(t) = offset + sum_i a_i sin(w_i t) + b_i cos(w_i t) */",
            f"const double cfmu_r_sin[CC_REFERENCE_MAX_TERMS] = {_c_array(form.r_sin)};",
            f"const double cfmu_r_cos[CC_REFERENCE_MAX_TERMS] = {_c_array(form.r_cos)};",
            f"const double cfmu_r_offset = {_c_double(form.r_offset)};",
            "",
            "/* the signals, in the order of the signal vector (value references CFMU_VR_SIGNAL0 + i) */",
            "const char *const cfmu_signal_names[CFMU_N_SIGNALS_ALLOC] = {"
            + ", ".join(_c_string(n) for n in names)
            + "};",
            "",
        ]
    )


# --------------------------------------------------------------------------- model descriptions


def _xml_number(value: float) -> str:
    return repr(float(value))


def source_files(fmi_version: int) -> tuple[str, ...]:
    """The compilation units of the FMI ``fmi_version`` FMU, as ``sources/`` holds them."""
    return (*CCORE_SOURCES, "cfmu_design.c", "cfmu.c", f"fmi{fmi_version}Functions.c")


def _units(variables: Sequence[CVariable], indent: str = "  ") -> list[str]:
    used = sorted({v.unit for v in variables if v.unit})
    lines = [f"{indent}<UnitDefinitions>"]
    for unit in used:
        exponents = "".join(f' {key}="{value}"' for key, value in _UNITS[unit].items())
        lines.append(f"{indent}  <Unit name={quoteattr(unit)}><BaseUnit{exponents}/></Unit>")
    return [*lines, f"{indent}</UnitDefinitions>"]


def _header(form: CForm) -> str:
    return (
        f' modelName="{MODEL_IDENTIFIER}" description={quoteattr(form.description)} author="cartpendulum-cosim"'
        f" version={quoteattr(__version__)}"
        ' generationTool="cartpendulum-cosim (cosim/export/controller_c.py)" variableNamingConvention="flat"'
    )


def _experiment(form: CForm) -> str:
    return (
        f'  <DefaultExperiment startTime="{_xml_number(form.t0)}" stopTime="{_xml_number(form.t_stop)}"'
        f' stepSize="{_xml_number(form.h)}"/>'
    )


def _attributes(v: CVariable) -> str:
    text = f'name={quoteattr(v.name)} valueReference="{v.vr}" causality="{v.causality}" variability="{v.variability}"'
    if v.initial:
        text += f' initial="{v.initial}"'
    return text + f" description={quoteattr(v.description)}"


def generate_model_description_fmi2(form: CForm) -> str:
    """``modelDescription.xml`` for FMI 2.0 Co-Simulation (with SourceFiles)."""
    variables = [v for v in variable_table(form) if 2 in v.fmi_versions]
    index_of = {v.name: i + 1 for i, v in enumerate(variables)}
    inputs = " ".join(str(index_of[n]) for n, _, _ in INPUTS)
    files = "".join(f'<File name="{name}"/>' for name in source_files(2))
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" guid="{guid(form, 2)}"{_header(form)} numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="false"'
        ' canGetAndSetFMUstate="false" canNotUseMemoryManagementFunctions="false">',
        f"    <SourceFiles>{files}</SourceFiles>",
        "  </CoSimulation>",
        *_units(variables),
        "  <LogCategories>",
        *[f'    <Category name="{n}" description={quoteattr(d)}/>' for n, d in _LOG_CATEGORIES],
        "  </LogCategories>",
        _experiment(form),
        "  <ModelVariables>",
    ]
    for i, v in enumerate(variables):
        unit = f" unit={quoteattr(v.unit)}" if v.unit else ""
        start = f' start="{_xml_number(v.start)}"' if v.start is not None else ""
        lines.append(
            f"    <!-- index {i + 1} --><ScalarVariable {_attributes(v)}><Real{unit}{start}/></ScalarVariable>"
        )
    outputs = [v for v in variables if v.causality == "output"]
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    # every output is a direct feedthrough of every input (u_k after y_k is set)
    lines += [f'      <Unknown index="{index_of[v.name]}" dependencies="{inputs}"/>' for v in outputs]
    lines += ["    </Outputs>", "    <InitialUnknowns>"]
    lines += [f'      <Unknown index="{index_of[v.name]}" dependencies="{inputs}"/>' for v in outputs]
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def generate_model_description_fmi3(form: CForm) -> str:
    """``modelDescription.xml`` for FMI 3.0 Co-Simulation."""
    variables = [v for v in variable_table(form) if 3 in v.fmi_versions]
    inputs = " ".join(str(v.vr) for v in variables if v.causality == "input")
    quantities = {"m": "Length", "rad": "Angle", "m/s": "Velocity", "rad/s": "AngularVelocity", "N": "Force"}
    quantities.update({"N.s": "Impulse", "s": "Time"})
    used = sorted({v.unit for v in variables if v.unit})
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="3.0" instantiationToken="{guid(form, 3)}"{_header(form)}>',
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="false"'
        ' canGetAndSetFMUState="false" hasEventMode="false" providesIntermediateUpdate="false"/>',
        *_units(variables),
        "  <TypeDefinitions>",
        *[f'    <Float64Type name="{quantities[u]}" quantity="{quantities[u]}" unit={quoteattr(u)}/>' for u in used],
        "  </TypeDefinitions>",
        "  <LogCategories>",
        *[f'    <Category name="{n}" description={quoteattr(d)}/>' for n, d in _LOG_CATEGORIES],
        "  </LogCategories>",
        _experiment(form),
        "  <ModelVariables>",
    ]
    for v in variables:
        declared = f' declaredType="{quantities[v.unit]}"' if v.unit else ""
        start = f' start="{_xml_number(v.start)}"' if v.start is not None else ""
        lines.append(f"    <Float64 {_attributes(v)}{declared}{start}/>")
    lines += ["  </ModelVariables>", "  <ModelStructure>"]
    outputs = [v for v in variables if v.causality == "output"]
    lines += [f'    <Output valueReference="{v.vr}" dependencies="{inputs}"/>' for v in outputs]
    lines += [f'    <InitialUnknown valueReference="{v.vr}" dependencies="{inputs}"/>' for v in outputs]
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def generate_build_description(fmi_version: int) -> str:
    """``sources/buildDescription.xml`` (FMI 3.0, Sec. 2.5.2; carried by both versions)."""
    files = "\n".join(f'      <SourceFile name="{name}"/>' for name in source_files(fmi_version))
    return "\n".join(
        [
            '<?xml version="1.0" encoding="UTF-8"?>',
            '<fmiBuildDescription fmiVersion="3.0">',
            f'  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}"'
            ' description="Portable C99; link with the math library where it is separate; compile without '
            'contracting products and sums (e.g. -ffp-contract=off) to reproduce u to the bit">',
            '    <SourceFileSet language="C99">',
            files,
            f'      <PreprocessorDefinition name="FMI_VERSION" value="{fmi_version}"/>',
            '      <PreprocessorDefinition name="CC_API" value=""/>',
            '      <IncludeDirectory name="."/>',
            "    </SourceFileSet>",
            '    <Library name="m" description="C math library (libm on POSIX systems)"/>',
            "  </BuildConfiguration>",
            "</fmiBuildDescription>",
            "",
        ]
    )


# --------------------------------------------------------------------------- build and package


def _source_paths(fmi_version: int) -> list[Path]:
    glue = _PACKAGE_DIR / "src"
    return [
        *(_CCORE_DIR / n for n in (*CCORE_SOURCES, *CCORE_HEADERS)),
        glue / "cfmu.c",
        glue / "cfmu.h",
        glue / f"fmi{fmi_version}Functions.c",
        _PACKAGE_DIR / "CMakeLists.txt",
    ]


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
