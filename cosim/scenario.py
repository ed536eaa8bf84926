"""Scenario files (TOML): everything a run needs, validated on load into a plain dict.

A scenario is validated key by key: unknown keys are rejected and every value is
checked for type and range, with messages naming the file, the key path and what
was expected, e.g.::

    scenarios/x.toml: [simulation].step = -0.001: expected a number > 0

The result of :func:`load_scenario` / :func:`validate_scenario` is the *resolved*
scenario: a plain, JSON-serialisable dict with every default filled in and every
path made absolute. It is what :func:`cosim.run.run_scenario` takes and what
metadata.json records; validating a resolved scenario again gives it back unchanged.

Sections and keys (defaults in brackets)
----------------------------------------
``[scenario]``
    ``name`` [file stem], ``description`` [""]; ``file`` is filled in on load.
``[simulation]``
    ``start`` (s) [0.0], ``stop`` (s, > start, required), ``step`` (s, > 0, required);
    ``stop - start`` must be a whole number of steps (to 1e-9 relative).
``[plant]``
    ``fmu``: path of the plant FMU, relative to the scenario file; absent = our own
    CartPendulum FMU, built on demand (:func:`cosim.fmu_build.default_fmu_path`).
    ``fmi`` (2 | 3) [2]: the FMI version of our FMU when ``fmu`` is absent.
    ``interface`` ("auto" | "cs" | "me") ["auto"].
    ``mapping``: an inline table ``{inputs, outputs, parameters}`` or the path of a
    mapping TOML (relative to the scenario file) for :class:`cosim.fmu_plant.PlantMapping`;
    absent = the default mapping of our FMU.
    ``[plant.parameters]``: FMU variable name -> value (FMU units), set before
    initialisation.
    ``[plant.initial_state]``: ``d``, ``theta``, ``d_dot``, ``theta_dot`` (SI), each
    optional; each is set on the FMU parameter named in
    ``[plant.initial_state_parameters]`` [``d0``, ``theta0``, ``d_dot0``,
    ``theta_dot0``: our FMU's], whose value is a variable name or a table
    ``{variable, scale, offset}`` with SI = scale * fmu + offset.
``[design]``
    ``source`` ("parameters" | "matrices" | "linearize") ["parameters"].
    ``[design.parameters]`` Mc, Mp, lg, Ir, eta_c, eta_p, g [plant.md's defaults].
    ``A`` (4x4), ``B`` (4 or 4x1): required for "matrices".
    ``operating_point`` (4) [zeros], ``input_point`` (N) [0.0]: for "linearize".
``[reference]``
    ``offset`` [0.0] and ``terms``: array of tables ``{amplitude, angular_frequency,
    phase = 0, function = "sin" | "cos"}`` [the paper's 0.5 sin(2t) + 0.12 cos(1.5t)].
``[disturbance]``
    ``type`` ("none" | "paper" | "paper-random") ["none"], ``amplitudes`` [0.45, 0.15],
    ``coefficients`` [0.6, 0.8], ``random_gain`` [0.8], ``seed`` (int >= 0) [0],
    ``mass_matrix`` (2x2) [M0 from [design.parameters]; required when the design
    source is not "parameters" and no [design.parameters] table is given].
``[actuator_fault]``
    ``effectiveness`` [1.0], ``bias`` (N) [0.0], ``error_gains`` (4) [zeros],
    ``sinusoids``: array of tables like the reference terms [none].
``[controller]``
    ``method`` (string, required) and the method's options, passed unchanged to
    :func:`controller.make_controller`, which validates them.
``[metrics]``
    ``tolerance_e_d`` (m) [0.02], ``tolerance_e_theta`` (rad) [0.02], ``steady_start`` (s) [20.0].
``[output]``
    ``figures`` (bool) [true]; ``formats`` (array of "png" | "pdf" | "svg") [["png"]];
    ``dpi`` (> 0) [110]; ``width`` (figure width, inches, > 0) [8.0]; ``report``
    (bool: write report.html) [true].

Overrides: ``--set key.path=value`` with a dotted key path and a TOML value (a bare
word that is not valid TOML is taken as a string: ``--set controller.method=lqr``),
applied before validation and validated the same way. Array elements cannot be
addressed one by one: set the whole array, e.g.
``--set 'reference.terms=[{amplitude = 0.3, angular_frequency = 1.0}]'``. Relative
paths set this way are taken relative to the scenario file, like those in it.
"""

from __future__ import annotations

import copy
import math
import os
import tomllib
from pathlib import Path
from typing import Any, Iterable, Mapping

from controller.design import PLANT_PARAMETERS, nominal_mass_matrix
from cosim.errors import ScenarioError
from cosim.plant import MASTER_OUTPUTS

#: Physical parameters of plant.md with their defaults.
DEFAULT_PHYSICAL_PARAMETERS: dict[str, float] = PLANT_PARAMETERS
_NONNEGATIVE_PARAMETERS = ("eta_c", "eta_p")
#: The plant's state outputs, which ``[plant.initial_state]`` sets.
STATE_NAMES: tuple[str, ...] = MASTER_OUTPUTS
DEFAULT_INITIAL_STATE_PARAMETERS = {"d": "d0", "theta": "theta0", "d_dot": "d_dot0", "theta_dot": "theta_dot0"}


def _fmt(value: Any) -> str:
    """A value as it would appear in TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, float):
        return {math.inf: "inf", -math.inf: "-inf"}.get(value, "nan" if math.isnan(value) else repr(value))
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {_fmt(v)}" for k, v in value.items()) + "}"
    return repr(value)


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return type(value).__name__


class _Checker:
    """Builds error messages that name the file, the key path and the expectation."""

    def __init__(self, source: str | None, overridden: Iterable[tuple[str, ...]]) -> None:
        self.source = source
        self.overridden = {tuple(p) for p in overridden}

    def path_text(self, path: tuple) -> str:
        if not path:
            return "(top level)"
        section = [str(p) for p in path[:1]]
        rest = path[1:]
        # Consecutive table names form the [section.sub] header; the rest is .key / [i].
        while rest and isinstance(rest[0], str) and len(rest) > 1 and not isinstance(rest[1], int):
            section.append(rest[0])
            rest = rest[1:]
        text = "[" + ".".join(section) + "]"
        for part in rest:
            text += f"[{part}]" if isinstance(part, int) else f".{part}"
        return text

    def fail(self, path: tuple, message: str, *, value: Any = ...) -> None:
        prefix = f"{self.source}: " if self.source else ""
        where = self.path_text(path)
        if value is not ...:
            where += f" = {_fmt(value)}"
        str_path = tuple(p for p in path if isinstance(p, str))
        if any(str_path[: len(o)] == o for o in self.overridden if o):
            where += " (from --set)"
        raise ScenarioError(f"{prefix}{where}: {message}")

    # -- primitives
    def table(self, path: tuple, value: Any, allowed: Iterable[str] | None = None) -> dict:
        if not isinstance(value, Mapping):
            self.fail(path, f"expected a table, got {_type_name(value)}", value=value)
        if allowed is not None:
            allowed = tuple(allowed)
            for key in value:
                if key not in allowed:
                    self.fail(
                        path + (key,),
                        "unknown key; expected one of: " + ", ".join(allowed),
                    )
        return dict(value)

    def number(
        self,
        path: tuple,
        value: Any,
        *,
        gt: float | None = None,
        ge: float | None = None,
        integer: bool = False,
        choices: tuple | None = None,
    ) -> float | int:
        noun = "integer" if integer else "number"
        if choices is not None:
            bound = f" in {{{', '.join(str(c) for c in choices)}}}"
        elif gt is not None:
            bound = f" > {gt:g}"
        elif ge is not None:
            bound = f" >= {ge:g}"
        else:
            bound = ""
        # "a number > 0" for a wrong value, "a finite number > 0" for nan or inf;
        # without a bound, finiteness is the whole requirement: "a finite number".
        finite = f"a finite {noun}{bound}"
        expected = f"{'an' if integer else 'a'} {noun}{bound}" if bound else finite
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, f"expected {expected}, got {_type_name(value)}", value=value)
        if integer and not isinstance(value, int):
            self.fail(path, f"expected {expected}", value=value)
        if not math.isfinite(value):
            self.fail(path, f"expected {finite}", value=value)
        if (gt is not None and not value > gt) or (ge is not None and not value >= ge):
            self.fail(path, f"expected {expected}", value=value)
        if choices is not None and value not in choices:
            self.fail(path, f"expected {expected}", value=value)
        return int(value) if integer else float(value)

    def string(self, path: tuple, value: Any, *, choices: tuple[str, ...] | None = None) -> str:
        if not isinstance(value, str):
            expected = "one of " + ", ".join(_fmt(c) for c in choices) if choices else "a string"
            self.fail(path, f"expected {expected}, got {_type_name(value)}", value=value)
        if choices is not None and value not in choices:
            self.fail(path, "expected one of " + ", ".join(_fmt(c) for c in choices), value=value)
        if choices is None and not value:
            self.fail(path, "expected a non-empty string", value=value)
        return value

    def boolean(self, path: tuple, value: Any) -> bool:
        if not isinstance(value, bool):
            self.fail(path, f"expected a boolean (true or false), got {_type_name(value)}", value=value)
        return value

    def vector(self, path: tuple, value: Any, length: int) -> list[float]:
        if not isinstance(value, (list, tuple)) or len(value) != length:
            self.fail(path, f"expected an array of {length} numbers", value=value)
        return [self.number(path + (i,), v) for i, v in enumerate(value)]

    def matrix(self, path: tuple, value: Any, rows: int, cols: int) -> list[list[float]]:
        if not isinstance(value, (list, tuple)) or len(value) != rows:
            self.fail(path, f"expected a {rows}x{cols} array of arrays of numbers", value=value)
        out = []
        for i, row in enumerate(value):
            if not isinstance(row, (list, tuple)) or len(row) != cols:
                self.fail(path + (i,), f"expected an array of {cols} numbers (row {i} of a {rows}x{cols} matrix)", value=row)
            out.append([self.number(path + (i, j), v) for j, v in enumerate(row)])
        return out


def _resolve_path(text: str, base_dir: Path) -> str:
    path = Path(os.path.expanduser(text))
    if not path.is_absolute():
        path = base_dir / path
    return str(path.resolve())


def _sinusoid_list(ck: _Checker, path: tuple, value: Any) -> list[dict]:
    if not isinstance(value, list):
        ck.fail(path, f"expected an array of tables {{amplitude, angular_frequency, phase, function}}, got {_type_name(value)}", value=value)
    out = []
    for i, item in enumerate(value):
        p = path + (i,)
        item = ck.table(p, item, ("amplitude", "angular_frequency", "phase", "function"))
        for key in ("amplitude", "angular_frequency"):
            if key not in item:
                ck.fail(p + (key,), "missing; expected a number")
        out.append(
            {
                "amplitude": ck.number(p + ("amplitude",), item["amplitude"]),
                "angular_frequency": ck.number(p + ("angular_frequency",), item["angular_frequency"], ge=0),
                "phase": ck.number(p + ("phase",), item.get("phase", 0.0)),
                "function": ck.string(p + ("function",), item.get("function", "sin"), choices=("sin", "cos")),
            }
        )
    return out


def _validate(data: Mapping[str, Any], ck: _Checker, base_dir: Path, default_name: str) -> dict:
    sections = (
        "scenario", "simulation", "plant", "design", "reference",
        "disturbance", "actuator_fault", "controller", "metrics", "output",
    )  # fmt: skip
    top = ck.table((), data, sections)
    out: dict[str, Any] = {}

    # [scenario]
    sc = ck.table(("scenario",), top.get("scenario", {}), ("name", "description", "file"))
    description = sc.get("description", "")
    if not isinstance(description, str):
        ck.fail(("scenario", "description"), f"expected a string, got {_type_name(description)}", value=description)
    out["scenario"] = {
        "name": ck.string(("scenario", "name"), sc.get("name", default_name)),
        "description": description,
        "file": sc.get("file") if isinstance(sc.get("file"), str) else None,
    }

    # [simulation]
    sim = ck.table(("simulation",), top.get("simulation", {}), ("start", "stop", "step"))
    for key in ("stop", "step"):
        if key not in sim:
            ck.fail(("simulation", key), "missing; expected a number" + (" > 0" if key == "step" else " > start"))
    start = ck.number(("simulation", "start"), sim.get("start", 0.0))
    stop = ck.number(("simulation", "stop"), sim["stop"])
    step = ck.number(("simulation", "step"), sim["step"], gt=0)
    if not stop > start:
        ck.fail(("simulation", "stop"), f"expected a number > [simulation].start = {_fmt(start)}", value=stop)
    steps_float = (stop - start) / step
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
    out["simulation"] = {"start": start, "stop": stop, "step": step}

    # [plant]
    pl = ck.table(
        ("plant",),
        top.get("plant", {}),
        ("fmu", "fmi", "interface", "mapping", "parameters", "initial_state", "initial_state_parameters"),
    )
    plant: dict[str, Any] = {}
    if pl.get("fmu") is not None:
        plant["fmu"] = _resolve_path(ck.string(("plant", "fmu"), pl["fmu"]), base_dir)
    else:
        plant["fmu"] = None
    plant["fmi"] = ck.number(("plant", "fmi"), pl.get("fmi", 2), integer=True, choices=(2, 3))
    plant["interface"] = ck.string(("plant", "interface"), pl.get("interface", "auto"), choices=("auto", "cs", "me"))
    mapping = pl.get("mapping")
    if mapping is None:
        plant["mapping"] = None
    elif isinstance(mapping, str):
        plant["mapping"] = _resolve_path(ck.string(("plant", "mapping"), mapping), base_dir)
    elif isinstance(mapping, Mapping):
        plant["mapping"] = copy.deepcopy(
            ck.table(("plant", "mapping"), mapping, ("inputs", "outputs", "parameters"))
        )
    else:
        ck.fail(("plant", "mapping"), f"expected a path (string) or an inline table, got {_type_name(mapping)}", value=mapping)
    params = ck.table(("plant", "parameters"), pl.get("parameters", {}))
    plant_params = {}
    for name, value in params.items():
        p = ("plant", "parameters", name)
        if isinstance(value, (bool, int)):
            plant_params[name] = value
        elif isinstance(value, float):
            plant_params[name] = ck.number(p, value)
        else:
            ck.fail(p, f"expected a number or a boolean, got {_type_name(value)}", value=value)
    plant["parameters"] = plant_params
    init = ck.table(("plant", "initial_state"), pl.get("initial_state", {}), STATE_NAMES)
    plant["initial_state"] = {n: ck.number(("plant", "initial_state", n), init[n]) for n in STATE_NAMES if n in init}
    isp = ck.table(("plant", "initial_state_parameters"), pl.get("initial_state_parameters", {}), STATE_NAMES)
    init_params = {}
    for n in STATE_NAMES:
        entry = isp.get(n, DEFAULT_INITIAL_STATE_PARAMETERS[n])
        p = ("plant", "initial_state_parameters", n)
        if isinstance(entry, str):
            entry = {"variable": entry}
        entry = ck.table(p, entry, ("variable", "scale", "offset"))
        if "variable" not in entry:
            ck.fail(p + ("variable",), "missing; expected the FMU parameter name (a string)")
        scale = ck.number(p + ("scale",), entry.get("scale", 1.0))
        if scale == 0:
            ck.fail(p + ("scale",), "expected a non-zero number", value=scale)
        init_params[n] = {
            "variable": ck.string(p + ("variable",), entry["variable"]),
            "scale": scale,
            "offset": ck.number(p + ("offset",), entry.get("offset", 0.0)),
        }
    plant["initial_state_parameters"] = init_params
    out["plant"] = plant

    # [design]
    de = ck.table(("design",), top.get("design", {}), ("source", "parameters", "A", "B", "operating_point", "input_point"))
    design: dict[str, Any] = {
        "source": ck.string(("design", "source"), de.get("source", "parameters"), choices=("parameters", "matrices", "linearize"))
    }
    explicit_parameters = de.get("parameters") is not None
    dp = ck.table(("design", "parameters"), de.get("parameters") or {}, tuple(DEFAULT_PHYSICAL_PARAMETERS))
    phys = {}
    for name, default in DEFAULT_PHYSICAL_PARAMETERS.items():
        p = ("design", "parameters", name)
        phys[name] = (
            ck.number(p, dp.get(name, default), ge=0)
            if name in _NONNEGATIVE_PARAMETERS
            else ck.number(p, dp.get(name, default), gt=0)
        )
    # Resolved: the physical parameters when they are used (the model, or M0), else None.
    design["parameters"] = phys if (design["source"] == "parameters" or explicit_parameters) else None
    if design["source"] == "matrices":
        for key in ("A", "B"):
            if key not in de:
                ck.fail(("design", key), 'missing; required when [design].source = "matrices"')
        design["A"] = ck.matrix(("design", "A"), de["A"], 4, 4)
        b = de["B"]
        if isinstance(b, list) and b and all(isinstance(row, list) for row in b):
            b = [row[0] if len(row) == 1 else row for row in b]
        design["B"] = ck.vector(("design", "B"), b, 4)
    else:
        for key in ("A", "B"):
            if key in de:
                ck.fail(("design", key), f'only used with [design].source = "matrices" (source is {_fmt(design["source"])})')
    design["operating_point"] = ck.vector(("design", "operating_point"), de.get("operating_point", [0.0] * 4), 4)
    design["input_point"] = ck.number(("design", "input_point"), de.get("input_point", 0.0))
    out["design"] = design

    # [reference]
    ref = ck.table(("reference",), top.get("reference", {}), ("offset", "terms"))
    default_terms = [
        {"amplitude": 0.5, "angular_frequency": 2.0, "phase": 0.0, "function": "sin"},
        {"amplitude": 0.12, "angular_frequency": 1.5, "phase": 0.0, "function": "cos"},
    ]
    out["reference"] = {
        "offset": ck.number(("reference", "offset"), ref.get("offset", 0.0)),
        "terms": _sinusoid_list(ck, ("reference", "terms"), ref.get("terms", default_terms)),
    }

    # [disturbance]
    di = ck.table(
        ("disturbance",),
        top.get("disturbance", {}),
        ("type", "amplitudes", "coefficients", "random_gain", "seed", "mass_matrix"),
    )
    dist = {
        "type": ck.string(("disturbance", "type"), di.get("type", "none"), choices=("none", "paper", "paper-random")),
        "amplitudes": ck.vector(("disturbance", "amplitudes"), di.get("amplitudes", [0.45, 0.15]), 2),
        "coefficients": ck.vector(("disturbance", "coefficients"), di.get("coefficients", [0.6, 0.8]), 2),
        "random_gain": ck.number(("disturbance", "random_gain"), di.get("random_gain", 0.8)),
        "seed": ck.number(("disturbance", "seed"), di.get("seed", 0), integer=True, ge=0),
    }
    if di.get("mass_matrix") is not None:
        dist["mass_matrix"] = ck.matrix(("disturbance", "mass_matrix"), di["mass_matrix"], 2, 2)
    elif design["parameters"] is not None:
        dist["mass_matrix"] = nominal_mass_matrix(**{k: phys[k] for k in ("Mc", "Mp", "lg", "Ir")}).tolist()
    elif dist["type"] != "none":
        ck.fail(
            ("disturbance", "mass_matrix"),
            f'missing; required (a 2x2 array) when [design].source = {_fmt(design["source"])} '
            "and no [design.parameters] are given to derive M0 from",
        )
    else:
        dist["mass_matrix"] = None
    out["disturbance"] = dist

    # [actuator_fault]
    af = ck.table(("actuator_fault",), top.get("actuator_fault", {}), ("effectiveness", "bias", "error_gains", "sinusoids"))
    out["actuator_fault"] = {
        "effectiveness": ck.number(("actuator_fault", "effectiveness"), af.get("effectiveness", 1.0)),
        "bias": ck.number(("actuator_fault", "bias"), af.get("bias", 0.0)),
        "error_gains": ck.vector(("actuator_fault", "error_gains"), af.get("error_gains", [0.0] * 4), 4),
        "sinusoids": _sinusoid_list(ck, ("actuator_fault", "sinusoids"), af.get("sinusoids", [])),
    }

    # [controller]
    if "controller" not in top:
        ck.fail(("controller",), 'missing; expected a table with at least method = "..."')
    co = ck.table(("controller",), top["controller"])
    if "method" not in co:
        ck.fail(("controller", "method"), 'missing; expected a string such as "proposed" or "lqr"')
    ck.string(("controller", "method"), co["method"])
    out["controller"] = copy.deepcopy(co)

    # [metrics]
    me = ck.table(("metrics",), top.get("metrics", {}), ("tolerance_e_d", "tolerance_e_theta", "steady_start"))
    out["metrics"] = {
        "tolerance_e_d": ck.number(("metrics", "tolerance_e_d"), me.get("tolerance_e_d", 0.02), gt=0),
        "tolerance_e_theta": ck.number(("metrics", "tolerance_e_theta"), me.get("tolerance_e_theta", 0.02), gt=0),
        "steady_start": ck.number(("metrics", "steady_start"), me.get("steady_start", 20.0)),
    }

    # [output]
    ou = ck.table(("output",), top.get("output", {}), ("figures", "formats", "dpi", "width", "report"))
    formats = ou.get("formats", ["png"])
    if (not isinstance(formats, list) or not formats or not all(isinstance(f, str) for f in formats)
            or len(set(formats)) != len(formats)):
        ck.fail(("output", "formats"), 'expected a non-empty array of distinct formats, e.g. ["png", "svg"]', value=formats)
    out["output"] = {
        "figures": ck.boolean(("output", "figures"), ou.get("figures", True)),
        "formats": [ck.string(("output", "formats", i), f, choices=("png", "pdf", "svg")) for i, f in enumerate(formats)],
        "dpi": ck.number(("output", "dpi"), ou.get("dpi", 110), gt=0),
        "width": ck.number(("output", "width"), ou.get("width", 8.0), gt=0),
        "report": ck.boolean(("output", "report"), ou.get("report", True)),
    }
    return out


def n_steps(scenario: Mapping[str, Any]) -> int:
    """Number of communication steps of a resolved scenario."""
    sim = scenario["simulation"]
    return round((sim["stop"] - sim["start"]) / sim["step"])


def parse_override(text: str) -> tuple[tuple[str, ...], Any]:
    """Parse ``key.path=value`` (TOML value; a bare word that is not TOML is a string)."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected key.path=value, e.g. simulation.stop=10")
    key, _, raw = text.partition("=")
    path = tuple(part.strip() for part in key.strip().split("."))
    if not path or any(not part for part in path):
        raise ScenarioError(f"--set {text!r}: the key path {key!r} has an empty part; expected e.g. simulation.stop")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"value = {raw}")["value"]
    except tomllib.TOMLDecodeError:
        if not raw:
            raise ScenarioError(f"--set {text!r}: no value after '='") from None
        value = raw
    return path, value


def apply_overrides(data: Mapping[str, Any], overrides: Iterable[str], *, source: str | None = None) -> tuple[dict, list[tuple[str, ...]]]:
    """Return a copy of ``data`` with the ``key.path=value`` overrides applied, and their paths."""
    data = copy.deepcopy(dict(data))
    paths = []
    for text in overrides:
        path, value = parse_override(text)
        node = data
        for i, part in enumerate(path[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            elif not isinstance(child, dict):
                prefix = f"{source}: " if source else ""
                raise ScenarioError(
                    f"{prefix}--set {text!r}: {'.'.join(path[: i + 1])} is {_fmt(child)}, not a table"
                )
            node = child
        node[path[-1]] = value
        paths.append(path)
    return data, paths


def validate_scenario(
    data: Mapping[str, Any],
    *,
    source: str | os.PathLike | None = None,
    base_dir: str | os.PathLike | None = None,
    overridden: Iterable[tuple[str, ...]] = (),
) -> dict:
    """Validate a scenario (raw TOML data or a resolved scenario) and return it resolved.

    Parameters
    ----------
    data : mapping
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
    source_text = os.fspath(source) if source is not None else None
    if base_dir is None:
        base_dir = Path(source_text).resolve().parent if source_text else Path.cwd()
    ck = _Checker(source_text, overridden)
    default_name = Path(source_text).stem if source_text else "scenario"
    resolved = _validate(data, ck, Path(base_dir), default_name)
    if source_text:
        resolved["scenario"]["file"] = str(Path(source_text).resolve())
    return resolved


def load_scenario(path: str | os.PathLike, overrides: Iterable[str] = ()) -> dict:
    """Read, override and validate a scenario TOML file; return the resolved scenario."""
    text_path = os.fspath(path)
    try:
        with open(text_path, "rb") as handle:
            raw = tomllib.load(handle)
    except FileNotFoundError:
        raise ScenarioError(f"{text_path}: no such scenario file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{text_path}: is a folder, expected a scenario TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{text_path}: not valid TOML: {exc}") from None
    data, paths = apply_overrides(raw, overrides, source=text_path)
    return validate_scenario(data, source=text_path, overridden=paths)
