"""The whole ``cosim run`` process against what an engineer does by hand with fmpy.

Times, each as a fresh process (interpreter start, imports, FMU load, simulation,
output), paper scenario 1 (60 s at h = 1 ms):

- ``cosim run scenarios/paper-s1.toml -o DIR``: a closed loop in an isolated child,
  timeseries.csv of 30 columns, the five figures, report.html, summary.json,
  metadata.json, scenario.toml;
- the by-hand script for the same plant: ``fmpy.simulate_fmu`` open loop (Co-Simulation,
  the same FMU, parameters, step and output interval), ``fmpy.util.write_csv`` of its
  result, and one matplotlib PNG of the four outputs;
- the same two without figures: ``cosim run --set output.figures=false`` (report.html
  still written) against the script without its PNG.

One untimed warm-up run of each fills the caches a user's second run finds (the
built FMU, the compiled C libraries, the LMI answer: see controller.lmi_cache). Then
the pairs are run ``--repeat`` times, interleaved (cosim first in one pair, the script
first in the next: the machine is shared and its load drifts), and each case's ratio
is the median over its pairs of cosim / script, printed with the spread (min, max) of
the pairs' ratios. The last line is the ratio with figures (target: <= 0.9); the line
before it, without (target: <= 0.9).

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

from cosim.run.assemble import fmu_path  # noqa: E402  (after the checkout is put on sys.path)
from cosim.scenario import load_scenario  # noqa: E402  (after the checkout is put on sys.path)

OUTPUTS = ["d", "theta", "d_dot", "theta_dot"]


def _env() -> dict[str, str]:
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": str(ROOT) + (os.pathsep + path if path else "")}


def _timed(command: list[str]) -> float:
    start = time.perf_counter()
    done = subprocess.run(command, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr}")
    return elapsed


def by_hand_script(fmu: Path, scenario, out: Path, *, figure: bool) -> str:
    """The engineer's script: simulate_fmu open loop, write_csv, one PNG of the four outputs."""
    sim = scenario.simulation
    lines = [
        "import fmpy, fmpy.util",
        f"result = fmpy.simulate_fmu({str(fmu)!r}, start_time={sim.start!r}, stop_time={sim.stop!r}, "
        f"step_size={sim.step!r}, output_interval={sim.step!r}, fmi_type='CoSimulation', "
        f"start_values={scenario.plant.start_values()!r}, output={OUTPUTS!r})",
        f"fmpy.util.write_csv({str(out / 'result.csv')!r}, result)",
    ]
    if figure:
        lines += [
            "import matplotlib",
            "matplotlib.use('Agg')",
            "import matplotlib.pyplot as plt",
            f"fig, axes = plt.subplots({len(OUTPUTS)}, 1, sharex=True, figsize=(8, 8))",
            f"for ax, name in zip(axes, {OUTPUTS!r}):",
            "    ax.plot(result['time'], result[name])",
            "    ax.set_ylabel(name)",
            "axes[-1].set_xlabel('time (s)')",
            f"fig.savefig({str(out / 'result.png')!r}, dpi=110)",
        ]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper-s1.toml"))
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    fmu = fmu_path(scenario)  # builds our FMU if needed, outside the timing
    cosim = [sys.executable, "-m", "cosim.cli.parser", "run", args.scenario, "-q"]
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        (base / "script").mkdir()
        cases = {
            "with figures": (
                [*cosim, "-o", str(base / "full")],
                [sys.executable, "-c", by_hand_script(fmu, scenario, base / "script", figure=True)],
            ),
            "without figures": (
                [*cosim, "-o", str(base / "nofig"), "--set", "output.figures=false"],
                [sys.executable, "-c", by_hand_script(fmu, scenario, base / "script", figure=False)],
            ),
        }
        for ours, theirs in cases.values():  # warm-up
            _timed(ours)
            _timed(theirs)
        times: dict[str, list[tuple[float, float]]] = {name: [] for name in cases}
        for i in range(args.repeat):
            for name, (ours, theirs) in cases.items():
                if i % 2 == 0:
                    pair = (_timed(ours), _timed(theirs))
                else:
                    t_theirs = _timed(theirs)
                    pair = (_timed(ours), t_theirs)
                times[name].append(pair)
    for name, pairs in times.items():
        ours = [p[0] for p in pairs]
        theirs = [p[1] for p in pairs]
        print(
            f"{name}: cosim run median {statistics.median(ours):.2f} s (min {min(ours):.2f}, max {max(ours):.2f}); "
            f"by-hand fmpy script median {statistics.median(theirs):.2f} s "
            f"(min {min(theirs):.2f}, max {max(theirs):.2f})"
        )
    for name in ("without figures", "with figures"):
        ratios = [a / b for a, b in times[name]]
        print(
            f"cosim run / by-hand fmpy script, {name}: {statistics.median(ratios):.2f} "
            f"(median of {len(ratios)} interleaved pairs; min {min(ratios):.2f}, max {max(ratios):.2f}; target <= 0.9)"
        )


if __name__ == "__main__":
    main()
