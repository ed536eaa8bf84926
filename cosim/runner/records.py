"""What a runner job ends with: :class:`JobResult`, and :class:`JobFailure` when it did not return."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class JobFailure:
    """Why a job did not return a value; every field JSON-able.

    Attributes
    ----------
    kind : str
        ``"crash"`` (the child died: a signal such as SIGSEGV or SIGABRT, or an exit),
        ``"hang"`` (no progress for ``stall_timeout`` s: killed),
        ``"timeout"`` (the job ran past ``timeout`` s: killed),
        ``"error"`` (the handler raised; the child lives on),
        ``"corrupt"`` (something in the child, an FMU's code, wrote into the runner's
        channel what is not a message: killed, as a hang is) or
        ``"interrupted"`` (this process got KeyboardInterrupt or SystemExit while
        waiting: the child was killed and the exception re-raised, carrying this
        record as its ``job_failure`` attribute).
    message : str
        One line for a user, e.g. "the child crashed (SIGSEGV) during simulation at t = 1.0 s".
    stage : str
        The job's stage at the end (``"setup"``, ``"initialisation"``, ``"simulation"``, ...).
    last_step, last_time : int or None, float or None
        Step counter and simulated time (s) of the last progress report (exact: read
        from the shared progress cell, not from a rate-limited message).
    signal, signal_number, returncode : str, int, int or None
        For a crash, a hang and a timeout: the signal that ended the child (the
        watchdog's SIGKILL for the latter two) and its return code.
    error_type, error_module, exit_code, traceback : str, str, int, str or None
        For an error: the exception's class, its module, its ``exit_code`` attribute
        (CosimError's 2 or 3) and the child's traceback.
    log_tail : tuple of str
        The last lines the child printed during the job (stdout and stderr merged: the
        FMU's log, Python warnings, a C library's abort message).
    notes : dict
        Facts the job sent with ``context.note(...)`` before it failed.
    wall_time_s : float
    pid : int or None
        The child that ran the job.
    stray_processes : tuple of dict
        Processes the job left running, ended with it (``{"pid", "name"}``): started by
        its code (an FMU that forked) and outliving it, whatever session they put
        themselves in.
    """

    kind: str
    message: str
    stage: str | None = None
    last_step: int | None = None
    last_time: float | None = None
    signal: str | None = None
    signal_number: int | None = None
    returncode: int | None = None
    error_type: str | None = None
    error_module: str | None = None
    exit_code: int | None = None
    traceback: str | None = None
    log_tail: tuple[str, ...] = ()
    notes: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    pid: int | None = None
    stray_processes: tuple[dict[str, Any], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {name: (list(v) if isinstance(v, tuple) else v) for name, v in self.__dict__.items()}


@dataclass(frozen=True)
class JobResult:
    """The outcome of one job: ``ok`` with its ``value``, or a ``failure`` record.

    ``stray_processes``: the processes the job left running, ended with it (as
    :attr:`JobFailure.stray_processes`).
    """

    ok: bool
    value: Any = None
    failure: JobFailure | None = None
    notes: dict = field(default_factory=dict)
    log_tail: tuple[str, ...] = ()
    wall_time_s: float = 0.0
    pid: int | None = None
    stray_processes: tuple[dict[str, Any], ...] = ()
