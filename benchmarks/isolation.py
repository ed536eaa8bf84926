"""The cost of running a scenario in an isolated child process instead of in this process.

Runs paper scenario 1 (``--stop`` s, default 10; no figures) into a result folder:

- in process: :func:`cosim.run.scenario_run.run_scenario` (after one warm-up run, so imports, the
  numba compilation and the FMU extraction cache are paid already);
- isolated, warm child: :func:`cosim.run.isolated.run_isolated` on a runner whose
  child already ran one job (what a comparison or a sweep pays per run);
- isolated, cold child: a fresh runner (what one ``cosim run`` pays: a new
  interpreter importing the stack, compiling the controller).

Each is repeated ``--repeat`` times and the fastest kept (the machine is shared).
The differences between whole runs are within the machine's noise; the line
"isolation overhead per run" isolates the runner's own cost (parent's wall time
minus the child's ``wall_time_s``: request, JSON, process hand-over). The last line
is the key ratio, isolated (warm child) / in process (target: <= 1.05).

    .venv/bin/python benchmarks/isolation.py [--stop S] [--repeat N]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from cosim.run.isolated import run_isolated
from cosim.run.scenario_run import run_scenario
from cosim.runner import Runner
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    scenario = load_scenario(
        ROOT / "scenarios" / "paper-s1.toml", [f"simulation.stop={args.stop}", "output.figures=false"]
    )
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        run_scenario(scenario, out, progress=False)  # warm-up
        in_process = _best(lambda: run_scenario(scenario, out, progress=False), args.repeat)
        with Runner() as runner:
            run_isolated(scenario, out, runner=runner)  # warm the child
            warm = _best(lambda: run_isolated(scenario, out, runner=runner), args.repeat)
            overheads = []  # the channel's own cost: parent's wall time minus the child's run
            for _ in range(args.repeat):
                start = time.perf_counter()
                run_isolated(scenario, out, runner=runner)
                wall = time.perf_counter() - start
                overheads.append(wall - json.loads((out / "metadata.json").read_text())["wall_time_s"])

        def cold() -> None:
            with Runner() as fresh:
                run_isolated(scenario, out, runner=fresh)

        cold_time = _best(cold, max(1, args.repeat - 1))
    print(f"paper scenario 1, {args.stop:g} s, no figures (fastest of {args.repeat})")
    print(f"in process:               {in_process:8.3f} s")
    print(f"isolated, warm child:     {warm:8.3f} s   (+{warm - in_process:.3f} s)")
    print(
        f"isolated, cold child:     {cold_time:8.3f} s   (+{cold_time - in_process:.3f} s: interpreter, imports, JIT)"
    )
    print(f"isolation overhead per run (parent wall - child's run_scenario): {min(overheads) * 1e3:.0f} ms")
    print(f"cold / in process: {cold_time / in_process:.2f}")
    print(f"warm / in process: {warm / in_process:.3f}")


if __name__ == "__main__":
    main()
