"""The isolated runner with fake jobs: crashes, aborts, hangs, errors, reuse, signals to the parent."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from cosim.runner import Runner, run_jobs

JOBS = "tests.fixtures.runner_jobs"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for our purpose (its parent has not reaped it yet)
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_child_is_reused_across_successful_jobs_and_errors():
    with Runner() as runner:
        first = runner.run(f"{JOBS}:echo", {"a": [1, 2.5]})
        assert first.ok and first.value["payload"] == {"a": [1, 2.5]}
        assert first.notes == {"seen": {"a": [1, 2.5]}}
        error = runner.run(f"{JOBS}:raises")
        second = runner.run(f"{JOBS}:echo", 3)
        assert second.ok and second.value["pid"] == first.value["pid"] == error.pid == runner.pid
        assert first.pid != os.getpid()
    failure = error.failure
    assert not error.ok and failure.kind == "error"
    assert failure.error_type == "ZeroDivisionError" and failure.stage == "setup"
    assert "the controller divided by zero" in failure.message and "ZeroDivisionError" in failure.traceback


def test_the_parent_prepares_after_the_spawn_and_before_the_child_gets_a_job():
    # the project's runs prepare by building the C libraries (cosim.loop.compiled.ensure_kernels_built):
    # a child that built them itself would spend its first job compiling; the child is spawned
    # first, so that its start overlaps the parent's check
    events = []
    runner = Runner(prepare=lambda: events.append(("prepared", runner.pid is not None)))
    with runner:
        runner.start()
        events.append(("started", runner.pid is not None))
        assert runner.run(f"{JOBS}:modules_loaded", []).ok
        events.append(("job done", True))
    assert events == [("prepared", True), ("started", True), ("job done", True)]


def test_a_failed_preparation_ends_the_child_and_is_raised():
    def prepare():
        raise RuntimeError("no compiler")

    runner = Runner(prepare=prepare)
    with runner, pytest.raises(RuntimeError, match="no compiler"):
        runner.start()
    assert runner.pid is None


def test_a_started_runner_preloads_its_modules_before_the_first_job():
    # what `cosim run` uses to overlap the child's imports with loading the scenario;
    # a module that cannot be imported is the job's business, not the start's
    with Runner(preload=("wave", "no_such_module_for_the_preload")) as runner:
        runner.start()
        pid = runner.pid
        result = runner.run(f"{JOBS}:modules_loaded", ["wave", "tabnanny"])
        assert result.ok and result.pid == pid  # the child started early ran the job
        assert result.value == {"loaded": {"wave": True, "tabnanny": False}, "env": None}  # not passed on
    with Runner() as plain:
        assert plain.run(f"{JOBS}:modules_loaded", ["wave"]).value["loaded"] == {"wave": False}


def test_stdout_of_the_job_does_not_corrupt_the_channel_and_is_kept_as_log_tail():
    with Runner() as runner:
        result = runner.run(f"{JOBS}:steps", {"n": 100, "h": 0.01})
    assert result.ok
    assert result.log_tail[-1] == "step 99" and len(result.log_tail) == 40


def test_segfault_is_a_crash_record_located_to_the_step_and_the_child_is_replaced():
    with Runner() as runner:
        before = runner.run(f"{JOBS}:echo", 0)
        crash = runner.run(f"{JOBS}:segfault", {"steps": 5})
        after = runner.run(f"{JOBS}:echo", 0)
    f = crash.failure
    assert not crash.ok and f.kind == "crash"
    assert f.signal == "SIGSEGV" and f.signal_number == signal.SIGSEGV and f.returncode == -signal.SIGSEGV
    assert f.stage == "simulation" and f.last_step == 4 and f.last_time == 2.0
    assert "about to read address 0" in f.log_tail
    assert f.message == "the child process crashed (SIGSEGV) during simulation at t = 2.0 s"
    assert crash.pid == before.value["pid"] and after.ok and after.value["pid"] != crash.pid
    assert not _alive(crash.pid)


def test_abort_and_exit_are_crashes():
    with Runner() as runner:
        aborted = runner.run(f"{JOBS}:abort")
        exited = runner.run(f"{JOBS}:exit_code", 7)
    assert aborted.failure.kind == "crash" and aborted.failure.signal == "SIGABRT"
    assert aborted.failure.stage == "setup" and aborted.failure.last_time is None
    assert "fatal: the FMU called abort()" in aborted.failure.log_tail
    assert exited.failure.kind == "crash" and exited.failure.returncode == 7 and exited.failure.signal is None


def test_watchdog_kills_a_busy_hang_at_the_stall_timeout():
    with Runner(stall_timeout=1.0) as runner:
        start = time.monotonic()
        hung = runner.run(f"{JOBS}:busy_hang")
        elapsed = time.monotonic() - start
        assert runner.pid is None  # killed, not reused
    f = hung.failure
    assert f.kind == "hang" and f.signal == "SIGKILL" and f.stage == "simulation" and f.last_time == 0.7
    assert 1.0 <= elapsed < 1.0 + 3.0
    assert not _alive(hung.pid)


def test_total_timeout_cuts_a_job_that_still_makes_progress():
    with Runner(stall_timeout=1.0) as runner:
        start = time.monotonic()
        slow = runner.run(f"{JOBS}:slow_progress", {"seconds": 30}, timeout=1.5)
        elapsed = time.monotonic() - start
        quick = runner.run(f"{JOBS}:slow_progress", {"seconds": 0.3}, timeout=20)
    assert slow.failure.kind == "timeout" and 1.5 <= elapsed < 4.5
    assert slow.failure.last_step is not None and slow.failure.last_step >= 3
    assert quick.ok and quick.value >= 2  # slow but steady progress is not a hang


def test_killing_a_hang_kills_its_process_group(tmp_path):
    pid_file = tmp_path / "grandchild.pid"
    with Runner(stall_timeout=1.5) as runner:
        hung = runner.run(f"{JOBS}:spawn_grandchild_and_hang", str(pid_file))
    assert hung.failure.kind == "hang"
    grandchild = int(pid_file.read_text())
    deadline = time.monotonic() + 3
    while _alive(grandchild) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(grandchild)


def test_pool_one_crash_costs_only_its_own_job():
    jobs = [(f"{JOBS}:echo", i) for i in range(3)] + [(f"{JOBS}:segfault", {})] + [(f"{JOBS}:echo", i) for i in (3, 4)]
    results = dict(run_jobs(jobs, workers=2))
    assert sorted(results) == list(range(6))
    assert results[3].failure.kind == "crash" and results[3].failure.signal == "SIGSEGV"
    assert all(
        results[i].ok and results[i].value["payload"] == p
        for i, p in zip((0, 1, 2, 4, 5), (0, 1, 2, 3, 4), strict=True)
    )


_PARENT_SCRIPT = textwrap.dedent("""
    import sys
    from cosim.runner import Runner, install_signal_handlers
    install_signal_handlers()
    runner = Runner()
    try:
        # the first job reports the child's pid, the second hangs until the parent is ended
        print(runner.run("tests.fixtures.runner_jobs:echo", 0).value["pid"], flush=True)
        runner.run("tests.fixtures.runner_jobs:busy_hang")
    finally:
        runner.close()
""")


@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])
def test_ending_the_parent_leaves_no_child_alive(how):
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    parent = subprocess.Popen(
        [sys.executable, "-c", _PARENT_SCRIPT], stdout=subprocess.PIPE, env=env, cwd=root, text=True
    )
    child = int(parent.stdout.readline())
    assert _alive(child)
    time.sleep(0.5)  # the child is in the busy loop now
    parent.send_signal(how)
    parent.wait(timeout=10)
    deadline = time.monotonic() + 5
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(child)
    if how != signal.SIGKILL:
        assert parent.returncode in (128 + how, 1, -how)


class _SlowStream:
    """An echo stream that takes its time: the log reader falls behind the reply channel."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def write(self, text: str) -> None:
        time.sleep(0.0005)
        self.lines.append(text)

    def flush(self) -> None:
        pass


def test_log_tail_holds_what_a_job_printed_up_to_its_return_even_when_the_log_reader_lags():
    # the log and the replies are separate pipes: the "done" reply must not overtake the
    # job's last lines, nor leave them for the next job's record
    echo = _SlowStream()
    with Runner(echo_log=echo) as runner:
        for _ in range(2):
            result = runner.run(f"{JOBS}:prints_unflushed", {"n": 300})
            assert result.ok
            assert result.log_tail[-2:] == ("line 299", "from C, unflushed")
            assert "line 0" not in result.log_tail  # the tail keeps the last 40 lines, of this job only
    assert "line 299" in echo.lines


def test_the_childs_environment_can_be_changed_and_a_variable_removed(monkeypatch):
    from cosim.sweep.engine import SAMPLE_ENVIRONMENT

    monkeypatch.setenv("COSIM_TEST_REMOVED", "from the parent")
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")  # what a Dask nanny gives its worker
    names = ["COSIM_TEST_REMOVED", "COSIM_TEST_ADDED", "MALLOC_TRIM_THRESHOLD_", "COSIM_TEST_KEPT"]
    monkeypatch.setenv("COSIM_TEST_KEPT", "kept")
    with Runner(environment={"COSIM_TEST_REMOVED": None, "COSIM_TEST_ADDED": "1"}) as runner:
        seen = runner.run(f"{JOBS}:environment", names).value
    assert seen == {
        "COSIM_TEST_REMOVED": None,
        "COSIM_TEST_ADDED": "1",
        "MALLOC_TRIM_THRESHOLD_": "65536",
        "COSIM_TEST_KEPT": "kept",
    }
    # a sweep sample's child runs with the allocator cosim run has, not the Dask worker's
    with Runner(environment=SAMPLE_ENVIRONMENT) as runner:
        assert runner.run(f"{JOBS}:environment", names).value["MALLOC_TRIM_THRESHOLD_"] is None
