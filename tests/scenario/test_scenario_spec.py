"""The scenario specification (cosim/scenario/spec.py): the loader's keys, the shipped files, the reference page."""

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from controller import method_options
from cosim.errors import ScenarioError
from cosim.metrics import MetricOptions
from cosim.plant import MASTER_OUTPUTS
from cosim.scenario import spec as scenario_spec
from cosim.scenario import validate_scenario
from cosim.scenario.spec import FREE_TABLES, KEYS, TABLES, Key, keys_of

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
MINIMAL = {"simulation": {"stop": 1.0, "step": 0.01}, "controller": {"method": "lqr"}}


def _with(path: tuple[str, ...], value: object) -> dict:
    """MINIMAL with ``value`` set at ``path`` (tables created on the way)."""
    data: dict = {k: dict(v) for k, v in MINIMAL.items()}
    table = data
    for part in path[:-1]:
        table = table.setdefault(part, {})
    table[path[-1]] = value
    return data


def _unspecified_keys(table: dict, prefix: str) -> list[str]:
    """The dotted keys of ``table`` (at ``prefix``) that the specification does not list."""
    missing = []
    for key, value in table.items():
        dotted = f"{prefix}.{key}" if prefix else key
        if prefix in ("plant.parameters", "sweep.parameters"):
            continue  # free tables: FMU variable names, key paths
        if prefix in ("hardware.sensors.noise_sd", "hardware.sensors.resolution"):
            if key not in MASTER_OUTPUTS:
                missing.append(dotted)
            continue
        if prefix == "controller" and key != "method" and key not in keys_of("controller"):
            if key not in method_options(table["method"]):
                missing.append(dotted)
            continue
        if prefix in ("reference.terms", "actuator_fault.sinusoids"):
            continue  # handled below as entries
        if key not in keys_of(prefix):
            missing.append(dotted)
            continue
        if isinstance(value, dict) and dotted in TABLES:
            missing += _unspecified_keys(value, dotted)
        if dotted in ("reference.terms", "actuator_fault.sinusoids"):
            for entry in value:
                missing += [f"{dotted}[].{k}" for k in entry if k not in keys_of("reference.terms[]")]
    return missing


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_every_key_of_a_shipped_scenario_is_specified(path):
    with open(path, "rb") as handle:
        data = tomllib.load(handle)
    assert _unspecified_keys(data, "") == []


def test_the_shipped_scenarios_are_found():
    assert len(SCENARIOS) >= 8 and any(p.name == "paper-s1.toml" for p in SCENARIOS)


def test_every_table_of_the_spec_is_a_key_of_its_parent_or_free():
    """A table's keys are reachable: "hardware.actuator" is the key "actuator" of "hardware"."""
    for table in TABLES:
        if table in ("", "reference.terms[]"):
            continue
        parent, _, name = table.rpartition(".")
        assert name in keys_of(parent), table
    for table in FREE_TABLES:
        parent, _, name = table.rpartition(".")
        assert name in keys_of(parent), table


@pytest.mark.parametrize(
    ("path", "typo", "closest"),
    [
        (("output",), "figurs", "figures"),
        (("simulation",), "coupeling", "coupling"),
        (("hardware", "actuator"), "umax", "u_max"),
        (("design", "parameters"), "Mcc", "Mc"),
        ((), "disturbnce", "disturbance"),
    ],
)
def test_an_unknown_key_is_refused_naming_it_and_the_closest_match(path, typo, closest):
    with pytest.raises(ScenarioError) as info:
        validate_scenario(_with((*path, typo), 1.0), source="x.toml")
    message = str(info.value)
    table = ".".join(path)
    where = f"[{table}].{typo}" if table else f"[{typo}]"
    assert message.startswith(f"x.toml: {where}: unknown key; expected one of: " + ", ".join(keys_of(table)))
    assert message.endswith(f"; closest match: {closest}")


def test_a_key_is_accepted_only_once_it_is_in_the_spec(monkeypatch):
    """The loader's allowed keys are the spec's: a key added there is no longer refused as unknown."""
    data = _with(("output", "compression"), "zstd")  # a key no loader reads (yet)
    with pytest.raises(ScenarioError, match=r"\[output\]\.compression: unknown key"):
        validate_scenario(data)
    extra = Key("output", "compression", "string", '"none"', "", '"none", "zstd"', "compression of the time series")
    monkeypatch.setattr(scenario_spec, "KEYS", (*KEYS, extra))
    validate_scenario(data)  # accepted (a branch that adds a key reads it in the loader too)


def test_the_spec_agrees_with_the_model_and_the_metrics():
    """Names and defaults the spec shows, against the model's own: plant.md's parameters and the metric options."""
    from cosim.scenario.model import DEFAULT_PHYSICAL_PARAMETERS, STATE_NAMES

    assert keys_of("plant.initial_state") == STATE_NAMES
    assert keys_of("design.parameters") == tuple(DEFAULT_PHYSICAL_PARAMETERS)
    shown = {k.key: float(k.default) for k in KEYS if k.table == "design.parameters"}
    # plant.md: Mc 18.04 kg, Mp 4.06 kg, lg 0.2 m, Ir 0.14 kg m^2, eta_c 44.84, eta_p 0.0015, g 9.81
    assert shown == {"Mc": 18.04, "Mp": 4.06, "lg": 0.2, "Ir": 0.14, "eta_c": 44.84, "eta_p": 0.0015, "g": 9.81}
    assert shown == DEFAULT_PHYSICAL_PARAMETERS
    # floor_u_max's default is the hardware actuator's bound (None in MetricOptions), not a number
    metrics = {k.key: float(k.default) for k in KEYS if k.table == "metrics" and k.key != "floor_u_max"}
    defaults = MetricOptions()
    assert metrics == {name: getattr(defaults, name) for name in metrics}
    assert defaults.floor_u_max is None


def test_the_reference_page_is_generated_from_the_spec():
    """docs/scenario-reference.md is what tools/scenario_reference.py writes now (regenerate it otherwise)."""
    run = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "scenario_reference.py"), "--check"], capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    page = (ROOT / "docs" / "scenario-reference.md").read_text(encoding="utf-8")
    for k in KEYS:
        assert f"| `{k.key}` |" in page
    assert "### Method `proposed`" in page and "| `u_max` |" in page
