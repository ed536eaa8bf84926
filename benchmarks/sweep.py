"""Sweep benchmarks: the parallel efficiency, the campaigns of the issue, the bookkeeping.

``--mode efficiency`` (default): the cost of a sweep sample outside the stepping, and
the parallel efficiency of 1 vs 2 workers. Runs the shipped campaign
``scenarios/robustness-s1.toml`` (``--samples`` samples, default 64, of ``--stop`` s,
default 60; lean samples: no figures, no report, no timeseries kept) into fresh
folders: on a LocalCluster of 1 worker (T1) and of 2 workers (T2), each wall time
measured around :func:`cosim.sweep.run_sweep` (cluster start, every sample, the
summary; not the sampling and validation before it). The pair is measured
``--repeat`` times (default 5), in alternating order, and each pair gives its own
efficiency T1 / (2 T2): the last line is their median. Per sample, from the journal:
``stepping`` is the master's loop from the first to the last step, ``outside`` is the
rest of the worker's task (the untimed first-job imports of a new child excluded):
their medians and ``outside / stepping`` (target < 0.10). The machine's own ceiling is
printed beside it: the same lean sample run ``--ceiling-runs`` times in one plain
process, then in two plain processes at once (no Dask, no child, no runner).

``--mode campaigns``: the issue's campaigns on 2 workers, each as a ratio to the
stepping cost it measures (a campaign's wall time over its samples' median stepping
time times the samples per worker):

- ``hardware-s1`` with robustness-s1's +-20 % plant parameters (``--hardware-samples``,
  default 256), and the same campaign with the ideal actuator (``--unset hardware``):
  their ratio is the last but one line (target <= 1.5);
- ``robustness-s1`` (``--robustness-samples``, default 1000): its wall time is the
  last line (target <= 45 s on this machine's 2 cores, 76.6 s before).

``--mode bookkeeping``: the journal, summary and report paths of a
``--records``-sample campaign (default 100 000), fed with the records of a few real
samples (a small campaign run first) repeated with new keys: the time per sample of
journaling them (:meth:`cosim.sweep.store.SweepStore.record`, its parts), of the
summary rebuilt from them (summary.csv and summary.parquet), of ``cosim report`` on
the folder, and the disk used per sample.

This machine is shared: its load drifts within tens of seconds, so the numbers are
printed with their spread where there is one, and a pair interleaves its two runs.

    .venv/bin/python benchmarks/sweep.py [--mode efficiency|campaigns|bookkeeping] [options]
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
from cosim.run.scenario_run import RunOptions
lean = RunOptions(timeseries=False)
run_scenario(scenario, sys.argv[3], progress=False, options=lean)  # warm: imports, the C libraries, LMI cache
start = time.perf_counter()
for _ in range(int(sys.argv[4])):
    run_scenario(scenario, sys.argv[3], progress=False, options=lean)  # as lean as a sweep sample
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


#: robustness-s1.toml's [sweep.parameters]: +-20 % around plant.md, and a seed per sample
PLANT_SPREAD = [
    "plant.parameters.Mc=uniform(14.432, 21.648)",
    "plant.parameters.Mp=uniform(3.248, 4.872)",
    "plant.parameters.lg=uniform(0.16, 0.24)",
    "plant.parameters.Ir=uniform(0.112, 0.168)",
    "plant.parameters.eta_c=uniform(35.872, 53.808)",
    "plant.parameters.eta_p=uniform(0.0012, 0.0018)",
]


def _per_sample(lines: list[dict]) -> tuple[float, float]:
    """Median stepping and median task time (s) of a campaign's samples."""
    stepping = [line["timing"]["stepping_s"] for line in lines if line["timing"].get("stepping_s")]
    task = [line["timing"]["task_s"] - line["timing"].get("warm_up_s", 0.0) for line in lines if line["timing"]]
    return statistics.median(stepping), statistics.median(task)


def campaigns(args: argparse.Namespace) -> None:
    """The issue's campaigns on 2 workers (module docstring)."""
    jobs = 2
    close_client(open_client(jobs=1, scheduler=None))  # untimed: a process's first cluster
    hardware = prepare_sweep(
        ROOT / "scenarios" / "hardware-s1.toml",
        params=PLANT_SPREAD,
        samples=args.hardware_samples,
        seed=2025,
        overrides=[f"simulation.stop={args.stop!r}", "output.figures=false", "output.report=false"],
    )
    ideal = prepare_sweep(
        ROOT / "scenarios" / "hardware-s1.toml",
        params=PLANT_SPREAD,
        samples=args.hardware_samples,
        seed=2025,
        overrides=[f"simulation.stop={args.stop!r}", "output.figures=false", "output.report=false"],
        unset=["hardware"],
    )
    robustness = prepare_sweep(
        ROOT / "scenarios" / "robustness-s1.toml",
        params=[],
        samples=args.robustness_samples,
        overrides=[f"simulation.stop={args.stop!r}"],
    )
    results = {}
    with tempfile.TemporaryDirectory(prefix="sweep-bench-") as tmp:
        for name, prepared in (("hardware", hardware), ("ideal", ideal), ("robustness", robustness)):
            wall, lines = _campaign(prepared, Path(tmp) / name, jobs)
            stepping, task = _per_sample(lines)
            results[name] = (wall, stepping, task, len(lines))
    for name, (wall, stepping, task, n) in results.items():
        floor = n * stepping / jobs
        print(
            f"{name}: {n} samples of {args.stop:g} s on {jobs} workers in {wall:.1f} s; per sample: stepping "
            f"{stepping:.3f} s, the worker's whole task {task:.3f} s (medians); wall / (samples x stepping / "
            f"workers) = {wall / floor:.2f}"
        )
    ratio = results["hardware"][0] / results["ideal"][0]
    print(f"hardware-s1 campaign / the same with the ideal actuator: {ratio:.2f} (target <= 1.5)")
    wall = results["robustness"][0]
    print(
        f"robustness-s1, {results['robustness'][3]} samples on {jobs} workers: {wall:.1f} s "
        f"(target <= 45 s for 1000; 76.6 s before)"
    )


def bookkeeping(args: argparse.Namespace) -> None:
    """The journal, summary and report paths of a large campaign (module docstring)."""
    import hashlib
    import shutil

    import pandas as pd

    from cosim.cli.parser import main as cosim_main
    from cosim.sweep.campaign import sweep_document
    from cosim.sweep.store import SweepStore

    real = prepare_sweep(
        ROOT / "scenarios" / "robustness-s1.toml", params=[], samples=8, overrides=["simulation.stop=2.0"]
    )
    with tempfile.TemporaryDirectory(prefix="sweep-bench-") as tmp:
        _, lines = _campaign(real, Path(tmp) / "real", 2)
        samples = real.sample_rows()
        rows = []
        records = []
        for i in range(args.records):
            key = hashlib.sha256(str(i).encode()).hexdigest()[:16]
            rows.append({**samples[i % len(samples)], "index": i, "key": key})
            line = lines[i % len(lines)]
            records.append({**{k: v for k, v in line.items() if k != "files"}, "index": i, "key": key})
        out = Path(tmp) / "big"
        store = SweepStore(out)
        document = sweep_document(real, package_versions={})
        document["spec"]["runs"] = args.records
        store.open(document)
        store.write_samples(rows)
        start = time.perf_counter()
        for record in records:
            store.record(record)
        store.close()
        journal_s = time.perf_counter() - start
        shutil.copy(Path(tmp) / "real" / "provenance.json", out / "provenance.json")
        start = time.perf_counter()
        frame = SweepStore(out).rebuild_summary(rows)
        summary_s = time.perf_counter() - start
        assert len(frame) == args.records and (frame["status"] == "completed").all()
        start = time.perf_counter()
        code = cosim_main(["report", str(out)])
        report_s = time.perf_counter() - start
        if code != 0:
            raise SystemExit(f"cosim report {out} failed ({code})")
        disk = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
        files = sum(1 for p in out.rglob("*") if p.is_file())
        done = len(pd.read_parquet(out / "summary.parquet"))
    n = args.records
    print(f"bookkeeping of a {n}-sample campaign, fed with the records of {len(lines)} real samples:")
    print(f"journal and records parts: {journal_s:.1f} s ({1e6 * journal_s / n:.0f} us per sample)")
    print(
        f"summary rebuilt (summary.csv, summary.parquet, {done} rows): {summary_s:.1f} s "
        f"({1e6 * summary_s / n:.0f} us per sample)"
    )
    print(f"cosim report on the folder: {report_s:.1f} s ({1e6 * report_s / n:.0f} us per sample)")
    print(f"disk: {disk / 2**20:.1f} MiB in {files} files ({disk / n:.0f} bytes per sample)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("efficiency", "campaigns", "bookkeeping"), default="efficiency")
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--stop", type=float, default=60.0, help="simulated seconds per sample")
    parser.add_argument("--ceiling-runs", type=int, default=32, help="runs per plain process for the ceiling")
    parser.add_argument("--repeat", type=int, default=5, help="pairs of T1 and T2, in alternating order")
    parser.add_argument("--hardware-samples", type=int, default=256, help="campaigns: the hardware-s1 campaign's")
    parser.add_argument("--robustness-samples", type=int, default=1000, help="campaigns: robustness-s1's")
    parser.add_argument("--records", type=int, default=100_000, help="bookkeeping: the campaign's samples")
    args = parser.parse_args()
    if args.mode == "campaigns":
        campaigns(args)
        return
    if args.mode == "bookkeeping":
        bookkeeping(args)
        return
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
