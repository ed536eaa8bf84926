"""Property-based tests of the mapping reader (hypothesis): whatever a mapping file holds,
it loads, or it is refused with a MappingError (exit code 2) that names the file and the
key; never another exception (a traceback for the user), never slowly.

The inputs are what :mod:`tomllib` can return (tables, arrays, strings, integers of any
size, floats with inf and nan, booleans, dates), built from the mapping's own key names
and others, and raw bytes as a file's text.
"""

from __future__ import annotations

import datetime
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from cosim.errors import CosimError, MappingError
from cosim.fmi import PlantMapping, resolve_mapping
from cosim.scenario import load_scenario

#: Each example must be answered within this time (s): the reader does no work that grows with a value.
LIMIT_S = 0.5

KEYS = st.sampled_from(
    [
        "inputs",
        "outputs",
        "parameters",
        "initial_state",
        "initial_states",
        "u",
        "F_dist",
        "tau_dist",
        "d",
        "theta",
        "d_dot",
        "theta_dot",
        "variable",
        "scale",
        "offset",
        "gain",
        "phi_start",
    ]
) | st.text(max_size=8)
SCALARS = (
    st.text(max_size=12)
    | st.sampled_from(["x_mm", "phi_deg", "F_motor", "s_start", "phi_start", "m_cart", " ", ""])
    | st.integers()
    | st.integers(min_value=-(10**400), max_value=10**400)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.booleans()
    | st.datetimes(min_value=datetime.datetime(1, 1, 1), max_value=datetime.datetime(9999, 1, 1))
    | st.dates()
)
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=3) | st.dictionaries(KEYS, inner, max_size=4))
NAMES = st.sampled_from(["x_mm", "phi_deg", "v_mm_s", "omega_deg_s", "F_motor", "F_load", "M_load", "m_cart", "", " "])
NUMBERS = SCALARS | st.integers(min_value=10**308, max_value=10**400) | st.sampled_from([0, 0.0, -0.0, 1e-320])
SIGNAL = NAMES | st.fixed_dictionaries(
    {"variable": NAMES | SCALARS},
    optional={"scale": NUMBERS, "offset": NUMBERS, "gain": SCALARS},
)
#: Mapping-shaped tables: the right tables with signals and parameters, some keys wrong.
MAPPINGS = st.fixed_dictionaries(
    {},
    optional={
        "inputs": st.dictionaries(st.sampled_from(["u", "F_dist", "tau_dist", "force"]), SIGNAL, max_size=3) | VALUES,
        "outputs": st.dictionaries(st.sampled_from(["d", "theta", "d_dot", "theta_dot", "x"]), SIGNAL, max_size=5),
        "parameters": st.dictionaries(KEYS, SCALARS, max_size=3) | VALUES,
        "initial_state": st.dictionaries(st.sampled_from(["d", "theta", "d_dot", "theta_dot", "phi"]), SIGNAL) | VALUES,
        "extra": VALUES,
    },
)


def _keys(data) -> set[str]:
    """Every key anywhere in ``data``."""
    if isinstance(data, dict):
        return set(data) | {k for value in data.values() for k in _keys(value)}
    if isinstance(data, list):
        return {k for value in data for k in _keys(value)}
    return set()


def _check_refusal(exc: CosimError, data, source: str) -> None:
    message = str(exc)
    assert isinstance(exc, MappingError) and exc.exit_code == 2
    assert message.startswith(source), message
    # it names the key it is about: one of the data's keys, or a required table
    named = {k for k in _keys(data) if k} | {"inputs", "outputs"}
    assert any(key in message for key in named), message


OUTPUTS = {"d": "x_mm", "theta": "phi_deg", "d_dot": "v_mm_s", "theta_dot": "omega_deg_s"}


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.one_of(MAPPINGS, st.dictionaries(KEYS, VALUES, max_size=5)))
# the cases that once gave a traceback or a message without the file and key
@example(data={"inputs": {"u": {"variable": "F_motor", "scale": 10**400}}, "outputs": OUTPUTS})
@example(data={"inputs": {"u": ""}, "outputs": OUTPUTS})
@example(data={"inputs": {"u": {"variable": " "}}, "outputs": OUTPUTS})
def test_any_table_loads_or_is_refused_naming_the_key(data, vendor_md):
    start = time.perf_counter()
    try:
        mapping = PlantMapping.from_dict(data, source="m.toml")
    except CosimError as exc:
        _check_refusal(exc, data, "m.toml")
    else:
        # what loads writes itself back the same, and fits an FMU or is refused naming the variable
        assert PlantMapping.from_dict(mapping.to_dict(), source="again") == mapping
        try:
            resolve_mapping(vendor_md, mapping, fmu_name="VendorCart.fmu")
        except MappingError as exc:
            assert str(exc).startswith("variable mapping does not fit VendorCart.fmu:")
    assert time.perf_counter() - start < LIMIT_S


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_any_file_loads_or_is_refused_naming_the_file(text, tmp_path):
    path = tmp_path / "mapping.toml"
    path.write_bytes(text)
    start = time.perf_counter()
    try:
        PlantMapping.from_toml(path)
    except CosimError as exc:
        assert isinstance(exc, MappingError) and exc.exit_code == 2
        assert str(path) in str(exc) or str(exc).startswith(str(path)), str(exc)
    assert time.perf_counter() - start < LIMIT_S


def test_an_integer_too_long_to_read_is_refused_naming_the_file(tmp_path):
    """tomllib raises ValueError, not TOMLDecodeError, for an integer of more than 4300 digits."""
    path = tmp_path / "mapping.toml"
    path.write_text("[parameters]\nm_cart = 1" + "0" * 5000 + "\n")
    with pytest.raises(MappingError, match=rf"mapping file {path} is not valid TOML: Exceeds the limit"):
        PlantMapping.from_toml(path)
    path.write_bytes(b"[inputs]\nu = '\xff'\n")
    with pytest.raises(MappingError, match=r"is not valid TOML"):
        PlantMapping.from_toml(path)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=MAPPINGS)
@example(data={"inputs": {"u": ""}, "outputs": OUTPUTS})
@example(data={"inputs": {"u": {"variable": "F_motor", "offset": 10**400}}, "outputs": OUTPUTS})
def test_a_scenario_with_any_inline_mapping_loads_or_exits_2(data, tmp_path):
    """Through the scenario loader: a bad inline mapping is a ScenarioError (exit 2) naming the file."""
    import json

    inline = "mapping = " + _inline(data) if data else ""
    path = tmp_path / "s.toml"
    path.write_text(f"[simulation]\nstop = 1.0\nstep = 0.01\n[plant]\n{inline}\n[controller]\nmethod = 'lqr'\n")
    try:
        load_scenario(path)
    except CosimError as exc:
        assert exc.exit_code == 2 and str(exc).startswith(str(path)), (str(exc), json.dumps(data, default=str))


def _inline(value) -> str:
    """``value`` as a TOML inline value (the generated data has no nan keys; strings quoted as JSON)."""
    import json
    import math

    if isinstance(value, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_inline(v)}" for k, v in value.items()) + " }"
    if isinstance(value, list):
        return "[ " + ", ".join(_inline(v) for v in value) + " ]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, (datetime.datetime, datetime.date)):
        return value.isoformat()
    if isinstance(value, int):
        return str(value)
    return json.dumps(value)


@pytest.fixture(scope="module")
def vendor_md(vendor_fmu_path: Path):
    from fmpy import read_model_description

    return read_model_description(str(vendor_fmu_path))
