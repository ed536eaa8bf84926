"""Property-based tests (hypothesis) of the scenario loader and the ``--set`` parser.

Whatever a user writes, a scenario file and its ``--set`` overrides either load or are
refused as bad input: a :class:`~cosim.errors.CosimError` with exit code 2 whose message
names the file (or the ``--set`` text) and the key, never another exception (a traceback
for the user), and each attempt stays within a set time and memory: :data:`SECONDS` of wall
time and :data:`PEAK_BYTES` of Python allocations (tracemalloc; numpy reports its buffers
to it). The documents are drawn from the scenario's own keys, with values of every TOML
type (huge integers, NaN, deep arrays and tables), and from arbitrary text.
"""

from __future__ import annotations

import math
import re
import time
import tracemalloc
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from cosim.errors import CosimError
from cosim.scenario import Scenario, format_value, load_scenario, parse_override
from cosim.scenario.limits import MAX_NESTING

SECONDS = 5.0
PEAK_BYTES = 64 << 20
SETTINGS = settings(
    max_examples=150,
    deadline=None,  # the time is checked by _attempt, with a margin for a loaded machine
    database=None,  # no .hypothesis folder in the checkout; the examples below pin what was found
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

#: The keys of each table, as the loader's docstring lists them, plus a misspelt one.
SCHEMA: dict[str, tuple[str, ...]] = {
    "scenario": ("name", "description"),
    "simulation": ("start", "stop", "step"),
    "plant": ("fmi", "interface", "plausibility", "parameters", "initial_state"),
    "design": ("source", "parameters", "A", "B", "operating_point", "input_point"),
    "reference": ("offset", "terms"),
    "disturbance": ("type", "amplitudes", "coefficients", "random_gain", "seed", "mass_matrix"),
    "actuator_fault": ("effectiveness", "bias", "error_gains", "sinusoids"),
    "controller": ("method", "Q", "R", "H", "u", "gains"),
    "metrics": ("tolerance_e_d", "tolerance_e_theta", "steady_start"),
    "hardware": ("actuator", "sensors"),
    "output": ("figures", "formats", "dpi", "width", "report"),
}
WORDS = ("lqr", "proposed", "open-loop", "matrices", "linearize", "paper", "none", "sin", "cos", "png", "d", "theta")

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 1, -1, 0.001, 10**400, -(10**400), 2**63, 2**31, 1e308]),
)
scalars = st.one_of(numbers, st.booleans(), st.sampled_from(WORDS), st.text(max_size=12))
# TOML keys: bare words and a few that need quoting
keys = st.one_of(
    st.sampled_from(["d", "theta", "amplitude", "angular_frequency", "x"]),
    st.text(st.characters(codec="utf-8"), min_size=1, max_size=8),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=5), st.dictionaries(keys, inner, max_size=4)),
    max_leaves=30,
)
# values a real file holds (a number in range, a state vector, a 4x4 matrix, sinusoid terms),
# so that drawn documents pass the first checks and reach the later ones too
moderate = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False)
term = st.fixed_dictionaries(
    {"amplitude": moderate, "angular_frequency": st.floats(0.0, 10.0)},
    optional={"phase": moderate, "function": st.sampled_from(["sin", "cos", "tan"])},
)
plausible = st.one_of(
    moderate,
    st.floats(min_value=1e-4, max_value=10.0),
    st.sampled_from(WORDS),
    st.lists(moderate, min_size=2, max_size=4),
    st.lists(st.lists(moderate, min_size=4, max_size=4), min_size=4, max_size=4),
    st.lists(term, max_size=4),
    st.dictionaries(st.sampled_from(["d", "theta", "d_dot", "theta_dot", "u_max", "noise_sd"]), moderate, max_size=3),
)


@st.composite
def documents(draw) -> dict:
    """A scenario's tables: each section with some of its keys (or a misspelt one), any values."""
    tables: dict = {}
    for section in draw(st.lists(st.sampled_from(sorted(SCHEMA)), unique=True, max_size=len(SCHEMA))):
        chosen = draw(st.lists(st.sampled_from(SCHEMA[section]), unique=True, max_size=4))
        if draw(st.integers(0, 9)) == 0:
            chosen.append(SCHEMA[section][0] + "x")  # a misspelt key
        tables[section] = {name: draw(st.one_of(plausible, values)) for name in chosen}
    if draw(st.integers(0, 4)) > 0:  # most real files have these: let the checks past them reach the rest
        tables.setdefault("simulation", {}).update(stop=1.0, step=0.01)
        tables.setdefault("controller", {}).setdefault("method", "lqr")
    if draw(st.integers(0, 19)) == 0:  # now and then a value nested far past the limit
        deep: object = 1.0
        for _ in range(draw(st.integers(MAX_NESTING, 3 * MAX_NESTING))):
            deep = [deep]
        tables.setdefault("plant", {})["parameters"] = {"deep": deep}
    return tables


def _toml_document(tables: dict) -> str:
    """The tables as a TOML file: one [section] per table, values inline (format_value)."""
    lines = []
    for section, table in tables.items():
        lines.append(f"[{section}]")
        for key, value in table.items():
            lines.append(f"{key} = {_inline(value)}")
    return "\n".join(lines) + "\n"


def _inline(value: object) -> str:
    # format_value writes TOML's own forms, inf and nan included; an integer past 64 bits
    # is still written: TOML forbids it, and the loader must say so, not crash
    return format_value(value)


def _attempt(call, *args, **kwargs):
    """``call(*args)``; return ``(result or None, error or None)`` and check time and memory."""
    tracemalloc.start()
    start = time.monotonic()
    try:
        return call(*args, **kwargs), None
    except CosimError as exc:
        return None, exc
    finally:
        elapsed = time.monotonic() - start
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert elapsed < SECONDS, f"took {elapsed:.1f} s"
        assert peak < PEAK_BYTES, f"allocated {peak / 2**20:.1f} MiB at its peak"


def _check_refusal(exc: CosimError, path: Path) -> None:
    message = str(exc)
    assert exc.exit_code == 2, message
    assert message.startswith(f"{path}: ") or message.startswith("--set "), message
    assert "Traceback" not in message
    # the key is named: a [table], a key path, a line or a --set text (or the TOML parser's place)
    assert re.search(r"\[[\w.]+\]|\w+\.\w+|line \d+|--set |not valid TOML|\(top level\)", message), message


@SETTINGS
@given(tables=documents())
def test_any_scenario_file_loads_or_is_refused_naming_the_file_and_key(tables, tmp_path_factory):
    path = tmp_path_factory.mktemp("drawn") / "drawn.toml"
    path.write_text(_toml_document(tables), encoding="utf-8")
    scenario, error = _attempt(load_scenario, path)
    if error is None:
        assert isinstance(scenario, Scenario)
        assert math.isfinite(scenario.simulation.step) and scenario.simulation.n_steps >= 1
    else:
        _check_refusal(error, path)


@SETTINGS
@given(text=st.text(max_size=200))
def test_any_text_as_a_scenario_file_is_refused_cleanly_or_loads(text, tmp_path_factory):
    path = tmp_path_factory.mktemp("text") / "text.toml"
    path.write_text(text, encoding="utf-8")
    _, error = _attempt(load_scenario, path)
    if error is not None:
        _check_refusal(error, path)


PAPER_S1 = Path(__file__).resolve().parents[2] / "scenarios" / "paper-s1.toml"
override_keys = st.one_of(
    st.sampled_from(
        [
            "simulation.stop",
            "simulation.step",
            "reference.terms",
            "plant.parameters.m",
            "controller",
            "controller.method",
            "output.dpi",
            "hardware.actuator.u_max",
        ]
    ),
    st.text(max_size=20),
)
override_values = st.one_of(values.map(format_value), st.text(max_size=40))


@SETTINGS
@given(key=override_keys, value=override_values)
@example(key="simulation.stop", value="1" + "0" * 400)  # math.isfinite raised OverflowError
@example(key="simulation.stop", value="1.797693134862316e+305")  # (stop - start) / step = inf
@example(key="simulation.stop", value="3.808671895894737e+302")  # the row count past a float: its bytes
@example(key="simulation.stop", value="1\nsimulation.step = 2")  # the second part was dropped
def test_any_set_override_loads_or_is_refused_naming_it(key, value):
    text = f"{key}={value}"
    parsed, error = _attempt(parse_override, text)
    if error is not None:
        assert str(error).startswith("--set ") and error.exit_code == 2
        return
    path, _ = parsed
    assert path == tuple(part.strip() for part in text.partition("=")[0].strip().split("."))
    _, error = _attempt(load_scenario, PAPER_S1, [text])
    if error is not None:
        _check_refusal(error, PAPER_S1)


def _deep(levels: int) -> list:
    value: list = [1.0]
    for _ in range(levels):
        value = [value]
    return value


def _holding_itself() -> list:
    value: list = []
    value.append(value)
    return value


@SETTINGS
@given(
    key=override_keys,
    value=st.one_of(values, st.none(), st.just(object()), st.integers(MAX_NESTING, 3 * MAX_NESTING).map(_deep)),
)
@example(key="plant.parameters.x", value=_holding_itself())  # a RecursionError before
def test_any_mapping_of_overrides_loads_or_is_refused_naming_the_key(key, value):
    """``load_scenario(path, {key: value})``, the Python form of --set that cosim.run takes."""
    _, error = _attempt(load_scenario, PAPER_S1, {key: value})
    if error is not None:
        _check_refusal(error, PAPER_S1)


@SETTINGS
@given(value=values)
def test_a_set_value_written_as_toml_arrives_as_written(value):
    """Any TOML value given to --set is the value the scenario gets (NaN compares as NaN)."""
    text = format_value(value)
    parsed, error = _attempt(parse_override, f"plant.parameters.x={text}")
    if error is not None:  # a value TOML cannot hold: an integer past 64 bits, a nested one past the limit
        assert str(error).startswith("--set ")
        return
    assert _same(parsed[1], value)


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    if isinstance(a, list) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return type(a) is type(b) and a == b


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("simulation.stop=1\nsimulation.step=2", "holds more than one TOML value"),
        ("simulation.stop=10\n[controller]\nmethod='lqr'", "the rest sets 'controller'"),
        ("controller.method=lqr\nsmc", "as a bare word it holds a line break"),
    ],
)
def test_a_set_value_with_a_line_break_is_refused_not_cut(text, words):
    """Before, ``simulation.stop=1\\nsimulation.step=2`` set stop = 1 and dropped the rest in silence."""
    _, error = _attempt(parse_override, text)
    assert error is not None and words in str(error)
    assert str(error).startswith("--set ")
