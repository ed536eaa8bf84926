"""The one specification of a scenario file's tables and keys.

:data:`KEYS` lists every key a scenario file may hold: its table, name, type, default,
unit, allowed values and a one-line description. The loader (:mod:`cosim.scenario.loader`,
:mod:`cosim.scenario.hardware_tables`) takes the allowed keys of each table from here
(:func:`keys_of`), so a key that is not specified here is refused on load, naming it with
the closest specified ones; and the user's scenario reference (``docs/scenario-reference.md``)
is generated from here (:func:`reference_markdown`; a test regenerates it and compares).

Adding a key
------------
1. Add one :class:`Key` line to :data:`KEYS`, in its table's block (the order within a
   table is the order the "expected one of" message lists the keys in)::

       Key("output", "interval", "integer", "1", "", ">= 1", "every n-th communication point is written"),

   A new table is a :class:`Key` of type ``"table"`` in its parent table (``""`` for a
   top-level section) plus the lines of its own keys.
2. Read and check its value in the loader, as the other keys of that table are.
3. Regenerate the reference page:
   ``python tools/scenario_reference.py`` (``tests/scenario/test_scenario_spec.py`` fails
   until it is).

Tables whose keys are not fixed here (:data:`FREE_TABLES`): ``[plant.parameters]`` (the
FMU's own variable names), ``[controller]`` (the method's options, specified by the
controller package: :func:`controller.method_options`) and the ``[sweep.parameters]`` of
a campaign (scenario key paths).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FREE_TABLES", "KEYS", "TABLES", "Key", "keys_of", "reference_markdown"]


@dataclass(frozen=True)
class Key:
    """One key of a scenario table.

    Parameters
    ----------
    table : str
        The dotted table it belongs to (``"plant"``, ``"hardware.actuator"``; ``""`` for a
        top-level section; ``"reference.terms[]"`` for an entry of an array of tables).
    key : str
        Its name.
    type : str
        What TOML value it takes, in a user's words (``"number"``, ``"array of 4 numbers"``).
    default : str
        Its value when absent, as text (``"required"`` when it has none).
    unit : str
        Its unit (SI), ``""`` for none.
    allowed : str
        Its allowed values or range, ``""`` for any value of its type.
    description : str
        One line on what it does.
    """

    table: str
    key: str
    type: str
    default: str
    unit: str = ""
    allowed: str = ""
    description: str = ""


# One line per key; the order within a table is that of the loader's messages.
KEYS: tuple[Key, ...] = (
    # -- top-level sections
    Key("", "scenario", "table", "{}", "", "", "name and description of the scenario"),
    Key("", "simulation", "table", "required", "", "", "time span and communication step"),
    Key("", "plant", "table", "{}", "", "", "the plant FMU, its mapping, parameters and initial state"),
    Key("", "design", "table", "{}", "", "", "the linear model the controller is designed on"),
    Key("", "reference", "table", "{}", "", "", "the reference trajectory z_r(t) of the pendulum angle"),
    Key("", "disturbance", "table", "{}", "", "", "the external disturbance injected into the plant"),
    Key("", "actuator_fault", "table", "{}", "", "", "the actuator fault between controller and plant"),
    Key("", "controller", "table", "required", "", "", "the control method and its options"),
    Key("", "metrics", "table", "{}", "", "", "tolerances and windows of the metrics"),
    Key("", "hardware", "table", "{}", "", "", "actuator limits and delays, sensor noise and quantisation"),
    Key("", "output", "table", "{}", "", "", "what a run writes besides its data"),
    Key("", "requirements", "table", "{}", "", "", "named STL requirements every run judges (rtamt's syntax)"),
    Key("", "sweep", "table", "{}", "", "", "a campaign's samples (read by `cosim sweep`; a run ignores it)"),
    # -- [scenario]
    Key("scenario", "name", "string", "the file's stem", "", "non-empty", "the scenario's name in results"),
    Key("scenario", "description", "string", '""', "", "", "one line shown in reports"),
    Key("scenario", "file", "string", "filled in on load", "", "", "the file it was read from (provenance)"),
    Key("scenario", "overrides", "array of strings", "filled in on load", "", "", "the `--set` texts applied"),
    Key("scenario", "unset", "array of strings", "filled in on load", "", "", "the `--unset` texts applied"),
    # -- [simulation]
    Key("simulation", "start", "number", "0.0", "s", "", "start time"),
    Key("simulation", "stop", "number", "required", "s", "> start", "stop time"),
    Key("simulation", "step", "number", "required", "s", "> 0; (stop - start) / step whole", "communication step h"),
    Key("simulation", "coupling", "string", '"gauss-seidel"', "", '"gauss-seidel", "jacobi"', "exchange order"),
    # -- [plant]
    Key("plant", "fmu", "string (path)", "our CartPendulum FMU", "", "", "plant FMU, relative to the scenario file"),
    Key("plant", "fmi", "integer", "2", "", "2, 3", "FMI version of our FMU when `fmu` is absent"),
    Key("plant", "interface", "string", '"auto"', "", '"auto", "cs", "me"', "Co-Simulation or Model Exchange"),
    Key("plant", "mapping", "string (path) or table", "our FMU's mapping", "", "", "FMU variables <-> SI signals"),
    Key("plant", "mapping_file", "string", "none", "", "", "where an inline mapping was read from (not read)"),
    Key("plant", "parameters", "table", "{}", "FMU units", "FMU variable = number or boolean", "set before init"),
    Key("plant", "initial_state", "table", "{}", "", "", "initial state of the plant (SI)"),
    Key("plant", "plausibility", "string", '"refuse"', "", '"refuse", "warn", "off"', "a mapping that disagrees"),
    # -- [plant.initial_state]
    Key("plant.initial_state", "d", "number", "the FMU's start value", "m", "", "cart position"),
    Key("plant.initial_state", "theta", "number", "the FMU's start value", "rad", "", "pendulum angle"),
    Key("plant.initial_state", "d_dot", "number", "the FMU's start value", "m/s", "", "cart velocity"),
    Key("plant.initial_state", "theta_dot", "number", "the FMU's start value", "rad/s", "", "pendulum angular rate"),
    # -- [design]
    Key("design", "source", "string", '"parameters"', "", '"parameters", "matrices", "linearize"', "design model"),
    Key("design", "parameters", "table", "the plant's nominal values", "", "", "physical parameters of the model"),
    Key("design", "A", "4x4 array of numbers", "required for matrices", "", "", "state matrix of e' = A e + B u"),
    Key("design", "B", "array of 4 numbers (or 4x1)", "required for matrices", "", "", "input matrix"),
    Key("design", "operating_point", "array of 4 numbers", "[0, 0, 0, 0]", "SI", "", "state linearised at"),
    Key("design", "input_point", "number", "0.0", "N", "", "input linearised at"),
    # -- [design.parameters]
    Key("design.parameters", "Mc", "number", "18.04", "kg", "> 0", "cart mass"),
    Key("design.parameters", "Mp", "number", "4.06", "kg", "> 0", "pendulum mass"),
    Key("design.parameters", "lg", "number", "0.2", "m", "> 0", "pivot to pendulum centre of mass"),
    Key("design.parameters", "Ir", "number", "0.14", "kg m^2", "> 0", "pendulum inertia about its centre of mass"),
    Key("design.parameters", "eta_c", "number", "44.84", "N s/m", ">= 0", "cart viscous friction"),
    Key("design.parameters", "eta_p", "number", "0.0015", "N m s/rad", ">= 0", "pivot viscous friction"),
    Key("design.parameters", "g", "number", "9.81", "m/s^2", "> 0", "gravity"),
    # -- [reference]
    Key("reference", "offset", "number", "0.0", "rad", "", "constant part of z_r(t)"),
    Key("reference", "terms", "array of tables", "0.5 sin(2t) + 0.12 cos(1.5t)", "", "", "sinusoids of z_r(t)"),
    # -- an entry of [reference].terms or [actuator_fault].sinusoids
    Key("reference.terms[]", "amplitude", "number", "required", "rad (N for a fault)", "", "amplitude"),
    Key("reference.terms[]", "angular_frequency", "number", "required", "rad/s", ">= 0", "angular frequency"),
    Key("reference.terms[]", "phase", "number", "0.0", "rad", "", "phase"),
    Key("reference.terms[]", "function", "string", '"sin"', "", '"sin", "cos"', "the function of the term"),
    # -- [disturbance]
    Key("disturbance", "type", "string", '"none"', "", '"none", "paper", "paper-random"', "the disturbance's form"),
    Key("disturbance", "amplitudes", "array of 2 numbers", "[0.45, 0.15]", "", "", "amplitudes of delta_D"),
    Key("disturbance", "coefficients", "array of 2 numbers", "[0.6, 0.8]", "", "", "coefficients of delta_D"),
    Key("disturbance", "random_gain", "number", "0.8", "", "", "gain of rand in paper-random"),
    Key("disturbance", "seed", "integer", "0", "", ">= 0", "seed of paper-random's random stream"),
    Key("disturbance", "mass_matrix", "2x2 array of numbers", "M0 of [design.parameters]", "", "", "M0 of delta_D"),
    Key(
        "disturbance",
        "friction",
        "number",
        "0.0",
        "N",
        ">= 0",
        "unmodelled Coulomb friction on the cart, added to F_dist",
    ),
    Key("disturbance", "friction_velocity", "number", "1e-3", "m/s", "> 0", "velocity scale of the friction's tanh"),
    # -- [actuator_fault]
    Key("actuator_fault", "effectiveness", "number", "1.0", "", "", "rho: u_tilde = rho u + xi_a"),
    Key("actuator_fault", "bias", "number", "0.0", "N", "", "constant part of the bias xi_a"),
    Key("actuator_fault", "error_gains", "array of 4 numbers", "[0, 0, 0, 0]", "SI", "", "bias part k . e"),
    Key("actuator_fault", "sinusoids", "array of tables", "[]", "N", "entries as [reference].terms", "bias part"),
    # -- [controller] (the method's options are the controller package's: see FREE_TABLES)
    Key("controller", "method", "string", "required", "", 'a method name, or "fmu"', "the control method"),
    Key("controller", "fmu", "string (path)", "required for fmu", "", "", 'controller FMU (method = "fmu")'),
    Key("controller", "mapping", "string (path) or table", "the FMU's own names", "", "", 'for method = "fmu"'),
    Key(
        "controller.mapping",
        "inputs",
        "table",
        "{}",
        "",
        "",
        "the controller FMU's inputs (d, theta, d_dot, theta_dot)",
    ),
    Key("controller.mapping", "outputs", "table", "{}", "", "", "the controller FMU's outputs (u, signals)"),
    Key("controller.mapping", "parameters", "table", "{}", "FMU units", "", "set before initialisation"),
    # -- [metrics]
    Key("metrics", "tolerance_e_d", "number", "0.02", "m", "> 0", "convergence tolerance on abs(e_d)"),
    Key("metrics", "tolerance_e_theta", "number", "0.02", "rad", "> 0", "convergence tolerance on abs(e_theta)"),
    Key("metrics", "steady_start", "number", "20.0", "s", "", "start of the steady window"),
    Key(
        "metrics",
        "floor_u_max",
        "number",
        "[hardware.actuator].u_max",
        "N",
        "> 0",
        "force bound of the physical limit t_floor (none: no t_floor)",
    ),
    Key("metrics", "floor_step", "number", "0.01", "s", "> 0", "step of t_floor's programme (a whole number of steps)"),
    Key("metrics", "floor_hold", "number", "2.0", "s", "> 0", "how long t_floor's box must be held"),
    # -- [hardware]
    Key("hardware", "actuator", "table", "{}", "", "", "the actuator's limits and delay"),
    Key("hardware", "sensors", "table", "{}", "", "", "the sensors' noise, resolution and delay"),
    Key("hardware.actuator", "u_max", "number", "no limit", "N", "> 0", "abs(u_tilde) <= u_max"),
    Key("hardware.actuator", "rate_max", "number", "no limit", "N/s", "> 0", "abs(du_tilde/dt) <= rate_max"),
    Key("hardware.actuator", "computation_delay", "integer", "0", "steps", ">= 0", "u_k applied from t_(k+c)"),
    Key("hardware.sensors", "noise_sd", "table", "{}", "SI", "d, theta, d_dot, theta_dot: >= 0", "Gaussian noise"),
    Key("hardware.sensors", "resolution", "table", "{}", "SI", "d, theta, d_dot, theta_dot: > 0", "quantisation"),
    Key("hardware.sensors", "delay_steps", "integer", "0", "steps", ">= 0", "the controller sees y(t_(k-n))"),
    Key("hardware.sensors", "seed", "integer", "0", "", ">= 0", "seed of the sensor noise"),
    # -- [output]
    Key("output", "figures", "boolean", "true", "", "", "draw the figures"),
    Key("output", "formats", "array of strings", '["png"]', "", '"png", "pdf", "svg"; distinct', "figure formats"),
    Key("output", "dpi", "number", "110", "1/inch", "> 0", "resolution of raster figures"),
    Key("output", "width", "number", "8.0", "inch", "> 0", "figure width"),
    Key("output", "report", "boolean", "true", "", "", "write report.html"),
    Key("output", "format", "string", '"csv"', "", '"csv", "parquet", "mat"', "file format of the time series"),
    Key("output", "interval", "integer", "1", "", ">= 1", "every n-th communication point is written"),
    Key(
        "output",
        "variables",
        "array of strings",
        "every column",
        "",
        "column names",
        "the columns written (time always first)",
    ),
    # -- [sweep] (read by cosim sweep)
    Key("sweep", "samples", "integer", "64", "", ">= 1", "number of samples (Sobol: base points)"),
    Key("sweep", "design", "string", '"random"', "", '"random", "lhs", "sobol", "grid"', "how samples are drawn"),
    Key("sweep", "seed", "integer", "0", "", ">= 0", "the campaign's seed"),
    Key("sweep", "parameters", "table", "{}", "", '"KEY" = "DIST"', "what is varied and how"),
)

#: Tables whose keys are not listed in :data:`KEYS`, and who checks them.
FREE_TABLES: dict[str, str] = {
    "plant.mapping": "inputs, outputs, parameters, initial_state: the mapping's tables (see the vendor FMU page)",
    "plant.parameters": "any variable of the FMU (checked against the FMU: name, causality, type, min/max)",
    "controller": "the options of the chosen method (checked against the controller's option specs)",
    "hardware.sensors.noise_sd": "d, theta, d_dot, theta_dot",
    "hardware.sensors.resolution": "d, theta, d_dot, theta_dot",
    "sweep.parameters": 'scenario key paths as in --set, each = "DIST"',
    "requirements": 'a name per requirement, each = "STL formula" over the recorded signals',
}

#: The tables, in the order of :data:`KEYS`.
TABLES: tuple[str, ...] = tuple(dict.fromkeys(k.table for k in KEYS))


def keys_of(table: str) -> tuple[str, ...]:
    """The keys :data:`KEYS` specifies for ``table`` (``""``: the top-level sections), in order.

    Raises
    ------
    KeyError
        ``table`` has no keys in the specification.
    """
    keys = tuple(k.key for k in KEYS if k.table == table)
    if not keys:
        raise KeyError(f"no table {table!r} in the scenario specification")
    return keys


def _cell(text: str) -> str:
    return text.replace("|", "\\|") if text else ""


def _header(table: str) -> str:
    if table == "":
        return "Top-level tables"
    if table.endswith("[]"):
        return f"An entry of `[{table[:-2]}]` (and of `[actuator_fault].sinusoids`)"
    return f"`[{table}]`"


def reference_markdown() -> str:
    """The scenario reference page (Markdown), generated from :data:`KEYS` and the controller's option specs."""
    from controller import describe_options  # the controller's own option specs, one table per method

    lines = [
        "<!-- generated from cosim/scenario/spec.py by `python tools/scenario_reference.py`; do not edit by hand -->",
        "",
        "# Scenario reference",
        "",
        "Every table and key a scenario file may hold. A key that is not listed here is refused on load,",
        "with the file, the key and the closest valid names; every value is checked against its type and",
        "range. `--set key.path=value` and `--unset key.path` change the same keys from the command line.",
        "Paths are relative to the scenario file. SI units unless a unit says otherwise.",
        "",
    ]
    for table in TABLES:
        lines += [f"## {_header(table)}", "", "| key | type | default | unit | allowed | description |"]
        lines.append("|---|---|---|---|---|---|")
        for k in KEYS:
            if k.table == table:
                cells = (f"`{k.key}`", k.type, k.default, k.unit, k.allowed, k.description)
                lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
        lines.append("")
    lines += ["## Tables with free keys", "", "| table | its keys |", "|---|---|"]
    lines += [f"| `[{t}]` | {_cell(what)} |" for t, what in FREE_TABLES.items()]
    lines += [
        "",
        "## Controller options",
        "",
        "The keys of `[controller]` besides `method`, per method, with their defaults.",
        "",
        describe_options().replace("### ", "### Method ").rstrip(),
        "",
    ]
    return "\n".join(lines)
