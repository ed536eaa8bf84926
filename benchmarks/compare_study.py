"""Speed of the comparison study: wall time per 60 s run, and what ``--jobs 2`` gains.

Runs a few methods of :data:`cosim.study.COMPARISON_METHODS` on paper scenario 1
(60 s at 1 kHz, figures of the run folders included) once with one process and once
with two worker processes, into build/bench-compare/, and prints the seconds per run
and, as its last line, the speed-up jobs=1 / jobs=2.

Target (issue 5): a 60 s scenario takes a few seconds per method.

Usage::

    .venv/bin/python benchmarks/compare_study.py [--methods ID ...] [--stop SECONDS]
"""

from __future__ import annotations

import argparse
import io
import time
from pathlib import Path

from cosim.scenario import load_scenario
from cosim.study import run_comparison, select_methods

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", nargs="+", default=["proposed-lmi-H", "lqr", "smc", "ablation-sign"])
    parser.add_argument("--stop", type=float, default=60.0, help="simulated time per run (s)")
    args = parser.parse_args()
    scenario = load_scenario(ROOT / "scenarios" / "paper-s1.toml", [f"simulation.stop={args.stop!r}"])
    methods = select_methods(args.methods)
    out = ROOT / "build" / "bench-compare"
    times = {}
    for jobs in (1, 2):
        start = time.perf_counter()
        result = run_comparison([scenario], out / f"jobs{jobs}", methods=methods, jobs=jobs, log=io.StringIO())
        times[jobs] = time.perf_counter() - start
        failed = [r.method_id for r in result.records if r.status != "completed"]
        per_run = [f"{r.method_id} {r.wall_time_s:.2f} s" for r in result.records]
        print(
            f"jobs={jobs}: {len(methods)} runs of {args.stop:g} s in {times[jobs]:.2f} s "
            f"({times[jobs] / len(methods):.2f} s per run); "
            + ", ".join(per_run)
            + (f"; FAILED: {failed}" if failed else "")
        )
    print(f"speed-up jobs=1 / jobs=2: {times[1] / times[2]:.2f}")


if __name__ == "__main__":
    main()
