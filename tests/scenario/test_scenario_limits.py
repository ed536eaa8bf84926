"""What a scenario may ask for is checked on load: exit 2 naming the key, never a MemoryError or a RecursionError.

Before: 200 000 ``[reference] terms`` reached a 400 005 x 400 005 matrix (a MemoryError after
25 s, exit 3, and a message naming a result folder that did not exist), and a scenario nested
5000 levels deep gave a 3000-line RecursionError traceback, exit 1.
"""

from __future__ import annotations

import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import ScenarioError
from cosim.loop import blocks, sizing
from cosim.loop.blocks import ReferenceModel, Sinusoid, SinusoidSum
from cosim.loop.columns import BASE_COLUMNS, STANDARD_CONTROLLER_COLUMNS
from cosim.scenario import load_scenario, validate_scenario
from cosim.scenario.limits import MAX_ARRAY_LENGTH, MAX_NESTING, MAX_SINUSOID_TERMS

REPO = Path(__file__).resolve().parents[2]
BASE = """
[simulation]
stop = 1.0
step = 0.001
"""
LQR = '[controller]\nmethod = "lqr"\n'


def _terms(n: int) -> str:
    return "[" + ", ".join("{ amplitude = 0.001, angular_frequency = 1.0 }" for _ in range(n)) + "]"


def _write(tmp_path: Path, text: str, controller: str = LQR) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(BASE + controller + text)
    return path


def test_200000_reference_terms_are_refused_on_load_naming_the_key(tmp_path):
    path = _write(tmp_path, f"[reference]\nterms = {_terms(200_000)}\n")
    start = time.monotonic()
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    assert time.monotonic() - start < 10  # refused on its size, before the 24 s its parse would take
    message = str(caught.value)
    assert message.startswith(f"{path}: more than 1,048,576 bytes")
    assert "line 8 ([reference].terms)" in message


def test_more_terms_than_the_limit_name_the_key_and_the_count(tmp_path):
    with pytest.raises(ScenarioError) as caught:
        load_scenario(_write(tmp_path, f"[reference]\nterms = {_terms(MAX_SINUSOID_TERMS + 1)}\n"))
    assert f"[reference].terms: {MAX_SINUSOID_TERMS + 1} terms; a sum of sinusoids has at most 100" in str(caught.value)
    fault = f"[actuator_fault]\nsinusoids = {_terms(MAX_SINUSOID_TERMS + 1)}\n"
    with pytest.raises(ScenarioError, match=r"\[actuator_fault\]\.sinusoids: 101 terms"):
        load_scenario(_write(tmp_path, fault))
    open_loop = f'[controller]\nmethod = "open-loop"\nu = {{ terms = {_terms(MAX_SINUSOID_TERMS + 1)} }}\n'
    with pytest.raises(ScenarioError, match=r"\[controller\.u\]\.terms: 101 terms"):
        load_scenario(_write(tmp_path, "", controller=open_loop))


def test_an_array_longer_than_the_limit_is_refused_through_the_api_too():
    data = {
        "simulation": {"stop": 1.0, "step": 0.001},
        "controller": {"method": "lqr"},
        "reference": {"terms": [{"amplitude": 0.0, "angular_frequency": 1.0}] * (MAX_ARRAY_LENGTH + 1)},
    }
    with pytest.raises(ScenarioError, match=r"reference\.terms: an array of 10,001 items; .* at most 10,000"):
        validate_scenario(data)


def test_5000_levels_of_inline_arrays_are_refused_naming_the_line_and_key(tmp_path):
    path = _write(tmp_path, "[plant.parameters]\ndeep = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    message = str(caught.value)
    assert f"nested more than {MAX_NESTING} levels deep (line 8, key 'deep')" in message
    assert len(message.splitlines()) == 1


def test_5000_levels_of_dotted_keys_are_refused_naming_the_path(tmp_path):
    path = _write(tmp_path, "[plant]\n" + ".".join(["a"] * 5000) + " = 1\n")
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    message = str(caught.value)
    assert "plant.a.a.a.a.a" in message and "levels) ..." in message
    assert f"nested more than {MAX_NESTING} levels deep" in message


def test_nesting_up_to_the_limit_loads():
    """32 levels are allowed: [plant.parameters] x holds 29 arrays (plant, parameters, x, then 29)."""
    value: list = [1.0]
    for _ in range(28):
        value = [value]
    data = {"simulation": {"stop": 1.0, "step": 0.001}, "controller": {"method": "lqr"}}
    data["sweep"] = {"deep": value}  # [sweep] is read by cosim sweep, so any value passes the run's checks
    validate_scenario(data)
    data["sweep"] = {"deep": [[value, value]] * 3}  # 31 levels under sweep: 33 in all
    with pytest.raises(ScenarioError, match="nested more than 32 levels deep"):
        validate_scenario(data)


def test_a_deep_set_value_is_refused_without_a_traceback():
    with pytest.raises(ScenarioError, match="nested more than 32 levels deep"):
        load_scenario(REPO / "scenarios" / "paper-s1.toml", ["plant.parameters.x=" + "[" * 3000 + "]" * 3000])


def test_deep_or_self_holding_values_of_a_mapping_of_overrides_are_refused_not_recursed():
    """load_scenario(path, {key: value}) (as cosim.run takes overrides): a list 5000 levels deep,
    or one that holds itself, gave a RecursionError; a numpy array longer than the limit is
    refused before it is copied into a list."""
    deep: list = []
    for _ in range(5000):
        deep = [deep]
    itself: list = []
    itself.append(itself)
    s1 = REPO / "scenarios" / "paper-s1.toml"
    for value in (deep, itself):
        with pytest.raises(
            ScenarioError, match=r"overrides\['plant.parameters.x'\]: lists and dicts nested more than 32"
        ):
            load_scenario(s1, {"plant.parameters.x": value})
    with pytest.raises(
        ScenarioError, match=r"x'\]: an array of 1,000,000 items; a scenario's arrays hold at most 10,000"
    ):
        load_scenario(s1, {"plant.parameters.x": np.zeros(1_000_000)})


def test_cosim_run_refuses_the_deep_file_with_exit_2_and_one_line(tmp_path):
    path = _write(tmp_path, "[plant.parameters]\ndeep = " + "[" * 5000 + "]" * 5000 + "\n")
    done = subprocess.run(
        [sys.executable, "-m", "cosim", "run", str(path), "-o", str(tmp_path / "out"), "-q"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "key 'deep'" in done.stderr
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- the memory of the blocks


def test_block_bytes_per_row_by_hand():
    """m terms: 2 (2m + 1) exosystem columns x 8 B (built, then stacked), 5 x 4 states x 8 B of
    recurrence, 3 x 8 B for the reference input's sum; a fault's sum adds another 3 x 8 B.
    m = 100: 3216 + 160 + 24 = 3400; m = 2 with a fault: 80 + 160 + 48 = 288."""
    assert sizing.block_bytes_per_row(reference_terms=100) == 3400
    assert sizing.block_bytes_per_row(reference_terms=2, fault_terms=1) == 288


def test_the_block_estimate_covers_what_the_reference_model_allocates():
    """tracemalloc's peak (numpy reports its buffers to it) while the reference trajectory of
    100 terms is computed over 10 000 steps stays within the per-row estimate."""
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, -1, 0, 0]], dtype=float)
    B = np.array([0, 0, 1, -1], dtype=float)
    signal = SinusoidSum(terms=tuple(Sinusoid(0.001, 1.0 + 0.01 * i, 0.0, "sin") for i in range(100)))
    model = ReferenceModel(A, B, signal)
    n_steps = 10_000
    model.augmented_step(1e-3)  # the matrix exponential (cached), a fixed cost, before measuring
    blocks.forget_trajectories()
    tracemalloc.start()
    try:
        model.trajectory(t0=0.0, h=1e-3, n_steps=n_steps)
        signal.values(np.linspace(0.0, 10.0, n_steps + 1))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    estimate = (n_steps + 1) * sizing.block_bytes_per_row(reference_terms=100)
    assert peak <= estimate <= 3 * peak, (peak, estimate)


def test_rows_that_fit_alone_are_refused_with_the_blocks_naming_the_terms(tmp_path, monkeypatch):
    """1000 steps: 1001 rows x (2 x 25 x 8 + 72) B = 472,472 B for the table alone; with 100
    reference terms 1001 x 3400 B more (3,403,400): 3,875,872 B. A limit of 1 MB passes the
    first and refuses the second."""
    columns = len(BASE_COLUMNS) + len(STANDARD_CONTROLLER_COLUMNS)
    assert columns == 25 and sizing.estimate_run_bytes(1001, columns) == 472_472
    monkeypatch.setattr(sizing, "memory_limit_bytes", lambda: 1_000_000)
    load_scenario(_write(tmp_path, ""))  # the paper's 2 terms: 1001 x (400 + 72 + 280) fits
    with pytest.raises(ScenarioError) as caught:
        load_scenario(_write(tmp_path, f"[reference]\nterms = {_terms(100)}\n"))
    message = str(caught.value)
    assert "[simulation] 1,000 steps with [reference].terms (100 + 0 terms)" in message
    assert "3400 bytes per row of its signal blocks" in message and "3.7 MiB" in message
