"""The runner against a job that misbehaves on purpose: it writes into the runner's channels,
or leaves processes behind in a session of their own.

Before: bytes written into the reply pipe raised JSONDecodeError out of :meth:`Runner.run`
(a traceback for ``cosim run``, a "lost worker" in a sweep), writes into the progress cell's
memfd made up its step counter, and a process that forked and called ``setsid`` outlived
the child (the watchdog kills the child's process group only).
"""

from __future__ import annotations

import time

from cosim.runner import Runner

JOBS = "tests.fixtures.runner_jobs"


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _gone_within(pid: int, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.02)
    return not _alive(pid)


def test_the_channels_are_out_of_reach_high_descriptors_and_no_cell_descriptor():
    with Runner() as runner:
        found = runner.run(f"{JOBS}:descriptors").value
    pipes = {int(fd) for fd, target in found.items() if target.startswith("pipe:")}
    assert len(pipes) == 2 and min(pipes) >= 10  # request and reply, moved up from 3 and 4
    assert not any("memfd:" in target for target in found.values())  # the cell is mapped, its fd closed


def test_bytes_written_into_the_channel_are_a_corrupt_failure_with_the_steps_as_they_were():
    with Runner() as runner:
        result = runner.run(f"{JOBS}:write_into_descriptors", 30.0, stall_timeout=60)
        assert not result.ok
        failure = result.failure
        assert failure.kind == "corrupt" and failure.signal == "SIGKILL"
        assert "not a message" in failure.message and "on the runner's channel" in failure.message
        assert failure.stage == "simulation"
        assert failure.last_step is not None and 5 <= failure.last_step < 3000  # the cell is intact
        assert failure.wall_time_s < 20  # cut at once, not at the end of the job's 30 s
        again = runner.run(f"{JOBS}:echo", 1)  # a new child takes the next job
        assert again.ok and again.pid != result.pid


def test_a_daemon_the_job_left_is_ended_and_named(tmp_path):
    pid_file = str(tmp_path / "daemon.pid")
    with Runner() as runner:
        result = runner.run(f"{JOBS}:daemonize", pid_file)
        daemon = int(open(pid_file).read())
        assert result.ok
        assert [s["pid"] for s in result.stray_processes] == [daemon]
        assert _gone_within(daemon, 2)
        assert runner.run(f"{JOBS}:echo", 2).pid == result.pid  # the child itself lives on


def test_a_daemon_of_a_child_that_crashed_is_ended_by_its_tag(tmp_path):
    pid_file = str(tmp_path / "daemon.pid")
    with Runner() as runner:
        result = runner.run(f"{JOBS}:daemonize_and_crash", pid_file)
    daemon = int(open(pid_file).read())
    assert result.failure.kind == "crash" and result.failure.signal == "SIGSEGV"
    assert [s["pid"] for s in result.failure.stray_processes] == [daemon]
    assert _gone_within(daemon, 2)


def test_a_daemon_started_after_the_job_does_not_survive_the_runners_close(tmp_path):
    pid_file = tmp_path / "daemon.pid"
    runner = Runner()
    assert runner.run(f"{JOBS}:daemonize_later", str(pid_file)).ok
    deadline = time.monotonic() + 10
    while not pid_file.exists():
        assert time.monotonic() < deadline
        time.sleep(0.02)
    daemon = int(pid_file.read_text())
    assert _alive(daemon)
    runner.close()
    assert _gone_within(daemon, 2)
