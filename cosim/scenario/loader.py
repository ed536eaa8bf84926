"""Scenario files (TOML): read, overridden and validated once into a typed :class:`~cosim.scenario.Scenario`.

A scenario is validated key by key: unknown keys are rejected and every value is
checked for type and range, with messages naming the file, the key path and what
was expected, e.g.::

    scenarios/x.toml: [simulation].step = -0.001: expected a number > 0

A misspelt key is named with the closest valid ones. The result of
:func:`load_scenario` / :func:`validate_scenario` is the *resolved* scenario, a
frozen :class:`~cosim.scenario.Scenario` (:mod:`cosim.scenario.model`) with every
default filled in and every path made absolute. It is what
:func:`cosim.run.scenario_run.run_scenario` takes; its :meth:`~cosim.scenario.Scenario.to_dict`
is what metadata.json records and validating that dict gives the scenario back.

Sections and keys
-----------------
Every table and key, with its type, default, unit and allowed values, is specified once
in :mod:`cosim.scenario.spec` (:data:`~cosim.scenario.spec.KEYS`): each table below is
checked against :func:`~cosim.scenario.spec.keys_of`, and the user's reference page
``docs/scenario-reference.md`` is generated from it. What the loader adds to a key's
own check: ``stop - start`` must be a whole number of steps (to 1e-9 relative) whose
rows fit in memory (:mod:`cosim.loop.sizing`); ``[plant].mapping`` is read on load by
:class:`cosim.fmi.PlantMapping`; a variable that ``[plant.parameters]``, the mapping's
``[parameters]`` or ``[plant.initial_state]`` set twice is refused, naming both;
``[design].A``/``B`` only with ``source = "matrices"``; ``[disturbance].mass_matrix`` is
required when no ``[design.parameters]`` give M0; the ``[controller]`` options are
checked against the option specs of :mod:`controller.factory`
(:func:`controller.resolve_options`) and passed as written to
:func:`controller.make_controller`; a file with the former
``[plant.initial_state_parameters]`` is refused, saying where they go now.

Overrides: ``--set key.path=value`` (a TOML inline table as the value replaces a
whole table: ``--set 'controller={method = "lqr"}'``) and ``--unset key.path``;
see :mod:`cosim.scenario.overrides`. They are applied to the file's tables before
validation and validated the same way.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from controller import METHODS, ControllerConfigError, ControllerOptionError, method_options, resolve_options
from controller.design import nominal_mass_matrix
from cosim.errors import CosimError, ScenarioError
from cosim.fmi.mapping import PlantMapping
from cosim.loop.blocks import Sinusoid
from cosim.loop.coupling import COUPLINGS
from cosim.loop.sizing import block_bytes_per_row, check_steps_fit
from cosim.metrics import MetricOptions
from cosim.package_data import did_you_mean, resolve_scenario_argument

# the loader's own names for the checks, so its table builders read as before the split
from cosim.scenario.checks import Checker as _Checker
from cosim.scenario.checks import closest
from cosim.scenario.checks import resolve_path as _resolve_path
from cosim.scenario.checks import type_name as _type_name
from cosim.scenario.hardware_tables import validate_hardware
from cosim.scenario.limits import (
    MAX_NESTING,
    MAX_SCENARIO_BYTES,
    MAX_SINUSOID_TERMS,
    check_structure,
    deepest_line,
    largest_line,
)
from cosim.scenario.model import (
    DEFAULT_PHYSICAL_PARAMETERS,
    STATE_NAMES,
    ControllerSettings,
    DesignSettings,
    DisturbanceSettings,
    FaultSettings,
    FrozenMap,
    OutputSettings,
    PlantSettings,
    ReferenceSettings,
    Scenario,
    ScenarioInfo,
    SimulationSettings,
)
from cosim.scenario.overrides import apply_overrides, override_texts
from cosim.scenario.overrides import format_value as _fmt
from cosim.scenario.requirements import validate_requirements
from cosim.scenario.spec import keys_of

_NONNEGATIVE_PARAMETERS = ("eta_c", "eta_p")
#: ``[output].format``: the time series formats cosim.results.formats writes (its FORMATS;
#: the scenario and the result files are sibling layers, neither imports the other)
TIMESERIES_FORMATS = ("csv", "parquet", "mat")


def _sinusoids(ck: _Checker, path: tuple, value: Any) -> tuple[Sinusoid, ...]:
    if not isinstance(value, (list, tuple)):
        ck.fail(
            path,
            f"expected an array of tables {{amplitude, angular_frequency, phase, function}}, got {_type_name(value)}",
            value=value,
        )
    if len(value) > MAX_SINUSOID_TERMS:
        ck.fail(
            path,
            f"{len(value):,} terms; a sum of sinusoids has at most {MAX_SINUSOID_TERMS} "
            "(each term is 2 states of the reference model at every step)",
        )
    out = []
    for i, item in enumerate(value):
        p = (*path, i)
        if isinstance(item, Sinusoid):  # from a Scenario's to_dict, already checked
            item = {
                "amplitude": item.amplitude,
                "angular_frequency": item.angular_frequency,
                "phase": item.phase,
                "function": item.function,
            }
        item = ck.table(p, item, keys_of("reference.terms[]"))
        for key in ("amplitude", "angular_frequency"):
            if key not in item:
                ck.fail((*p, key), "missing; expected a number")
        out.append(
            Sinusoid(
                amplitude=ck.number((*p, "amplitude"), item["amplitude"]),
                angular_frequency=ck.number((*p, "angular_frequency"), item["angular_frequency"], ge=0),
                phase=ck.number((*p, "phase"), item.get("phase", 0.0)),
                function=ck.string((*p, "function"), item.get("function", "sin"), choices=("sin", "cos")),
            )
        )
    return tuple(out)


def _simulation(ck: _Checker, top: Mapping[str, Any]) -> SimulationSettings:
    sim = ck.table(("simulation",), top.get("simulation", {}), keys_of("simulation"))
    for key in ("stop", "step"):
        if key not in sim:
            ck.fail(("simulation", key), "missing; expected a number" + (" > 0" if key == "step" else " > start"))
    start = ck.number(("simulation", "start"), sim.get("start", SimulationSettings.start))
    stop = ck.number(("simulation", "stop"), sim["stop"])
    step = ck.number(("simulation", "step"), sim["step"], gt=0)
    if not stop > start:
        ck.fail(("simulation", "stop"), f"expected a number > [simulation].start = {_fmt(start)}", value=stop)
    steps_float = (stop - start) / step
    if not math.isfinite(steps_float):  # a span past the largest float
        ck.fail(("simulation", "stop"), "(stop - start) / step is not a finite number of steps", value=stop)
    n_steps = round(steps_float)
    if n_steps < 1:
        ck.fail(("simulation", "step"), f"expected a number <= stop - start = {_fmt(stop - start)}", value=step)
    if abs(steps_float - n_steps) > 1e-9 * max(1.0, steps_float):
        ck.fail(
            ("simulation", "step"),
            f"(stop - start) / step = {steps_float!r} is not a whole number of steps; "
            "choose stop, start and step so that it is",
            value=step,
        )
    overridden = any(ck.is_overridden(("simulation", key)) for key in ("start", "stop", "step"))
    check_steps_fit(
        n_steps,
        error=ScenarioError,
        what=(f"{ck.source}: " if ck.source else "")
        + f"[simulation] (stop - start) / step = {n_steps:,} steps"
        + (" (from --set)" if overridden else ""),
    )
    coupling = ck.string(
        ("simulation", "coupling"), sim.get("coupling", SimulationSettings.coupling), choices=COUPLINGS
    )
    return SimulationSettings(start=start, stop=stop, step=step, coupling=coupling)


def _mapping(ck: _Checker, value: Any, base_dir: Path) -> tuple[Any, str | None]:
    """The ``[plant].mapping`` as a PlantMapping (read now, by the FMI layer), and its file."""
    path = ("plant", "mapping")
    where = ck.path_text(path)
    try:
        if isinstance(value, str):
            file = _resolve_path(ck.string(path, value), base_dir)
            return PlantMapping.from_toml(file), file
        if isinstance(value, Mapping):
            source = f"{ck.source}: {where}" if ck.source else where
            return PlantMapping.from_dict(value, source=source), None
    except CosimError as exc:  # MappingError: it names the key and the value
        raise ScenarioError(str(exc) + (" (from --set)" if ck.is_overridden(path) else "")) from exc
    ck.fail(path, f"expected a path (string) or an inline table, got {_type_name(value)}", value=value)
    raise AssertionError  # unreachable: fail raises


def _plant(ck: _Checker, top: Mapping[str, Any], base_dir: Path) -> PlantSettings:
    raw = top.get("plant", {})
    if isinstance(raw, Mapping) and "initial_state_parameters" in raw:
        raise ScenarioError(
            f"{ck.source or 'scenario'}: [plant.initial_state_parameters]: is no longer used: the initial state "
            "now goes through the mapping. For an FMU that takes its initial state from parameters, name them in "
            "the mapping file's [initial_state] table, in the form of its [outputs] (e.g. theta = { variable = "
            '"phi_start", scale = -0.017453292519943295 }); each [plant.initial_state] value (SI) then sets that '
            "parameter, converted (fmu = (SI - offset) / scale), and otherwise the start value of the FMU "
            "variable that the mapping's [outputs] names for that state; remove this table"
            + (" (from --set)" if ck.is_overridden(("plant", "initial_state_parameters")) else "")
        )
    pl = ck.table(("plant",), raw, keys_of("plant"))
    fmu = _resolve_path(ck.string(("plant", "fmu"), pl["fmu"]), base_dir) if pl.get("fmu") is not None else None
    mapping, mapping_file = (None, None) if pl.get("mapping") is None else _mapping(ck, pl["mapping"], base_dir)
    if mapping_file is None and isinstance(pl.get("mapping_file"), str):  # a written scenario's provenance
        mapping_file = pl["mapping_file"]
    params = ck.table(("plant", "parameters"), pl.get("parameters", {}))
    plant_params: dict[str, Any] = {}
    for name, value in params.items():
        p = ("plant", "parameters", name)
        if isinstance(value, (bool, int)):
            plant_params[name] = value
        elif isinstance(value, float):
            plant_params[name] = ck.number(p, value)
        else:
            ck.fail(p, f"expected a number or a boolean, got {_type_name(value)}", value=value)
    init = ck.table(("plant", "initial_state"), pl.get("initial_state", {}), keys_of("plant.initial_state"))
    initial_state = {n: ck.number(("plant", "initial_state", n), init[n]) for n in STATE_NAMES if n in init}
    plant = PlantSettings(
        fmu=fmu,
        fmi=int(ck.number(("plant", "fmi"), pl.get("fmi", PlantSettings.fmi), integer=True, choices=(2, 3))),
        interface=ck.string(
            ("plant", "interface"), pl.get("interface", PlantSettings.interface), choices=("auto", "cs", "me")
        ),  # type: ignore[arg-type]
        plausibility=ck.string(
            ("plant", "plausibility"),
            pl.get("plausibility", PlantSettings.plausibility),  # type: ignore[arg-type]
            choices=("refuse", "warn", "off"),
        ),
        mapping=mapping,
        mapping_file=mapping_file,
        parameters=FrozenMap(plant_params),
        initial_state=FrozenMap(initial_state),
    )
    try:
        plant.start_values()  # one FMU variable set in two places is refused, naming both
    except ScenarioError as exc:
        overridden = any(
            o[:2] in {("plant", k) for k in ("parameters", "initial_state", "mapping")} or o == ("plant",)
            for o in ck.overridden
        )
        raise ScenarioError(f"{ck.source or 'scenario'}: {exc}" + (" (from --set)" if overridden else "")) from None
    return plant


def _design(ck: _Checker, top: Mapping[str, Any]) -> tuple[DesignSettings, dict[str, float]]:
    de = ck.table(("design",), top.get("design", {}), keys_of("design"))
    source = ck.string(
        ("design", "source"), de.get("source", DesignSettings.source), choices=("parameters", "matrices", "linearize")
    )
    explicit_parameters = de.get("parameters") is not None
    dp = ck.table(("design", "parameters"), de.get("parameters") or {}, keys_of("design.parameters"))
    phys = {}
    for name, default in DEFAULT_PHYSICAL_PARAMETERS.items():
        p = ("design", "parameters", name)
        if name in _NONNEGATIVE_PARAMETERS:
            phys[name] = ck.number(p, dp.get(name, default), ge=0)
        else:
            phys[name] = ck.number(p, dp.get(name, default), gt=0)
    A = B = None
    if source == "matrices":
        for key in ("A", "B"):
            if key not in de:
                ck.fail(("design", key), 'missing; required when [design].source = "matrices"')
        A = tuple(tuple(row) for row in ck.matrix(("design", "A"), de["A"], 4, 4))
        b = de["B"]
        if isinstance(b, (list, tuple)) and b and all(isinstance(row, (list, tuple)) for row in b):
            b = [row[0] if len(row) == 1 else row for row in b]
        B = tuple(ck.vector(("design", "B"), b, 4))
    else:
        for key in ("A", "B"):
            if de.get(key) is not None:
                ck.fail(("design", key), f'only used with [design].source = "matrices" (source is {_fmt(source)})')
    design = DesignSettings(
        source=source,
        # The physical parameters when they are used (the model, or M0), else None.
        parameters=FrozenMap(phys) if (source == "parameters" or explicit_parameters) else None,
        A=A,
        B=B,
        operating_point=tuple(
            ck.vector(("design", "operating_point"), de.get("operating_point", DesignSettings.operating_point), 4)
        ),
        input_point=ck.number(("design", "input_point"), de.get("input_point", DesignSettings.input_point)),
    )
    return design, phys


def _disturbance(ck: _Checker, top: Mapping[str, Any], design: DesignSettings) -> DisturbanceSettings:
    defaults = DisturbanceSettings()
    di = ck.table(("disturbance",), top.get("disturbance", {}), keys_of("disturbance"))
    kind = ck.string(("disturbance", "type"), di.get("type", defaults.type), choices=("none", "paper", "paper-random"))
    if di.get("mass_matrix") is not None:
        mass_matrix = ck.matrix(("disturbance", "mass_matrix"), di["mass_matrix"], 2, 2)
    elif design.parameters is not None:
        phys = design.parameters
        mass_matrix = nominal_mass_matrix(**{k: phys[k] for k in ("Mc", "Mp", "lg", "Ir")}).tolist()
    elif kind != "none":
        ck.fail(
            ("disturbance", "mass_matrix"),
            f"missing; required (a 2x2 array) when [design].source = {_fmt(design.source)} "
            "and no [design.parameters] are given to derive M0 from",
        )
    else:
        mass_matrix = None
    return DisturbanceSettings(
        type=kind,
        amplitudes=tuple(ck.vector(("disturbance", "amplitudes"), di.get("amplitudes", defaults.amplitudes), 2)),
        coefficients=tuple(
            ck.vector(("disturbance", "coefficients"), di.get("coefficients", defaults.coefficients), 2)
        ),
        random_gain=ck.number(("disturbance", "random_gain"), di.get("random_gain", defaults.random_gain)),
        seed=int(ck.number(("disturbance", "seed"), di.get("seed", defaults.seed), integer=True, ge=0)),
        mass_matrix=tuple(tuple(row) for row in mass_matrix) if mass_matrix is not None else None,
        friction=ck.number(("disturbance", "friction"), di.get("friction", defaults.friction), ge=0),
        friction_velocity=ck.number(
            ("disturbance", "friction_velocity"), di.get("friction_velocity", defaults.friction_velocity), gt=0
        ),
    )


#: Controller methods the master provides itself (not the controller package's):
#: ``"fmu"`` steps a controller FMU (:mod:`cosim.fmi.fmu_controller`).
MASTER_CONTROLLER_METHODS = ("fmu",)


def _fmu_controller(ck: _Checker, co: Mapping[str, Any], base_dir: Path) -> ControllerSettings:
    """``method = "fmu"``: ``fmu`` (path, required) and ``mapping`` (path or inline table), paths made absolute."""
    ck.table(("controller",), co, keys_of("controller"))
    if "fmu" not in co:
        ck.fail(("controller", "fmu"), 'missing; expected the path of a controller FMU (method = "fmu")')
    options: dict[str, Any] = {"fmu": _resolve_path(ck.string(("controller", "fmu"), co["fmu"]), base_dir)}
    if "mapping" in co:
        mapping = co["mapping"]
        if isinstance(mapping, str):
            options["mapping"] = _resolve_path(mapping, base_dir)
        else:
            options["mapping"] = ck.table(("controller", "mapping"), mapping, keys_of("controller.mapping"))
    return ControllerSettings(method="fmu", options=FrozenMap(options))


def _controller(ck: _Checker, top: Mapping[str, Any], base_dir: Path) -> ControllerSettings:
    if "controller" not in top:
        ck.fail(("controller",), 'missing; expected a table with at least method = "..."')
    co = ck.table(("controller",), top["controller"])
    if "method" not in co:
        ck.fail(("controller", "method"), 'missing; expected a string such as "proposed" or "lqr"')
    method = ck.string(("controller", "method"), co["method"])
    if method in MASTER_CONTROLLER_METHODS:
        return _fmu_controller(ck, co, base_dir)
    if method not in METHODS:
        known = (*METHODS, *MASTER_CONTROLLER_METHODS)
        ck.fail(
            ("controller", "method"),
            "expected one of " + ", ".join(_fmt(m) for m in known) + closest(method, known),
            value=method,
        )
    options = {k: v for k, v in co.items() if k != "method"}
    table = options.get("u")  # the open-loop input's CSV table is relative to the scenario file
    if isinstance(table, Mapping) and isinstance(table.get("terms"), list) and len(table["terms"]) > MAX_SINUSOID_TERMS:
        ck.fail(
            ("controller", "u", "terms"),
            f"{len(table['terms']):,} terms; a sum of sinusoids has at most {MAX_SINUSOID_TERMS} "
            "(the open-loop input evaluates every term at every step)",
        )
    if method == "open-loop" and isinstance(table, Mapping) and isinstance(table.get("csv"), str):
        options["u"] = {**table, "csv": _resolve_path(table["csv"], base_dir)}
    try:
        resolve_options(method, options)  # the option specs of controller.factory: the one check
    except ControllerOptionError as exc:
        path = ("controller", exc.key)
        if exc.expected is None:
            hint = ""
            if ck.is_overridden(("controller", "method")) and not ck.is_overridden(path):
                hint = (
                    f" (to switch the method, drop the old one's options: --unset controller.{exc.key}, "
                    f"or replace the table: --set 'controller={{method = {_fmt(method)}}}')"
                )
            ck.fail(
                path,
                f"unknown option of method {_fmt(method)}; expected one of: "
                + ", ".join(exc.valid_keys)
                + closest(exc.key, exc.valid_keys)
                + hint,
                value=exc.value,
            )
        ck.fail(path, f"expected {exc.expected} (option of method {_fmt(method)})", value=exc.value)
    except ControllerConfigError as exc:  # the open-loop input's parser: its message names the sub-key or CSV row
        ck.fail(("controller", "u") if method == "open-loop" else ("controller",), str(exc))
    return ControllerSettings(method=method, options=FrozenMap(options))


def _check_blocks_fit(
    ck: _Checker, simulation: SimulationSettings, reference: ReferenceSettings, fault: FaultSettings
) -> None:
    """The run's memory with its signal blocks (the reference model's and the sinusoid sums'
    arrays at every row, :func:`cosim.loop.sizing.block_bytes_per_row`), not only the rows."""
    n_terms, n_fault = len(reference.terms), len(fault.sinusoids)
    keys = ["[reference].terms"] + (["[actuator_fault].sinusoids"] if n_fault else [])
    overridden = ck.is_overridden(("reference",)) or ck.is_overridden(("actuator_fault",))
    check_steps_fit(
        simulation.n_steps,
        error=ScenarioError,
        block_bytes=block_bytes_per_row(reference_terms=n_terms, fault_terms=n_fault),
        what=(f"{ck.source}: " if ck.source else "")
        + f"[simulation] {simulation.n_steps:,} steps with {' and '.join(keys)} ({n_terms} + {n_fault} terms)"
        + (" (from --set)" if overridden else ""),
    )


def _validate(data: Mapping[str, Any], ck: _Checker, base_dir: Path, default_name: str) -> Scenario:
    top = ck.table((), data, keys_of(""))

    sc = ck.table(("scenario",), top.get("scenario", {}), keys_of("scenario"))
    description = sc.get("description", "")
    if not isinstance(description, str):
        ck.fail(("scenario", "description"), f"expected a string, got {_type_name(description)}", value=description)
    info = ScenarioInfo(
        name=ck.string(("scenario", "name"), sc.get("name", default_name)),
        description=description,
        file=sc.get("file") if isinstance(sc.get("file"), str) else None,
        # provenance of a Scenario.to_dict(), not read from files
        overrides=tuple(str(t) for t in sc.get("overrides", ())),
        unset=tuple(str(t) for t in sc.get("unset", ())),
    )
    simulation = _simulation(ck, top)
    plant = _plant(ck, top, base_dir)
    design, _ = _design(ck, top)

    ref = ck.table(("reference",), top.get("reference", {}), keys_of("reference"))
    reference = ReferenceSettings(
        offset=ck.number(("reference", "offset"), ref.get("offset", ReferenceSettings.offset)),
        terms=_sinusoids(ck, ("reference", "terms"), ref["terms"]) if "terms" in ref else ReferenceSettings.terms,
    )
    disturbance = _disturbance(ck, top, design)

    fault_defaults = FaultSettings()
    af = ck.table(("actuator_fault",), top.get("actuator_fault", {}), keys_of("actuator_fault"))
    fault = FaultSettings(
        effectiveness=ck.number(
            ("actuator_fault", "effectiveness"), af.get("effectiveness", fault_defaults.effectiveness)
        ),
        bias=ck.number(("actuator_fault", "bias"), af.get("bias", fault_defaults.bias)),
        error_gains=tuple(
            ck.vector(("actuator_fault", "error_gains"), af.get("error_gains", fault_defaults.error_gains), 4)
        ),
        sinusoids=_sinusoids(ck, ("actuator_fault", "sinusoids"), af.get("sinusoids", fault_defaults.sinusoids)),
    )
    controller = _controller(ck, top, base_dir)
    _check_blocks_fit(ck, simulation, reference, fault)

    metric_defaults = MetricOptions()
    me = ck.table(("metrics",), top.get("metrics", {}), keys_of("metrics"))
    floor_u_max = me.get("floor_u_max")  # None (TOML has no null): the hardware's bound
    metrics = MetricOptions(
        tolerance_e_d=ck.number(
            ("metrics", "tolerance_e_d"), me.get("tolerance_e_d", metric_defaults.tolerance_e_d), gt=0
        ),
        tolerance_e_theta=ck.number(
            ("metrics", "tolerance_e_theta"), me.get("tolerance_e_theta", metric_defaults.tolerance_e_theta), gt=0
        ),
        steady_start=ck.number(("metrics", "steady_start"), me.get("steady_start", metric_defaults.steady_start)),
        floor_u_max=None if floor_u_max is None else ck.number(("metrics", "floor_u_max"), floor_u_max, gt=0),
        floor_step=ck.number(("metrics", "floor_step"), me.get("floor_step", metric_defaults.floor_step), gt=0),
        floor_hold=ck.number(("metrics", "floor_hold"), me.get("floor_hold", metric_defaults.floor_hold), gt=0),
    )
    hardware = validate_hardware(ck, top)
    ou = ck.table(("output",), top.get("output", {}), keys_of("output"))
    formats = ou.get("formats", list(OutputSettings.formats))
    if (
        not isinstance(formats, list)
        or not formats
        or not all(isinstance(f, str) for f in formats)
        or len(set(formats)) != len(formats)
    ):
        ck.fail(
            ("output", "formats"), 'expected a non-empty array of distinct formats, e.g. ["png", "svg"]', value=formats
        )
    output = OutputSettings(
        figures=ck.boolean(("output", "figures"), ou.get("figures", OutputSettings.figures)),
        formats=tuple(
            ck.string(("output", "formats", i), f, choices=("png", "pdf", "svg")) for i, f in enumerate(formats)
        ),
        dpi=ck.number(("output", "dpi"), ou.get("dpi", OutputSettings.dpi), gt=0),
        width=ck.number(("output", "width"), ou.get("width", OutputSettings.width), gt=0),
        report=ck.boolean(("output", "report"), ou.get("report", OutputSettings.report)),
        format=ck.string(("output", "format"), ou.get("format", OutputSettings.format), choices=TIMESERIES_FORMATS),
        interval=int(
            ck.number(("output", "interval"), ou.get("interval", OutputSettings.interval), integer=True, ge=1)
        ),
        variables=_output_variables(ck, ou.get("variables")),
    )
    return Scenario(
        info=info,
        simulation=simulation,
        plant=plant,
        design=design,
        reference=reference,
        disturbance=disturbance,
        actuator_fault=fault,
        controller=controller,
        metrics=metrics,
        hardware=hardware,
        output=output,
        requirements=validate_requirements(ck, top, simulation, hardware),
    )


def _output_variables(ck: _Checker, value: Any) -> tuple[str, ...] | None:
    """``[output].variables``: distinct column names (checked against the run's columns when it
    starts: they depend on the controller and the hardware); None (absent) for every column."""
    if value is None:
        return None
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        ck.fail(("output", "variables"), 'expected a non-empty array of column names, e.g. ["theta", "u"]', value=value)
    if len(set(value)) != len(value):
        ck.fail(("output", "variables"), "expected distinct column names (one is given twice)", value=value)
    return tuple(value)


def n_steps(scenario: Scenario) -> int:
    """Number of communication steps of a resolved scenario."""
    return scenario.simulation.n_steps


def validate_scenario(
    data: Mapping[str, Any] | Scenario,
    *,
    source: str | os.PathLike | None = None,
    base_dir: str | os.PathLike | None = None,
    overridden: Iterable[tuple[str, ...]] = (),
) -> Scenario:
    """Validate a scenario's tables (raw TOML data, or a :meth:`Scenario.to_dict`) into a :class:`Scenario`.

    A :class:`Scenario` is returned as it is (it was validated when it was built).

    Parameters
    ----------
    data : mapping or Scenario
        The scenario's tables.
    source : path-like, optional
        The file it came from, used in messages and recorded as ``[scenario].file``.
    base_dir : path-like, optional
        Folder relative paths are taken from; the source's folder, else the current one.
    overridden : iterable of key paths
        Paths set by ``--set``, marked as such in messages.

    Raises
    ------
    cosim.errors.ScenarioError
        Naming the file, the key path, the value and what was expected.
    """
    if isinstance(data, Scenario):
        return data
    source_text = os.fspath(source) if source is not None else None
    overridden = tuple(overridden)
    check_structure(data, source=source_text, overridden=overridden)
    if base_dir is None:
        base_dir = Path(source_text).resolve().parent if source_text else Path.cwd()
    ck = _Checker(source_text, overridden)
    default_name = Path(source_text).stem if source_text else "scenario"
    scenario = _validate(data, ck, Path(base_dir), default_name)
    if source_text:
        scenario = replace(scenario, info=replace(scenario.info, file=str(Path(source_text).resolve())))
    return scenario


def read_scenario_tables(path: str | os.PathLike) -> dict[str, Any]:
    """The raw tables of a scenario TOML file, with file errors as :class:`ScenarioError`.

    A file larger than :data:`cosim.scenario.limits.MAX_SCENARIO_BYTES`, nested deeper
    than :data:`~cosim.scenario.limits.MAX_NESTING` or with an array longer than
    :data:`~cosim.scenario.limits.MAX_ARRAY_LENGTH` is refused, naming the line or key.
    """
    text_path = os.fspath(path)
    try:
        with open(text_path, "rb") as handle:
            raw = handle.read(MAX_SCENARIO_BYTES + 1)
            if len(raw) > MAX_SCENARIO_BYTES:  # read on a little, to name where the bytes go
                raw += handle.read(64 * MAX_SCENARIO_BYTES)
    except FileNotFoundError:
        raise ScenarioError(f"{text_path}: no such scenario file{did_you_mean(text_path)}") from None
    except IsADirectoryError:
        raise ScenarioError(f"{text_path}: is a folder, expected a scenario TOML file") from None
    except OSError as exc:
        raise ScenarioError(f"{text_path}: cannot be read: {exc.strerror or exc}") from None
    if len(raw) > MAX_SCENARIO_BYTES:
        line, key, size = largest_line(raw.decode("utf-8", "replace"))
        at = f"; line {line} ({key}) alone has {size:,} characters" if key else ""
        raise ScenarioError(
            f"{text_path}: more than {MAX_SCENARIO_BYTES:,} bytes{at}; a scenario file holds at most "
            f"{MAX_SCENARIO_BYTES:,} (keep large tables, such as an open-loop input, in a CSV file it names)"
        )
    try:
        text = raw.decode("utf-8")
        tables = tomllib.loads(text)
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{text_path}: not valid TOML: not UTF-8 text ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{text_path}: not valid TOML: {exc}") from None
    except RecursionError:
        where = deepest_line(text)
        at = f" (line {where[0]}, key {where[1]!r})" if where is not None and where[1] else ""
        raise ScenarioError(
            f"{text_path}: arrays or inline tables nested more than {MAX_NESTING} levels deep{at}; "
            f"a scenario nests at most {MAX_NESTING}"
        ) from None
    except ValueError as exc:  # an integer of more digits than Python converts (sys.get_int_max_str_digits)
        raise ScenarioError(f"{text_path}: not valid TOML: {exc}") from None
    check_structure(tables, source=text_path)
    return tables


def _options_of_the_old_method(
    raw: Mapping[str, Any], overrides: Mapping[str, Any], unset: tuple[str, ...]
) -> tuple[str, ...]:
    """The ``controller.KEY`` paths to unset when a mapping of overrides switches the
    method: the file's options that the new method does not take, unless the mapping
    sets them or they are unset already (an unknown method is left to the checks)."""
    method = overrides.get("controller.method")
    table = raw.get("controller")
    if not isinstance(method, str) or method not in METHODS or not isinstance(table, Mapping):
        return ()
    if table.get("method") == method or "controller" in unset:
        return ()
    takes = set(method_options(method))
    return tuple(
        f"controller.{key}"
        for key in table
        if key != "method"
        and key not in takes
        and f"controller.{key}" not in overrides
        and f"controller.{key}" not in unset
    )


def load_scenario(
    path: str | os.PathLike,
    overrides: Mapping[str, Any] | Iterable[str] = (),
    *,
    unset: Iterable[str] = (),
) -> Scenario:
    """Read a scenario, apply ``unset`` then ``overrides``, validate; return the :class:`Scenario`.

    Parameters
    ----------
    path : path-like
        A scenario TOML file, or the name of a shipped scenario (``"paper-s1"``, as
        ``cosim scenarios`` lists them) when no file of that name exists; a misspelt
        name is refused with the closest names ("did you mean ...?").
    overrides : mapping or iterable of str
        Either a mapping of dotted key paths to Python values,
        ``{"simulation.stop": 10.0, "controller.method": "lqr"}`` (a dict value
        replaces a whole table, as a TOML inline table does), or ``key.path=value``
        texts with TOML values, as ``--set`` takes them. Both are recorded as
        ``--set`` texts in :attr:`ScenarioInfo.overrides` (and metadata.json). A
        mapping that sets ``controller.method`` to another method drops the file's
        ``[controller]`` options that method does not take (and the mapping does not
        set): they are recorded as ``unset``, so the recorded overrides still
        reproduce the scenario on the command line.
    unset : iterable of str
        ``key.path`` texts (``--unset``), applied first.

    Raises
    ------
    cosim.errors.ScenarioError
        No such file or shipped scenario, a value of a type TOML has no form for,
        or any key or value the scenario's specification refuses (naming the file,
        the key path, the value and what was expected).
    """
    text_path = os.fspath(resolve_scenario_argument(path))
    raw = read_scenario_tables(text_path)
    texts, unset = override_texts(overrides, source=text_path), tuple(unset)
    if isinstance(overrides, Mapping):
        unset += _options_of_the_old_method(raw, overrides, unset)
    data, paths = apply_overrides(raw, texts, unset=unset, source=text_path)
    scenario = validate_scenario(data, source=text_path, overridden=paths)
    if not (texts or unset):
        return scenario
    return replace(scenario, info=replace(scenario.info, overrides=texts, unset=unset))
