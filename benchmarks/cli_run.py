"""The whole ``cosim run`` process against the whole process of fmpy's open loop.

Times, each as a fresh process (interpreter start, imports, FMU load, simulation,
output), paper scenario 1 (60 s at h = 1 ms):

- ``cosim run scenarios/paper-s1.toml -o DIR`` (CSV, JSON, the five figures);
- the same with ``--set output.figures=false`` (for information);
- the same with the figures drawn in one process, ``COSIM_FIGURE_PROCESSES=1`` (for
  information: what the forked figure helper of :mod:`cosim.report.render` saves);
- ``python -c "fmpy.simulate_fmu(...)"`` open loop on the same FMU (Co-Simulation,
  same parameters, step and output interval; no file written).

One untimed warm-up run of each fills the caches a user's second run finds (the
built FMU, numba's compiled kernels, the LMI answer: see controller.lmi_cache).
Then each is repeated (interleaved, since the machine is shared) and the medians are
compared. The last line is the ratio cosim run / fmpy (target: <= 2).

    .venv/bin/python benchmarks/cli_run.py [--scenario PATH] [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.run.assemble import fmu_path  # noqa: E402
from cosim.scenario import load_scenario  # noqa: E402


def _env() -> dict[str, str]:
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": str(ROOT) + (os.pathsep + path if path else "")}


def _timed(command: list[str], env: dict[str, str] | None = None) -> float:
    start = time.perf_counter()
    done = subprocess.run(
        command, env={**_env(), **(env or {})}, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper-s1.toml"))
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    sim = scenario.simulation
    fmu = fmu_path(scenario)  # builds our FMU if needed, outside the timing
    fmpy_code = (
        "import fmpy\n"
        f"fmpy.simulate_fmu({str(fmu)!r}, start_time={sim.start!r}, stop_time={sim.stop!r}, "
        f"step_size={sim.step!r}, output_interval={sim.step!r}, fmi_type='CoSimulation', "
        f"start_values={scenario.plant.start_values()!r}, output=['d', 'theta', 'd_dot', 'theta_dot'])\n"
    )
    cosim = [sys.executable, "-m", "cosim.cli.parser", "run", args.scenario]
    with tempfile.TemporaryDirectory() as tmp:
        one_process = {"COSIM_FIGURE_PROCESSES": "1"}
        commands = {
            "cosim run": ([*cosim, "-o", str(Path(tmp) / "full")], None),
            "cosim run, figures in one process": ([*cosim, "-o", str(Path(tmp) / "one")], one_process),
            "cosim run, figures = false": (
                [*cosim, "-o", str(Path(tmp) / "nofig"), "--set", "output.figures=false"],
                None,
            ),
            "fmpy simulate_fmu": ([sys.executable, "-c", fmpy_code], None),
        }
        for command, env in commands.values():
            _timed(command, env)  # warm-up
        times: dict[str, list[float]] = {name: [] for name in commands}
        for _ in range(args.repeat):
            for name, (command, env) in commands.items():
                times[name].append(_timed(command, env))
    medians = {name: statistics.median(values) for name, values in times.items()}
    for name, median in medians.items():
        print(
            f"{name}: median {median:.2f} s over {args.repeat} processes "
            f"(min {min(times[name]):.2f}, max {max(times[name]):.2f})"
        )
    figures = medians["cosim run"] - medians["cosim run, figures = false"]
    one_process = medians["cosim run, figures in one process"] - medians["cosim run, figures = false"]
    print(f"the figures' share of cosim run: {figures:.2f} s ({one_process:.2f} s drawn in one process)")
    print(
        f"cosim run (figures = false) / fmpy process ratio: "
        f"{medians['cosim run, figures = false'] / medians['fmpy simulate_fmu']:.2f}"
    )
    print(f"cosim run / fmpy process ratio: {medians['cosim run'] / medians['fmpy simulate_fmu']:.2f}")


if __name__ == "__main__":
    main()
