"""cosim sweep end to end on the faulty test FMU (tests/fixtures/faults): isolation, resume, determinism.

Each sweep is a few samples of a 0.3-1 s scenario at h = 0.01 s on a 2-worker Dask
LocalCluster; the faults come from the FMU's own ``fault_mode`` parameter, swept or set.
The CLI runs in this process (:func:`cosim.cli.parser.main`, the entry point ``python -m cosim``
calls), so each sweep does not import the tool again; the kill -9 case runs it in a
subprocess, which it kills.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
SLOW = [
    "--set",
    "plant.parameters.fault_mode=11",
    "--set",
    "plant.parameters.fault_time=0.0",
    "--set",
    "plant.parameters.slow_ms=15.0",
]  # ~1.5 s of wall time per 1 s sample


def cosim(*args: str) -> subprocess.CompletedProcess:
    """``cosim ARGS`` in this process: its exit code and what it printed."""
    import contextlib
    import io

    from cosim.cli.parser import main

    out, err = io.StringIO(), io.StringIO()
    # the CLI makes SIGTERM and SIGHUP unwind its sweep: this process's own handlers come back
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGTERM, signal.SIGHUP)}
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(args))
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    return subprocess.CompletedProcess(["cosim", *args], code, out.getvalue(), err.getvalue())


def frame(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "summary.csv")


def folder_bytes(out: Path) -> dict[str, str]:
    return {
        str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted((out / "runs").rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def scenario(faulty_fmu_path, faulty_scenario):
    return faulty_scenario(faulty_fmu_path, stop=1.0, step=0.01)


def test_a_crash_and_a_hang_cost_their_own_samples_only(scenario, tmp_path):
    out = tmp_path / "sweep"
    timeout = 6.0
    args = [
        "sweep",
        str(scenario),
        "-o",
        str(out),
        "--design",
        "grid",
        "--param",
        "plant.parameters.fault_mode=[0, 1, 3]",
        "--param",
        "reference.offset=[0.0, 0.01]",
        "--set",
        "plant.parameters.fault_time=0.5",
        "--jobs",
        "2",
        "--timeout",
        str(timeout),
    ]
    result = cosim(*args)
    assert result.returncode == 3, result.stderr
    table = frame(out)
    assert len(table) == 6
    # not a terminal: no progress at all on stderr; the end says how it went, on stdout
    assert "samples" not in result.stderr and not [x for x in result.stdout.splitlines() if x.startswith("sample ")]
    assert "| samples | completed | failed | converged |" in result.stdout
    assert "| 6 | 2 | 4 |" in result.stdout and "Worst case: sample " in result.stdout
    assert result.stdout.count("failed: sample ") == 4 and "SIGSEGV" in result.stdout
    by_mode = {mode: table[table["plant.parameters.fault_mode"] == mode] for mode in (0, 1, 3)}
    assert (by_mode[0]["status"] == "completed").all()
    assert by_mode[0]["rmse_e_d"].notna().all()
    crash = by_mode[1]
    assert (crash["status"] == "failed").all() and (crash["failure_kind"] == "crash").all()
    assert (crash["failure_signal"] == "SIGSEGV").all() and (crash["failure_signal_number"] == 11).all()
    assert (crash["failure_stage"] == "simulation").all() and (crash["failure_last_time"] == 0.49).all()
    assert crash["failure_log_tail"].str.contains("SIGSEGV in fmi2DoStep").all()
    # The stall timeout is cut to --timeout (6 s), and it counts from the last progress, the
    # timeout from the sample's start: the timeout is always reached first. A "hang" here
    # would be a watchdog that misclassifies (the stall watchdog: tests/runner/test_runner.py).
    hang = by_mode[3]
    assert (hang["status"] == "failed").all() and (hang["failure_kind"] == "timeout").all()
    assert (hang["failure_stage"] == "simulation").all() and (hang["failure_last_time"] == 0.49).all()
    journal = [json.loads(line) for line in (out / "journal.jsonl").read_text().splitlines()]
    assert sorted(line["failure"]["kind"] for line in journal if line["failure"]) == ["crash"] * 2 + ["timeout"] * 2
    for line in journal:
        if line["failure"] and line["failure"]["kind"] == "timeout":
            assert line["timing"]["run_s"] < timeout + 5.0  # the sample's own wall time, killed
    for key in crash["key"]:  # the run folder the parent finished for the dead child
        metadata = json.loads((out / "runs" / key / "metadata.json").read_text())
        assert metadata["status"] == "crashed" and metadata["failure"]["signal"] == "SIGSEGV"
    for key in hang["key"]:
        metadata = json.loads((out / "runs" / key / "metadata.json").read_text())
        assert metadata["status"] == "timed out" and metadata["failure"]["signal"] == "SIGKILL"

    before = folder_bytes(out)
    again = cosim(*args, "--retry-failed")
    assert again.returncode == 3, again.stderr
    assert "4 run now" in again.stdout
    after = folder_bytes(out)
    for key in by_mode[0]["key"]:  # completed samples are not run again: their folders are untouched
        assert {k: v for k, v in after.items() if k.startswith(f"runs/{key}")} == {
            k: v for k, v in before.items() if k.startswith(f"runs/{key}")
        }
    assert frame(out).drop(columns="failure_log_tail").equals(table.drop(columns="failure_log_tail"))


def test_jobs_1_and_jobs_2_and_a_second_run_give_the_identical_table(scenario, tmp_path):
    common = [
        "--param",
        "reference.offset=uniform(-0.05, 0.05)",
        "--param",
        "controller.R=uniform(0.5, 2.0)",
        "--samples",
        "4",
        "--seed",
        "7",
        "--timeseries",
        "all",
        "-q",
    ]
    outs = [tmp_path / "one", tmp_path / "two"]
    for out, jobs in zip(outs, ("1", "2"), strict=True):
        result = cosim("sweep", str(scenario), "-o", str(out), "--jobs", jobs, *common)
        assert result.returncode == 0, result.stderr
    tables = [(out / "summary.csv").read_bytes() for out in outs]
    assert tables[0] == tables[1]
    table = frame(outs[0])
    assert (table["status"] == "completed").all() and len(table) == 4
    assert table["rmse_e_d"].nunique() == 4  # the samples differ
    for key in table["key"]:  # a sample run again gives a bit-identical timeseries
        series = [(out / "runs" / key / "timeseries.csv").read_bytes() for out in outs]
        assert series[0] == series[1]
    # the second run with --jobs 2: lean samples (--timeseries none, the default) write no
    # CSV at all, and their table, metrics from the rows in memory, is that of the streamed runs
    lean = tmp_path / "lean"
    result = cosim("sweep", str(scenario), "-o", str(lean), "--jobs", "2", *common[:-3], "-q")
    assert result.returncode == 0, result.stderr
    assert (lean / "summary.csv").read_bytes() == tables[0]
    for key in table["key"]:  # a completed lean sample keeps no folder: its record is in the parts
        assert not (lean / "runs" / key).exists()
    assert sorted(pd.read_parquet(lean / "records" / "part-00000.parquet")["key"]) == sorted(table["key"])


def test_kill_9_of_the_cli_then_a_rerun_completes_only_the_missing_samples(scenario, tmp_path):
    out = tmp_path / "sweep"
    args = [
        "sweep",
        str(scenario),
        "-o",
        str(out),
        "--param",
        "reference.offset=uniform(-0.05, 0.05)",
        "--samples",
        "6",
        "--jobs",
        "2",
        *SLOW,
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim", *args], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    journal = out / "journal.jsonl"
    descendants: dict[int, object] = {}
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline:
            for child in psutil.Process(proc.pid).children(recursive=True):
                descendants[child.pid] = child
            if journal.exists() and len(journal.read_text().splitlines()) >= 2:
                break
            time.sleep(0.2)
        else:
            pytest.fail("the sweep did not finish two samples in time")
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for child in descendants.values():  # the workers (and their children) this test started
            try:
                child.kill()
            except psutil.Error:
                pass
    done = {json.loads(line)["key"] for line in journal.read_text().splitlines() if line.strip().endswith("}")}
    assert 2 <= len(done) < 6
    before = journal.read_bytes()
    result = cosim(*args)
    assert result.returncode == 0, result.stderr
    assert f"{6 - len(done)} run now" in result.stdout
    table = frame(out)
    assert len(table) == 6 and (table["status"] == "completed").all()
    # the records of the samples done before the kill are kept as they were: the journal's
    # complete lines, now also in the records parts (a completed lean sample keeps no folder)
    kept = before[: before.rfind(b"\n") + 1]
    assert kept and journal.read_bytes().startswith(kept)
    parts = pd.concat([pd.read_parquet(p) for p in sorted((out / "records").glob("part-*.parquet"))])
    assert sorted(parts["key"]) == sorted(table["key"])
    assert not (out / "runs").is_dir() or not any((out / "runs").iterdir())


def test_a_worker_killed_mid_sweep_has_its_sample_rerun(scenario, tmp_path):
    from cosim.sweep import prepare_sweep, run_sweep

    prepared = prepare_sweep(
        scenario, params=["reference.offset=uniform(-0.05, 0.05)"], overrides=SLOW[1::2], samples=4, seed=3
    )
    state: dict = {}

    def on_client(client) -> None:
        state["client"] = client

    def on_record(line) -> None:
        if "killed" in state:
            return
        client = state["client"]
        busy = client.processing()
        pids = client.run(os.getpid)
        victim = next(address for address, keys in busy.items() if keys)
        state["killed"] = pids[victim]
        os.kill(pids[victim], signal.SIGKILL)

    outcome = run_sweep(prepared, tmp_path / "sweep", jobs=2, on_client=on_client, on_record=on_record)
    assert "killed" in state
    assert outcome.completed == 4 and outcome.failed == 0 and outcome.missing == 0 and outcome.exit_code == 0
    lines = (tmp_path / "sweep" / "journal.jsonl").read_text().splitlines()
    assert len(lines) == 4


def test_a_batch_streams_its_samples_and_a_rerun_after_its_worker_died_journals_each_once(scenario, tmp_path):
    """8 samples on 2 workers go out as tasks of [2, 1, 1, 1, 1, 1, 1] samples. Sample 0's
    record must arrive while its batch is still running (streamed, not at the batch's end);
    its worker is then killed, the batch runs again elsewhere, and sample 0's second
    record is not journaled again."""
    from cosim.sweep import prepare_sweep, run_sweep
    from cosim.sweep.engine import plan_batches

    assert plan_batches(8, 2) == [2, 1, 1, 1, 1, 1, 1]
    prepared = prepare_sweep(
        scenario, params=["reference.offset=uniform(-0.05, 0.05)"], overrides=SLOW[1::2], samples=8, seed=5
    )
    state: dict = {}

    def on_client(client) -> None:
        state["client"] = client

    def on_record(line) -> None:
        if line["index"] != 0 or "killed" in state:
            return
        client = state["client"]
        holders = [
            address for address, keys in client.processing().items() if any(k.startswith("samples-0-") for k in keys)
        ]
        state["batch_running"] = bool(holders)
        if holders:
            state["killed"] = client.run(os.getpid)[holders[0]]
            os.kill(state["killed"], signal.SIGKILL)

    outcome = run_sweep(prepared, tmp_path / "sweep", jobs=2, on_client=on_client, on_record=on_record)
    assert state.get("batch_running") is True, "sample 0 was journaled only once its batch had ended"
    assert "killed" in state
    assert outcome.completed == 8 and outcome.failed == 0 and outcome.missing == 0
    keys = [json.loads(line)["key"] for line in (tmp_path / "sweep" / "journal.jsonl").read_text().splitlines()]
    assert sorted(keys) == sorted(set(prepared.keys)) and len(keys) == 8


def test_a_sobol_campaign_through_the_cli_writes_the_indices_of_its_own_runs(scenario, tmp_path):
    out = tmp_path / "sobol"
    params = ["reference.offset=uniform(-0.05, 0.05)", "controller.R=uniform(0.5, 2.0)"]
    args = ["sweep", str(scenario), "-o", str(out), "--design", "sobol", "--samples", "2", "--jobs", "2", "-q"]
    for param in params:
        args += ["--param", param]
    result = cosim(*args)
    assert result.returncode == 0, result.stderr
    table = frame(out)
    d = len(params)
    assert len(table) == 2 * (d + 2) and (table["status"] == "completed").all()  # N (D + 2) runs
    assert {"sobol.csv", "sobol.md"} <= {p.name for p in out.iterdir()} and (out / "figures" / "sobol.png").is_file()
    # Saltelli's layout, group by group: A, AB_1 .. AB_D, B; the estimators written out here
    # (Saltelli 2010 for S1, Jansen 1999 for ST, both over the variance of A and B together,
    # on the outputs centred on their mean, as SALib centres them)
    y = table["u_max"].to_numpy().reshape(-1, d + 2)  # a metric of SOBOL_METRICS this 1 s run has
    y = y - y.mean()
    f_a, f_b = y[:, 0], y[:, -1]
    variance = np.var(np.r_[f_a, f_b])
    indices = pd.read_csv(out / "sobol.csv").set_index(["metric", "parameter"])
    for i, name in enumerate(p.split("=")[0] for p in params):
        f_ab = y[:, 1 + i]
        s1 = np.mean(f_b * (f_ab - f_a)) / variance
        st = 0.5 * np.mean((f_a - f_ab) ** 2) / variance
        assert indices.loc[("u_max", name), "S1"] == pytest.approx(s1, rel=1e-9, abs=1e-12)
        assert indices.loc[("u_max", name), "ST"] == pytest.approx(st, rel=1e-9, abs=1e-12)


def _free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _events_holding(client, keys: set[str]) -> int:
    """How many events the scheduler keeps, in any topic, that carry the record of one of
    ``keys`` (read on the scheduler: ``Client.get_events()`` of every topic fails on the
    scheduler's own events that hold a ``WorkerState``)."""

    def count(dask_scheduler, keys=frozenset(keys)) -> int:
        held = 0
        for topic in list(dask_scheduler._broker._topics.values()):
            for _, message in list(topic.events):
                if isinstance(message, dict):
                    record = message.get("record", message)
                    held += isinstance(record, dict) and record.get("key") in keys
        return held

    return client.run_on_scheduler(count)


def test_a_sweep_on_a_running_cluster_needs_no_shared_disk_and_leaves_the_scheduler_none_of_its_records(tmp_path):
    """The README's commands for other machines: ``dask scheduler``, ``dask worker ADDRESS
    --nthreads 1`` (two, each in its own folder with its own TMPDIR), then a sweep with
    ``--scheduler``. The client's folder (scenario, mapping, FMU) is deleted once the
    campaign is prepared, before any sample runs: the workers get everything through Dask.
    While the samples run, the scheduler holds their records as events; once the client
    has gone (and the scheduler's events cleanup delay, 1 s here, has passed), no topic
    keeps any of them (a long-lived scheduler serving many sweeps)."""
    import shutil

    from distributed import Client
    from faults.fixtures import MAPPING_FILE, build_faulty_fmu, write_faulty_scenario

    from cosim.sweep import prepare_sweep, run_sweep

    client_dir = tmp_path / "client"
    client_dir.mkdir()
    fmu = shutil.copy(build_faulty_fmu("none"), client_dir / "plant.fmu")
    mapping = shutil.copy(MAPPING_FILE, client_dir / "mapping.toml")
    scenario = write_faulty_scenario(Path(fmu), client_dir / "scenario.toml", stop=1.0, step=0.01)
    scenario.write_text(scenario.read_text().replace(str(MAPPING_FILE), str(mapping)))
    assert str(MAPPING_FILE) not in scenario.read_text()

    address = f"tcp://127.0.0.1:{_free_port()}"
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        "DASK_DISTRIBUTED__SCHEDULER__EVENTS_CLEANUP_DELAY": "1s",
    }
    dask = [str(Path(sys.executable).with_name("dask"))]
    processes = [
        subprocess.Popen(
            [*dask, "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1], "--no-dashboard"],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        for i in range(2):
            folder = tmp_path / f"worker{i}"
            (folder / "tmp").mkdir(parents=True)
            processes.append(
                subprocess.Popen(
                    [*dask, "worker", address, "--nthreads", "1", "--no-dashboard", "--local-directory", str(folder)],
                    cwd=folder,
                    env={**env, "TMPDIR": str(folder / "tmp")},
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        with Client(address, timeout=30) as observer:
            observer.wait_for_workers(2, timeout=60)
            prepared = prepare_sweep(
                scenario, params=["reference.offset=uniform(-0.05, 0.05)"], overrides=SLOW[1::2], samples=8, seed=3
            )
            shutil.rmtree(client_dir)  # nothing of the client's disk is left for a worker to read
            keys = set(prepared.keys)
            during: list[int] = []
            outcome = run_sweep(
                prepared,
                tmp_path / "sweep",
                scheduler=address,
                on_record=lambda line: during.append(_events_holding(observer, keys)),
            )
            assert outcome.completed == 8 and outcome.failed == 0 and outcome.missing == 0
            assert max(during) > 0  # the batched samples' records went through the scheduler
            for worker in (tmp_path / "worker0", tmp_path / "worker1"):
                assert list((worker / "tmp").glob("cosim-sweep-fmus-*/*.fmu")), worker  # each got its own copy
            deadline = time.monotonic() + 20
            while _events_holding(observer, keys) and time.monotonic() < deadline:
                time.sleep(0.25)
            assert _events_holding(observer, keys) == 0
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


def test_on_a_terminal_the_sweep_draws_one_bar_on_stderr(scenario, tmp_path):
    """``cosim sweep`` with stderr on a pty: the bar (k of N, failed so far) and the failed
    sample's line; stdout (a pipe) has the summary and the robustness table only."""
    import pty
    import select

    out = tmp_path / "sweep"
    master, slave = pty.openpty()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "120"}
    command = [sys.executable, "-m", "cosim", "sweep", str(scenario), "-o", str(out), "--design", "grid"]
    command += ["--param", "plant.parameters.fault_mode=[0, 1]", "--set", "plant.parameters.fault_time=0.2"]
    command += ["--set", "simulation.stop=0.3"]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=slave, env=env, cwd=tmp_path)
    os.close(slave)
    seen = b""
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if select.select([master], [], [], 0.5)[0]:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the child closed its end
                break
            if not chunk:
                break
            seen += chunk
        elif proc.poll() is not None:
            break
    stdout = proc.communicate(timeout=60)[0].decode()
    os.close(master)
    err = seen.decode("utf-8", "replace")
    assert proc.returncode == 3, (stdout, err)
    assert "2/2" in err and "1 failed" in err
    assert "failed: the FMU crashed (SIGSEGV)" in err  # the failed sample's line above the bar
    assert "| 2 | 1 | 1 |" in stdout and "2/2" not in stdout  # the bar is on stderr only
