"""The cost of a sweep sample outside the stepping, and the parallel efficiency of 1 vs 2 workers.

Runs the shipped campaign ``scenarios/robustness-s1.toml`` (``--samples`` samples,
default 64, of ``--stop`` s, default 60; lean samples: no figures, no report, no
timeseries kept) into fresh folders: on a LocalCluster of 1 worker (T1) and of 2
workers (T2), each wall time measured around :func:`cosim.sweep.run_sweep` (cluster
start, every sample, the summary; not the sampling and validation before it).

This machine is shared: its load drifts within tens of seconds (the same T1 took
15 s and 20 s within a minute), so one T1 and one T2 measure the drift as much as
the sweep. The pair is measured ``--repeat`` times (default 5), in alternating
order (T1 then T2, T2 then T1, ...), and each pair gives its own efficiency
T1 / (2 T2): the last line is their median, the others are printed too.

A first, untimed 1-worker cluster does what only a process's first cluster does
(importing distributed, starting the forkserver the workers are forked from), so that
neither campaign pays it and T1 and T2 start alike.

Per sample, from the journal: ``stepping`` is the master's loop from the first to the
last step (controller, FMU, recorder and the streamed CSV inside it), ``outside`` is the
rest of the worker's task (the child's set-up and controller design, writing and
reading the run folder, the JSON round trip; the untimed first-job imports of a new
child excluded). Printed: their medians and ``outside / stepping`` (target < 0.10),
then each pair's T1, T2 and efficiency, and on the last line the median efficiency
(target >= 0.85 on 2 cores).

The machine's own ceiling is printed beside it: the same lean sample run ``--ceiling-runs``
times in one plain process, then in two plain processes at once (no Dask, no child, no
runner). Two CPU-bound processes on two shared cores (or two hyperthreads of one core)
each run slower than one alone; their ratio bounds any two-worker efficiency here, and
``efficiency / ceiling`` is the part the sweep machinery itself loses.

    .venv/bin/python benchmarks/sweep.py [--samples N] [--stop S] [--repeat N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cosim.sweep import prepare_sweep, run_sweep
from cosim.sweep.engine import close_client, open_client

ROOT = Path(__file__).resolve().parents[1]


def _campaign(prepared, out: Path, jobs: int) -> tuple[float, list[dict]]:
    start = time.perf_counter()
    outcome = run_sweep(prepared, out, jobs=jobs)
    wall = time.perf_counter() - start
    if outcome.exit_code != 0:
        raise SystemExit(f"{out}: {outcome.failed} samples failed, {outcome.missing} missing")
    lines = [json.loads(line) for line in (out / "journal.jsonl").read_text().splitlines()]
    return wall, lines


_PLAIN_RUNS = """
import sys, time
from cosim.run.scenario_run import run_scenario
from cosim.scenario import load_scenario
scenario = load_scenario(sys.argv[1], [f"simulation.stop={sys.argv[2]}"])
run_scenario(scenario, sys.argv[3], progress=False, timeseries=False)  # warm: imports, numba, LMI cache
start = time.perf_counter()
for _ in range(int(sys.argv[4])):
    run_scenario(scenario, sys.argv[3], progress=False, timeseries=False)  # as lean as a sweep sample
print((time.perf_counter() - start) / int(sys.argv[4]))
"""


def _plain_processes(count: int, runs: int, stop: float, tmp: Path) -> float:
    """Mean wall time (s) of one run when ``count`` plain processes run ``runs`` each at once."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    scenario = str(ROOT / "scenarios" / "robustness-s1.toml")
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _PLAIN_RUNS, scenario, repr(stop), str(tmp / f"plain{i}"), str(runs)],
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        for i in range(count)
    ]
    per_run = [float(proc.communicate()[0].strip().splitlines()[-1]) for proc in procs]
    return statistics.mean(per_run)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--stop", type=float, default=60.0, help="simulated seconds per sample")
    parser.add_argument("--ceiling-runs", type=int, default=32, help="runs per plain process for the ceiling")
    parser.add_argument("--repeat", type=int, default=5, help="pairs of T1 and T2, in alternating order")
    args = parser.parse_args()
    prepared = prepare_sweep(
        ROOT / "scenarios" / "robustness-s1.toml",
        params=[],
        samples=args.samples,
        overrides=[f"simulation.stop={args.stop!r}"],
    )
    # untimed: what the first cluster of a process does once (import distributed, start the
    # forkserver its workers are forked from), so that T1 and T2 both find it done
    close_client(open_client(jobs=1, scheduler=None))
    pairs = []
    lines: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="sweep-bench-") as tmp:
        for repetition in range(args.repeat):
            order = (1, 2) if repetition % 2 == 0 else (2, 1)
            walls = {}
            for jobs in order:
                walls[jobs], journal = _campaign(prepared, Path(tmp) / f"r{repetition}-j{jobs}", jobs)
                lines += journal
            pairs.append((walls[1], walls[2]))
        alone = _plain_processes(1, args.ceiling_runs, args.stop, Path(tmp))
        together = _plain_processes(2, args.ceiling_runs, args.stop, Path(tmp))
    stepping = [line["timing"]["stepping_s"] for line in lines]
    outside = [line["timing"]["task_s"] - line["timing"]["warm_up_s"] - line["timing"]["stepping_s"] for line in lines]
    ratio = [o / s for o, s in zip(outside, stepping, strict=True)]
    print(f"campaign: {args.samples} samples of {args.stop:g} s (robustness-s1), lean samples")
    print(
        f"per sample: stepping {statistics.median(stepping):.3f} s, outside the stepping "
        f"{statistics.median(outside):.3f} s (median over {len(stepping)} runs)"
    )
    print(f"per sample: outside / stepping = {statistics.median(ratio):.3f} (median; target < 0.10)")
    efficiencies = []
    for repetition, (t1, t2) in enumerate(pairs):
        efficiencies.append(t1 / (2 * t2))
        first = "T1" if repetition % 2 == 0 else "T2"
        print(
            f"pair {repetition + 1} ({first} first): T1 (1 worker) = {t1:.1f} s, T2 (2 workers) = {t2:.1f} s, "
            f"T1/(2 T2) = {efficiencies[-1]:.3f}"
        )
    t2_median = statistics.median(t2 for _, t2 in pairs)
    print(
        f"the 256-sample campaign on 2 workers: about 256 x T2 / {args.samples} = "
        f"{256 * t2_median / args.samples / 60:.1f} min"
    )
    efficiency = statistics.median(efficiencies)
    ceiling = alone / together
    print(
        f"machine ceiling: one plain process {alone:.3f} s per run alone, {together:.3f} s with two at once: "
        f"{ceiling:.3f}; the sweep's efficiency / ceiling = {efficiency / ceiling:.3f}"
    )
    print(f"parallel efficiency T1/(2 T2) = {efficiency:.3f} (median of {len(pairs)} pairs; target >= 0.85)")


if __name__ == "__main__":
    main()
