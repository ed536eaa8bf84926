"""A step or span whose rows would not fit in memory is refused before anything runs."""

from __future__ import annotations

import math
import re
import tracemalloc

import numpy as np
import pytest
from vendor_plant.reference import A_PAPER, B_PAPER

from cosim.cli.parser import main
from cosim.errors import ScenarioError, UsageError
from cosim.loop.blocks import PAPER_REFERENCE_TERMS, ReferenceModel, SinusoidSum
from cosim.loop.master import Master
from cosim.loop.observers import Recorder
from cosim.loop.sizing import estimate_run_bytes, memory_limit_bytes
from cosim.scenario import load_scenario

MINIMAL = """
[simulation]
stop = 30.0
step = 1e-12
[controller]
method = "lqr"
"""


def test_a_picosecond_step_is_refused_on_load_with_the_row_count_and_the_memory(tmp_path):
    path = tmp_path / "tiny-step.toml"
    path.write_text(MINIMAL)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    message = str(caught.value)
    rows = 30_000_000_000_001  # 30 s / 1e-12 s + 1
    assert message.startswith(f"{path}: [simulation] (stop - start) / step = 30,000,000,000,000 steps: ")
    assert f"{rows:,} rows x 25 columns" in message
    # 3e13 rows x 25 columns x 8 bytes is 5.5 PiB for the table alone: the estimate is at least that
    assert re.search(r"about (\d+\.\d) PiB of memory", message)
    assert float(re.search(r"about (\d+\.\d) PiB", message).group(1)) >= rows * 25 * 8 / 2**50
    assert "of this machine's physical memory" in message


def test_cosim_run_refuses_it_with_exit_2_and_creates_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", "scenarios/paper-s1.toml", "--set", "simulation.step=1e-12", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "60,000,000,000,001 rows" in err and "(from --set)" in err and "MemoryError" not in err
    assert not out.exists()


def test_the_master_refuses_it_too_with_its_exact_columns():
    class Quiet:
        signal_names = ("a", "b", "c")

        def reset(self, e0, t0=0.0): ...

        def step(self, t, e, r=0.0):
            return 0.0

        def signals(self):
            return (0.0, 0.0, 0.0)

    class NeverRun:
        input_names = ("u", "F_dist", "tau_dist")
        output_names = ("d", "theta", "d_dot", "theta_dot")

        def initialize(self, t0):
            raise AssertionError("nothing may run")

    limit = memory_limit_bytes()
    assert limit is not None  # Linux: os.sysconf knows the physical memory
    n_steps = limit // (2 * 8 * 28)  # 28 columns: 19 base, 6 standard, 3 of its own
    with pytest.raises(UsageError, match=rf"Master: n_steps = {n_steps:,}: .* rows x 28 columns"):
        Master(NeverRun(), Quiet(), ReferenceModel(A_PAPER, B_PAPER, SinusoidSum()), t0=0.0, h=1e-3, n_steps=n_steps)


@pytest.mark.slow  # tracemalloc slows every allocation of the loop: about 15 s on a busy machine
def test_the_estimate_covers_what_a_run_allocates():
    """Measured with tracemalloc (numpy reports its buffers to it): a run of 10,000 rows
    peaks within the estimate, and the estimate is not more than twice the peak."""

    class Zero:
        signal_names = ()

        def reset(self, e0, t0=0.0): ...

        def step(self, t, e, r=0.0):
            return 0.0

        def signals(self):
            return ()

    class Still:
        input_names = ("u", "F_dist", "tau_dist")
        output_names = ("d", "theta", "d_dot", "theta_dot")
        z = np.zeros(4)

        def initialize(self, t0): ...

        def set_inputs(self, values): ...

        def do_step(self, t, h): ...

        def outputs(self):
            return self.z

    n_steps = 10_000
    master = Master(
        Still(),
        Zero(),
        ReferenceModel(A_PAPER, B_PAPER, SinusoidSum(terms=PAPER_REFERENCE_TERMS)),
        t0=0.0,
        h=1e-3,
        n_steps=n_steps,
    )
    recorder = Recorder()
    tracemalloc.start()
    try:
        master.run([recorder])
        result = recorder.result()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(result) == n_steps + 1 and not math.isnan(result["time"][-1])
    estimate = estimate_run_bytes(n_steps + 1, len(master.columns))
    assert peak <= estimate <= 2 * peak, (peak, estimate)
