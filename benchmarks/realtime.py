"""Real-time pacing: how late the rows of a paced run are, and how many miss their deadline.

Runs ``cosim run scenarios/paper-s1.toml --realtime FACTOR`` (h = 1 ms: 1 kHz) for
``--stop`` simulated seconds (default 60), as a user does (an isolated child, the
streamed timeseries.csv, no figures), and prints what its summary.json measured: which
loop paced it, the lateness of the rows (arrival after the deadline; on-time rows
count 0) at the 50th and 99th percentiles and its maximum, the overrun count and the
achieved real-time factor. ``--python-loop`` runs the same in the Python loop (the
reference pacer, in this process) for comparison. The targets, at 1 kHz on an
otherwise idle machine: lateness p99 <= 0.2 ms, no overrun over 60 s. This machine is
shared: a busy neighbour's process takes the CPU from the loop now and then, and what
is printed includes that.

    .venv/bin/python benchmarks/realtime.py [--stop S] [--factor F] [--python-loop]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _line(label: str, summary: dict) -> str:
    return (
        f"{label}: loop {summary.get('realtime_loop')}, "
        f"lateness p50 {1e3 * summary['realtime_lateness_p50_s']:.3f} ms, "
        f"p99 {1e3 * summary['realtime_lateness_p99_s']:.3f} ms, "
        f"max {1e3 * summary['realtime_lateness_max_s']:.3f} ms, "
        f"overruns {summary['realtime_overruns']} of {summary['rows'] - 1} steps, "
        f"factor achieved {summary['realtime_factor_achieved']:.4f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=60.0, help="simulated seconds (default 60)")
    parser.add_argument("--factor", type=float, default=1.0)
    parser.add_argument("--python-loop", action="store_true", help="also pace the Python loop (in this process)")
    args = parser.parse_args()
    scenario = str(ROOT / "scenarios" / "paper-s1.toml")
    sets = ["--set", f"simulation.stop={args.stop!r}", "--set", "output.figures=false"]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rt"
        command = [sys.executable, "-m", "cosim", "run", scenario, "-o", str(out), "-q", "--realtime", str(args.factor)]
        done = subprocess.run([*command, *sets], env=env, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr}")
        compiled = json.loads((out / "summary.json").read_text())
        python = None
        if args.python_loop:
            sys.path.insert(0, str(ROOT))
            from cosim.loop.pacing import RealtimePacer
            from cosim.run.scenario_run import run_scenario
            from cosim.scenario import load_scenario

            class RowByRow:  # an observer without a block form: the run takes the Python loop
                def on_start(self, info):
                    pass

                def on_step(self, k, row):
                    pass

                def on_finish(self, outcome):
                    pass

            pacer = RealtimePacer(factor=args.factor)
            loaded = load_scenario(scenario, [f"simulation.stop={args.stop!r}", "output.figures=false"])
            result = run_scenario(loaded, Path(tmp) / "py", progress=False, observers=(pacer, RowByRow()))
            python = result.summary
    if python is not None:
        print(_line("Python loop (reference pacer)", python))
    print(_line(f"cosim run --realtime {args.factor:g}, {args.stop:g} s at 1 kHz", compiled))


if __name__ == "__main__":
    main()
