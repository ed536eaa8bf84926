"""``cosim export-ssp``: the closed loop as an SSP 1.0 package another master can run.

The package (a zip, ``.ssp``) holds::

    SystemStructure.ssd          the system: two components, their connections, the default experiment
    README.md                    what the package holds, the coupling it assumes, how to reproduce it
    resources/<plant>.fmu        the plant FMU of the scenario (ours, or the vendor's)
    resources/Controller.fmu     the scenario's controller and reference model (cosim export-controller,
                                 the C form: the target needs nothing but the FMU)
    resources/plant.ssv          the plant's parameter values (the mapping's [parameters] and the
                                 scenario's initial state, in the FMU's own names and units)
    resources/controller.ssv     the controller's parameter h (fixed; it refuses any other value)

Connections: each plant output the mapping names for d, theta, d_dot, theta_dot goes
to the controller input of that name, and the controller's u to the plant input the
mapping names for u. A mapping's affine conversion ``SI = scale * fmu + offset``
becomes the connection's ``ssc:LinearTransformation`` (factor, offset), so the
controller always sees SI. The disturbance and the actuator fault are master-side
blocks of cosim and are not in the package: the plant's disturbance inputs stay at
their start values and u reaches the plant unchanged. Exporting a scenario with
either active prints a warning and writes the note into the system's description.

The default experiment carries the OSP annotation ``osp:FixedStepAlgorithm`` with
the scenario's step (libcosim reads it) and the start and stop times, and the
annotation :data:`COUPLING_ANNOTATION` naming the coupling the package assumes.

Coupling (:mod:`cosim.loop.coupling`): a fixed-step SSP master such as libcosim steps
every FMU over [t_k, t_k + h) and only then transfers the outputs (Jacobi), so u_k,
computed by the controller from y_k, reaches the plant for [t_(k+1), t_(k+2)): one
communication step later than in cosim's default "gauss-seidel" coupling. During
initialisation libcosim propagates values through the controller's direct
feedthrough, so the plant starts with u_0 over [t_0, t_1). The package therefore
assumes ``coupling = "jacobi"``, and says so in its annotation and README.md:
``cosim run SCENARIO --set simulation.coupling=jacobi`` reproduces libcosim's run of
it (the tests compare the two to 1e-9).

The scenario's initial state is the start value of the plant's states d, theta, d_dot,
theta_dot (outputs with initial = "exact"; the plant has no d0.. parameters), bound in
plant.ssv next to the parameters, as SSP 1.0 and FMI 2.0 allow. libcosim's SSP loader
applies an SSV value only to a parameter or an input: it skips these four with the
warning "Non-input causality for variable plant:d" and the plant would start at rest.
A libcosim user applies them before the first step with the execution's initial-value
call (``CosimExecution.real_initial_value``; the FMU accepts the set in Instantiated
and Initialization Mode); tests/test_export_ssp.py does exactly that from plant.ssv.

Every connector and parameter name is checked against both model descriptions
(existence, causality, type Real) before anything is written.
"""

from __future__ import annotations

import difflib
import sys
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from cosim.export import scenario_bridge as bridge
from cosim.export.controller_fmu import (
    CONTROLLER_INPUTS,
    ExportError,
    export_controller_fmu,
)
from cosim.fmi import PlantMapping
from cosim.scenario import Scenario

PLANT = "plant"
CONTROLLER = "controller"
#: The coupling an SSP package of cosim assumes: the fixed-step (Jacobi) algorithm of SSP masters.
PACKAGE_COUPLING = "jacobi"
#: The SSD annotation type that names it (in the DefaultExperiment's annotations).
COUPLING_ANNOTATION = "org.cartpendulum-cosim.coupling"
COUPLING_NAMESPACE = "https://cartpendulum-cosim/SSP/coupling"
_PLANT_CAUSALITY = {"input": ("input",), "output": ("output",), "parameter": ("parameter", "input")}


def _variables(fmu: Path) -> dict[str, Any]:
    from fmpy import read_model_description

    try:
        md = read_model_description(str(fmu))
    except Exception as exc:  # fmpy raises several kinds on a bad file
        raise ExportError(f"{fmu}: cannot read modelDescription.xml: {exc}") from exc
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise ExportError(
            f"{fmu}: FMI {md.fmiVersion}, co-simulation {'yes' if md.coSimulation else 'no'}: "
            "an SSP 1.0 package here needs FMI 2.0 Co-Simulation FMUs (libcosim runs those); "
            "set [plant] fmi = 2"
        )
    return {v.name: v for v in md.modelVariables}


def _check(fmu: Path, variables: Mapping[str, Any], name: str, causalities: tuple[str, ...], role: str) -> None:
    var = variables.get(name)
    if var is None:
        close = difflib.get_close_matches(name, list(variables), n=3)
        hint = f"; closest: {', '.join(close)}" if close else ""
        raise ExportError(f"{fmu}: {role} {name!r} is not a variable of this FMU{hint}")
    if var.causality not in causalities:
        raise ExportError(
            f"{fmu}: {role} {name!r} has causality {var.causality!r}; expected "
            + " or ".join(repr(c) for c in causalities)
        )
    if var.type != "Real" and causalities != _PLANT_CAUSALITY["parameter"]:
        raise ExportError(f"{fmu}: {role} {name!r} is of type {var.type}; expected Real")


def _neutral_fault(fault: Mapping[str, Any]) -> bool:
    return (
        fault.get("effectiveness", 1.0) == 1.0
        and fault.get("bias", 0.0) == 0.0
        and not any(fault.get("error_gains", ()))
        and not fault.get("sinusoids")
    )


def _ssv(name: str, parameters: Mapping[str, Any], types: Mapping[str, str]) -> str:
    rows = []
    for pname, value in parameters.items():
        kind = types.get(pname, "Real")
        if kind == "Boolean":
            text = "true" if value else "false"
        elif kind == "Integer" or kind == "Enumeration":
            kind, text = "Integer", str(int(value))
        else:
            kind, text = "Real", repr(float(value))
        rows.append(f'    <ssv:Parameter name={quoteattr(pname)}><ssv:{kind} value="{text}"/></ssv:Parameter>')
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        f'version="1.0" name={quoteattr(name)}>\n  <ssv:Parameters>\n'
        + "\n".join(rows)
        + "\n  </ssv:Parameters>\n</ssv:ParameterSet>\n"
    )


def _connector(name: str, kind: str) -> str:
    return f'        <ssd:Connector name={quoteattr(name)} kind="{kind}"><ssc:Real/></ssd:Connector>'


def _connection(start: tuple[str, str], end: tuple[str, str], factor: float = 1.0, offset: float = 0.0) -> str:
    attrs = (
        f"startElement={quoteattr(start[0])} startConnector={quoteattr(start[1])} "
        f"endElement={quoteattr(end[0])} endConnector={quoteattr(end[1])}"
    )
    if factor == 1.0 and offset == 0.0:
        return f"      <ssd:Connection {attrs}/>"
    return (
        f"      <ssd:Connection {attrs}>\n"
        f'        <ssc:LinearTransformation factor="{factor!r}" offset="{offset!r}"/>\n'
        "      </ssd:Connection>"
    )


def export_ssp(scenario: Scenario, output: str | Path, *, controller_fmu: str | Path | None = None) -> Path:
    """Write the scenario's closed loop as an SSP 1.0 package to ``output`` (atomically).

    Parameters
    ----------
    scenario : mapping
        A resolved scenario; its plant must be an FMI 2.0 Co-Simulation FMU.
    output : path-like
        The ``.ssp`` file to write.
    controller_fmu : path-like, optional
        A controller FMU exported before (:func:`export_controller_fmu`); exported
        now from ``scenario`` when omitted.

    Returns
    -------
    Path

    Raises
    ------
    ExportError
        A name in the package that is not in a model description, or has the wrong
        causality or type (with the closest matches); a plant that is not FMI 2.0 CS;
        a controller with no exportable form. Nothing is written then.
    """
    output = Path(output)
    if output.suffix != ".ssp":
        raise ExportError(f"-o {str(output)!r}: expected a file name ending in .ssp")
    plant_fmu, mapping = bridge.plant_fmu_and_mapping(scenario)
    plant_fmu = Path(plant_fmu)
    t0, t_stop, h, _ = bridge.timing(scenario)
    notes = _master_side_notes(scenario)
    for note in notes:
        print(f"cosim export-ssp: warning: {bridge.source(scenario)}: {note}", file=sys.stderr)
    with tempfile.TemporaryDirectory(prefix="cosim_ssp_") as tmp:
        ctrl_fmu = (
            Path(controller_fmu) if controller_fmu else export_controller_fmu(scenario, Path(tmp) / "Controller.fmu")
        )
        plant_vars = _variables(plant_fmu)
        system = _checked_system(plant_fmu, plant_vars, ctrl_fmu, mapping)
        plant_res = f"resources/{plant_fmu.name}"
        ctrl_res = "resources/Controller.fmu"
        if plant_res == ctrl_res:
            plant_res = "resources/Plant.fmu"
        name = bridge.scenario_name(scenario)
        description = (
            f"cosim scenario {name!r}: plant FMU and controller FMU, fixed step {h!r} s, "
            f"coupling {PACKAGE_COUPLING!r} (README.md)"
        )
        if notes:
            description += "; " + "; ".join(notes)
        ssd = _ssd_text(
            system, name=name, description=description, resources=(plant_res, ctrl_res), timing=(t0, t_stop, h)
        )
        plant_types = {n: v.type for n, v in plant_vars.items()}
        readme = _readme(scenario, name=name, notes=notes, resources=(plant_res, ctrl_res), step=h)
        partial = output.with_name(output.name + ".partial")
        output.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", ssd)
            zf.writestr("README.md", readme)
            zf.write(plant_fmu, plant_res)
            zf.write(ctrl_fmu, ctrl_res)
            zf.writestr("resources/plant.ssv", _ssv("plant", mapping.parameters, plant_types))
            zf.writestr("resources/controller.ssv", _ssv("controller", {"h": h}, {"h": "Real"}))
        partial.replace(output)
    return output


def _readme(scenario: Scenario, *, name: str, notes: list[str], resources: tuple[str, str], step: float) -> str:
    """README.md of the package: its parts, the coupling it assumes and how to reproduce a run."""
    source = bridge.source(scenario)
    own = bridge.coupling(scenario)
    lines = [
        f"# cosim scenario {name!r} as an SSP 1.0 package",
        "",
        f"Exported by cartpendulum-cosim from `{source}`.",
        "",
        f"- `{resources[0]}`: the plant FMU; `resources/plant.ssv` its parameter values and initial state",
        f"- `{resources[1]}`: the controller with its reference model, compiled C; the target needs "
        "nothing but this FMU; `resources/controller.ssv` its fixed step h",
        f"- `SystemStructure.ssd`: the connections and a fixed-step experiment with step {step!r} s",
        "",
        "## Coupling",
        "",
        f"This package assumes the coupling `{PACKAGE_COUPLING}`: a fixed-step master (libcosim's "
        "fixed-step algorithm) steps every FMU over [t_k, t_k + h) with the inputs it holds, then "
        "exchanges outputs, so the plant holds u_(k-1) over [t_k, t_k + h) (u_0 over the first step). "
        "cosim reproduces such a run with",
        "",
        f"    cosim run {source} --set simulation.coupling={PACKAGE_COUPLING}",
        "",
        f"The scenario's own coupling is `{own}`"
        + (
            " (u_k over [t_k, t_k + h)): its `cosim run` differs from this package's run by one step of u."
            if own != PACKAGE_COUPLING
            else "."
        ),
        "",
        "The plant's initial state is the start value of its state outputs (in `plant.ssv`); a master "
        "whose SSP loader applies values to parameters and inputs only (libcosim) must set these four "
        "as initial values itself.",
    ]
    if notes:
        lines += ["", "## Not in this package", "", *[f"- {note}" for note in notes]]
    return "\n".join(lines) + "\n"


def _master_side_notes(scenario: Scenario) -> list[str]:
    """What the package leaves out: the master-side blocks an SSP cannot carry."""
    blocks = bridge.master_side_blocks(scenario)
    notes = []
    if blocks["disturbance"] != "none":
        notes.append(
            f"the disturbance {blocks['disturbance']!r} is a cosim master-side block and is not in this package"
        )
    if not _neutral_fault(blocks["fault"]):
        notes.append(
            "the actuator fault is a cosim master-side block and is not in this package (u reaches the plant unchanged)"
        )
    return notes


@dataclass(frozen=True)
class _System:
    """The SSD's connectors of each component and the connections between them."""

    plant_connectors: list[str]
    controller_connectors: list[str]
    connections: list[str]


def _checked_system(plant_fmu: Path, plant_vars: dict[str, Any], ctrl_fmu: Path, mapping: PlantMapping) -> _System:
    """The connectors and connections, every name checked against both model descriptions
    (before anything is written)."""
    ctrl_vars = _variables(ctrl_fmu)
    system = _System([], [], [])
    for signal in CONTROLLER_INPUTS:
        sm = mapping.outputs[signal]
        _check(plant_fmu, plant_vars, sm.variable, ("output",), f"the output mapped to {signal}")
        _check(ctrl_fmu, ctrl_vars, signal, ("input",), "controller input")
        system.plant_connectors.append(_connector(sm.variable, "output"))
        system.controller_connectors.append(_connector(signal, "input"))
        system.connections.append(_connection((PLANT, sm.variable), (CONTROLLER, signal), sm.scale, sm.offset))
    u_map = mapping.inputs["u"]
    _check(plant_fmu, plant_vars, u_map.variable, ("input",), "the input mapped to u")
    _check(ctrl_fmu, ctrl_vars, "u", ("output",), "controller output")
    system.plant_connectors.append(_connector(u_map.variable, "input"))
    system.controller_connectors.append(_connector("u", "output"))
    system.connections.append(
        _connection((CONTROLLER, "u"), (PLANT, u_map.variable), 1.0 / u_map.scale, -u_map.offset / u_map.scale)
    )
    for pname in mapping.parameters:
        if getattr(plant_vars.get(pname), "initial", None) == "exact":  # a state's start value (an output)
            continue
        _check(plant_fmu, plant_vars, pname, _PLANT_CAUSALITY["parameter"], "parameter")
    _check(ctrl_fmu, ctrl_vars, "h", ("parameter",), "controller parameter")
    for vname, var in ctrl_vars.items():
        if var.causality == "output" and vname != "u":
            system.controller_connectors.append(_connector(vname, "output"))
    return system


#: The root element's namespaces and SSP version (its name and generating tool follow).
_SSD_ROOT_ATTRIBUTES = " ".join(
    (
        'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"',
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"',
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"',
        'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"',
        'version="1.0"',
    )
)
#: The coupling annotation's description.
_COUPLING_NOTE = (
    "every FMU steps over [t_k, t_k + h) with the inputs it holds, then outputs are exchanged; "
    f"cosim run reproduces it with --set simulation.coupling={PACKAGE_COUPLING}"
)


def _ssd_text(
    system: _System, *, name: str, description: str, resources: tuple[str, str], timing: tuple[float, float, float]
) -> str:
    """SystemStructure.ssd: the two components, their connections and the fixed-step experiment."""
    plant_res, ctrl_res = resources
    t0, t_stop, h = timing
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {_SSD_ROOT_ATTRIBUTES} name={quoteattr(name)} generationTool="cartpendulum-cosim">
  <ssd:System name={quoteattr(name)} description={quoteattr(description)}>
    <ssd:Elements>
      <ssd:Component name="{PLANT}" source="{plant_res}" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
{chr(10).join(system.plant_connectors)}
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/plant.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="{CONTROLLER}" source="{ctrl_res}" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
{chr(10).join(system.controller_connectors)}
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/controller.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
{chr(10).join(system.connections)}
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="{t0!r}" stopTime="{t_stop!r}">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm>
          <osp:FixedStepAlgorithm baseStepSize="{h!r}"/>
        </osp:Algorithm>
      </ssc:Annotation>
      <ssc:Annotation type="{COUPLING_ANNOTATION}">
        <cosim:Coupling xmlns:cosim="{COUPLING_NAMESPACE}" scheme="{PACKAGE_COUPLING}" description="{_COUPLING_NOTE}"/>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
'''
