"""The C side of the controller FMU (:mod:`cosim.export.controller_c`): the parameters and the generated sources.

:func:`c_form` designs the controller once and gathers what the C FMU holds (:class:`CForm`:
the packed parameters of the controller's C core, the reference model's exact-step
matrices and the terms of r(t)); :func:`variable_table` lists every variable, from which
:func:`generate_config_h` (value references, sizes, the kind's functions, t0, h, GUID),
:func:`generate_design_c` (the numbers), both model descriptions and
``buildDescription.xml`` are generated. The build and the packaging are in
:mod:`cosim.export.controller_c`.
"""

from __future__ import annotations

import hashlib
import math
import uuid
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


def _source_paths(fmi_version: int) -> list[Path]:
    glue = _PACKAGE_DIR / "src"
    return [
        *(_CCORE_DIR / n for n in (*CCORE_SOURCES, *CCORE_HEADERS)),
        glue / "cfmu.c",
        glue / "cfmu.h",
        glue / f"fmi{fmi_version}Functions.c",
        _PACKAGE_DIR / "CMakeLists.txt",
    ]
