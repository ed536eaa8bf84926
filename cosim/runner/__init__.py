"""Isolated runs: jobs executed in a reusable child process under a watchdog.

The contract
============

A :class:`Runner` owns at most one child process, started with :mod:`subprocess`
(``python -c "...cosim.runner.child.main(...)"``; not :mod:`multiprocessing`, whose children a
daemonic Dask worker may not have). :meth:`Runner.run` sends it one job, a handler
named ``"package.module:function"`` and a JSON payload, and returns a
:class:`JobResult`. It never raises for anything the job does.

What the child guarantees
-------------------------
- It runs one job at a time: ``value = handler(payload, context)``; ``context`` is a
  :class:`~cosim.runner.child.JobContext` (``stage``, ``progress``, ``note``,
  ``observer()``).
- Messages travel on dedicated pipes (JSON lines), never on its stdout/stderr, so
  what the job or an FMU prints cannot corrupt them; stdout and stderr go, merged, to
  the parent, which keeps their last :data:`LOG_TAIL_LINES` lines for the record. The
  pipes sit at high descriptor numbers (close-on-exec) and the progress cell is mapped
  with its descriptor closed, so code that writes to "its" descriptor 3 or 4 by mistake
  hits neither; what still reaches the channel and is no message ends the job (``corrupt``).
- It is the subreaper of every process its job starts (``PR_SET_CHILD_SUBREAPER``) and
  ends them all when the job ends, whatever session or process group they put
  themselves in; the job's record names them (``stray_processes``).
- Progress: every ``context.progress(k, t)`` (every master step, through
  ``context.observer()``) is written to a shared memory cell, exact to the step; a
  progress message follows at most every 0.2 s of wall time. Each ``stage`` call is
  a heartbeat too.
- A handler that raises (anything, SystemExit included) is reported as an error
  with its class, message, ``exit_code`` attribute and traceback; the child lives
  on and takes the next job.
- It exits as soon as its request pipe reaches end of file: the parent closed it, or
  died (``kill -9`` included). It runs in its own process group and session, so a
  terminal's Ctrl-C reaches the parent only, which decides.

What the parent records, by failure kind (:class:`JobFailure`)
--------------------------------------------------------------
``error``
    The handler raised. ``error_type``, ``error_module``, ``message``,
    ``exit_code``, ``traceback``, the stage, the last step and time. The child is kept.
``crash``
    The child died by itself: a signal (``signal`` = ``"SIGSEGV"``, ``"SIGABRT"``,
    ... and ``signal_number``) or an exit (``returncode``). ``stage``,
    ``last_step``, ``last_time``: where it was, exact to the step; ``log_tail``: the
    last lines it printed. The next job starts a new child.
``hang``
    No progress for ``stall_timeout`` seconds (default :data:`STALL_TIMEOUT`, 60 s;
    see its comment for why): the child's process group is killed (SIGKILL). Same
    fields as a crash.
``timeout``
    The job ran past ``timeout`` seconds: killed the same way.
``corrupt``
    A line on the reply channel is not a message (not JSON, no known ``type``, or
    16 MiB without a line end): something in the child, an FMU's code, wrote into the
    runner's channel. Killed the same way; ``message`` quotes what was read.

In every case ``notes`` holds what the job sent with ``context.note`` before it
ended, ``pid`` the child that ran it, and ``stray_processes`` the processes left
running that were ended (by the child after its job, or by the parent: every process
carrying the child's environment tag ``COSIM_RUNNER_TAG`` once the child is gone, a
crashed child's orphans included).

Lifetime
--------
A runner reuses its child across jobs (same pid) until it dies, then starts a new
one. :meth:`Runner.close`, the ``with`` block, garbage collection, interpreter exit
(:func:`shutdown_all` is registered with :mod:`atexit`) and
:func:`install_signal_handlers` (SIGTERM/SIGHUP raise SystemExit in the main
thread) all end the child: no process outlives the parent. The only folder a runner
creates is each child's own TMPDIR (``cosim-child-*`` in the parent's temporary
folder), removed when that child ends, however it ends (by the parent, or by the
child itself when the parent was killed with SIGKILL): an FMU extracted by a child
that crashed or was killed goes with it.

:func:`run_jobs` runs many jobs on a pool of runners, one per worker thread: a crash
costs only its own job.
"""

from cosim.runner.child import JobContext, ProgressObserver
from cosim.runner.parent import (
    LOG_TAIL_LINES,
    STALL_TIMEOUT,
    JobFailure,
    JobResult,
    Runner,
    install_signal_handlers,
    run_jobs,
    shutdown_all,
)

__all__ = [
    "LOG_TAIL_LINES",
    "STALL_TIMEOUT",
    "JobContext",
    "JobFailure",
    "JobResult",
    "ProgressObserver",
    "Runner",
    "install_signal_handlers",
    "run_jobs",
    "shutdown_all",
]
