"""Closed-loop cost against fmpy's own open-loop simulation of the same FMU.

Runs paper scenario 1 (60 s at h = 1 ms: 60 000 communication steps) through the
master with the proposed controller and the recorder, and, in the same process,
``fmpy.simulate_fmu`` open loop (Co-Simulation, same FMU, same parameters, same
step, same output interval). Neither writes files. Each is repeated and the fastest
time kept, since the machine is shared. It also reports the process's peak resident
memory (``ru_maxrss``) and, with ``--stop 600``, shows that a 10-minute run (600 000
steps) stays bounded: the recorder's preallocated float64 rows (8 bytes per cell)
plus the reference arrays, no per-step Python objects.

The same closed loop also runs on the FMU's Model Exchange interface (the plant's
Dormand-Prince integrator, compiled into the loop, rtol 1e-10), and the ratio ME
closed loop / CS closed loop is printed (target: <= 2); ``--me-python`` also times
the ME closed loop on the Python loop, the reference.

The last line is the ratio closed/open (target: <= 0.15); the line before it the
ratio ME/CS.

``--hour`` measures a long run instead: one hour at 1 kHz (3.6 million steps) of paper
scenario 1 through :func:`cosim.run.scenario_run.run_scenario` in a child process, as a
user writes it for a long run (no figures, no report; timeseries.csv of four columns
every 100th step: ``[output] interval`` and ``variables``), so that the recorder holds
the metrics' columns and those four only. It prints the wall time, the peak resident
memory of that process (``ru_maxrss``), the memory check's estimate for the full
30-column table and its limit (:mod:`cosim.loop.sizing`), and the rows written.

    .venv/bin/python benchmarks/closed_loop.py [--scenario PATH] [--repeat N] [--stop S] [--me-python] [--hour]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import fmpy

from cosim.fmi import FmuPlant
from cosim.loop.observers import Recorder
from cosim.run import assemble
from cosim.scenario import load_scenario, n_steps

ROOT = Path(__file__).resolve().parents[1]


def time_closed_loop(scenario, *, interface: str = "cs", loop: str = "compiled") -> float:
    fmu = assemble.fmu_path(scenario)
    mapping = assemble.plant_mapping(scenario)
    A, B = assemble.design_model(scenario, fmu=fmu, mapping=mapping)
    controller = assemble.build_controller(scenario, A, B)
    with FmuPlant(fmu, mapping, interface=interface) as plant:
        master = assemble.build_master(scenario, plant, controller, A, B)
        master.loop = loop
        start = time.perf_counter()
        master.run([Recorder()])
        elapsed = time.perf_counter() - start
        assert master.loop_used == loop, (interface, master.loop_used)
        return elapsed


def time_open_loop(scenario) -> float:
    fmu = assemble.fmu_path(scenario)
    sim = scenario.simulation
    start = time.perf_counter()
    fmpy.simulate_fmu(
        str(fmu),
        start_time=sim.start,
        stop_time=sim.stop,
        step_size=sim.step,
        output_interval=sim.step,
        fmi_type="CoSimulation",
        start_values=scenario.plant.start_values(),
        output=["d", "theta", "d_dot", "theta_dot"],
    )
    return time.perf_counter() - start


_HOUR = """
import json, resource, sys, time
from cosim.run.scenario_run import run_scenario
from cosim.scenario import load_scenario
overrides = ["simulation.stop=3600.0", "output.figures=false", "output.report=false", "output.interval=100",
             'output.variables=["theta", "d", "u", "e_theta"]']
scenario = load_scenario(sys.argv[1], overrides)
start = time.perf_counter()
result = run_scenario(scenario, sys.argv[2], progress=False)
wall = time.perf_counter() - start
print(json.dumps({"wall_s": wall, "peak_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  "rows": result.metadata["rows"], "written": result.metadata["timeseries"]["rows"],
                  "columns": len(result.metadata["column_order"]), "status": result.status}))
"""


def hour(scenario_path: str) -> None:
    """One hour at 1 kHz in a child process (module docstring)."""
    from cosim.loop.sizing import estimate_run_bytes, format_bytes, memory_limit_bytes

    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    with tempfile.TemporaryDirectory() as tmp:
        done = subprocess.run(
            [sys.executable, "-c", _HOUR, scenario_path, str(Path(tmp) / "hour")],
            env=env,
            capture_output=True,
            text=True,
        )
        if done.returncode != 0:
            raise SystemExit(f"the one-hour run failed ({done.returncode}):\n{done.stderr}")
        facts = json.loads(done.stdout.strip().splitlines()[-1])
        size = (Path(tmp) / "hour" / "timeseries.csv").stat().st_size
    rows = facts["rows"]
    limit = memory_limit_bytes()
    print(f"one hour at 1 kHz: {rows:,} rows ({facts['status']}) in {facts['wall_s']:.1f} s")
    print(
        f"timeseries.csv: {facts['written']:,} rows of 5 columns (every 100th step), {size / 2**20:.1f} MiB; "
        "the metrics from every row in memory"
    )
    print(
        f"peak resident memory of the run's process: {facts['peak_kib'] / 1024:.0f} MiB; the memory check's "
        f"estimate for all {facts['columns']} columns: {format_bytes(estimate_run_bytes(rows, facts['columns']))}, "
        f"its limit {format_bytes(limit) if limit else 'none'}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper-s1.toml"))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--stop", type=float, default=None, help="override simulation.stop (s)")
    parser.add_argument("--me-python", action="store_true", help="also time the ME closed loop on the Python loop")
    parser.add_argument("--hour", action="store_true", help="one hour at 1 kHz: time and peak memory")
    args = parser.parse_args()
    if args.hour:
        hour(args.scenario)
        return
    overrides = [f"simulation.stop={args.stop!r}"] if args.stop is not None else []
    scenario = load_scenario(args.scenario, overrides)
    time_closed_loop(scenario)  # warm-up: numba kernels, FMU extraction, LMI solve
    time_closed_loop(scenario, interface="me")
    closed = min(time_closed_loop(scenario) for _ in range(args.repeat))
    # read before fmpy runs: its result (lists of Python rows) would dominate the peak
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    closed_me = min(time_closed_loop(scenario, interface="me") for _ in range(args.repeat))
    python_me = time_closed_loop(scenario, interface="me", loop="python") if args.me_python else None
    opened = min(time_open_loop(scenario) for _ in range(args.repeat))
    steps = n_steps(scenario)
    print(f"steps: {steps}")
    print(f"closed loop (master + controller + recorder): {closed:.3f} s ({1e6 * closed / steps:.2f} us/step)")
    print(f"closed loop, Model Exchange (compiled DOPRI5): {closed_me:.3f} s ({1e6 * closed_me / steps:.2f} us/step)")
    if python_me is not None:
        print(f"closed loop, Model Exchange, Python loop: {python_me:.3f} s ({1e6 * python_me / steps:.2f} us/step)")
    print(f"open loop (fmpy.simulate_fmu): {opened:.3f} s ({1e6 * opened / steps:.2f} us/step)")
    recorder_mib = (steps + 1) * 30 * 8 / 2**20
    print(
        f"peak resident memory of the closed loops: {peak_mib:.0f} MiB "
        f"(the recorder's rows, 30 float64 columns: {recorder_mib:.0f} MiB)"
    )
    print(f"ME closed loop / CS closed loop: {closed_me / closed:.2f}")
    print(f"closed/open ratio: {closed / opened:.2f}")


if __name__ == "__main__":
    main()
