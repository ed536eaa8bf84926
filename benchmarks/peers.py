"""The project's closed loop beside the peers, measured in one run (the README's speed table).

Paper scenario 1's FMU, parameters, initial state and step (60 s at h = 1 ms, 60 000
steps), Co-Simulation, FMI 2, everything in this process:

- the FMU's own ``fmi2DoStep`` called from Python (raw ctypes, open loop): the floor
  a Python master can reach without compiling its loop;
- ``fmpy.simulate_fmu``, open loop;
- libcosim (``libcosimpy``) ``simulate_until``, open loop;
- a hand-written fmpy closed loop (``FMU2Slave.getReal``, ``setReal``, ``doStep``)
  with the state feedback ``u = H_paper y``;
- this project's closed loop (master, proposed controller, fault, disturbance,
  recorder), the compiled path and, for information, the Python loop.

Each is repeated and its fastest time kept (the machine is shared). Ratios are to
fmpy's open loop; the last line is the key one: the project's closed loop / fmpy's
open loop (target: <= 0.25).

    .venv/bin/python benchmarks/peers.py [--repeat N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import fmpy  # noqa: E402
from closed_loop import time_closed_loop, time_open_loop  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from controller.design import H_PAPER  # noqa: E402
from cosim.run.assemble import fmu_path  # noqa: E402
from cosim.scenario import load_scenario, n_steps  # noqa: E402

OUTPUTS = ("d", "theta", "d_dot", "theta_dot")


def _slave(fmu: Path, start_values: dict):
    md = fmpy.read_model_description(str(fmu))
    unzipped = fmpy.extract(str(fmu))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(
        guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="peer"
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.setReal([vrs[k] for k in start_values], [float(v) for v in start_values.values()])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave, vrs, unzipped


def time_raw_do_step(fmu: Path, start_values: dict, steps: int, h: float) -> float:
    slave, _, _unzipped = _slave(fmu, start_values)
    # fmpy keeps its table of FMI functions private; the raw call is what is timed
    do_step, component = slave._functions["fmi2DoStep"], slave.component  # noqa: SLF001
    start = time.perf_counter()
    for k in range(steps):
        do_step(component, k * h, h, 1)
    elapsed = time.perf_counter() - start
    slave.terminate()
    slave.freeInstance()

    return elapsed


def time_fmpy_closed_loop(fmu: Path, start_values: dict, steps: int, h: float) -> float:
    slave, vrs, _ = _slave(fmu, start_values)
    out_vrs = [vrs[n] for n in OUTPUTS]
    u_vr = [vrs["u"]]
    gain = H_PAPER.tolist()
    start = time.perf_counter()
    for k in range(steps):
        y = slave.getReal(out_vrs)
        u = gain[0] * y[0] + gain[1] * y[1] + gain[2] * y[2] + gain[3] * y[3]
        slave.setReal(u_vr, [u])
        slave.doStep(k * h, h)
    elapsed = time.perf_counter() - start
    slave.terminate()
    slave.freeInstance()
    return elapsed


def time_libcosim(fmu: Path, start_values: dict, stop: float, h: float) -> float:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    md = fmpy.read_model_description(str(fmu))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    execution = CosimExecution.from_step_size(step_size=round(h * 1e9))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="plant"))
    for name, value in start_values.items():
        execution.real_initial_value(index, vrs[name], float(value))
    start = time.perf_counter()
    execution.simulate_until(target_time=round(stop * 1e9))
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper-s1.toml"))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    fmu = fmu_path(scenario)
    start_values = scenario.plant.start_values()
    sim = scenario.simulation
    steps, h = n_steps(scenario), sim.step
    time_closed_loop(scenario)  # warm-up: numba kernels, LMI (cached), FMU extraction
    best = lambda f: min(f() for _ in range(args.repeat))  # noqa: E731
    times = {
        "the FMU's own fmi2DoStep from Python (open loop)": best(lambda: time_raw_do_step(fmu, start_values, steps, h)),
        "fmpy simulate_fmu (open loop)": best(lambda: time_open_loop(scenario)),
        "libcosim simulate_until (open loop)": best(lambda: time_libcosim(fmu, start_values, sim.stop - sim.start, h)),
        "hand-written fmpy closed loop (u = H y)": best(lambda: time_fmpy_closed_loop(fmu, start_values, steps, h)),
        "this project, Python loop (closed loop)": best(lambda: time_closed_loop(scenario, loop="python")),
        "this project, compiled loop (closed loop)": best(lambda: time_closed_loop(scenario, loop="compiled")),
    }
    reference = times["fmpy simulate_fmu (open loop)"]
    print(f"steps: {steps} of {h} s")
    print(f"{'what':<52} {'us/step':>8} {'/ fmpy open loop':>17}")
    for name, elapsed in times.items():
        print(f"{name:<52} {1e6 * elapsed / steps:8.2f} {elapsed / reference:17.2f}")
    print(f"project closed loop / fmpy open loop: {times['this project, compiled loop (closed loop)'] / reference:.2f}")


if __name__ == "__main__":
    main()
