"""A short open-loop probe of a plant FMU: its mapped response to a small force pulse.

:func:`probe_fmu` runs the FMU twice from its initial state (the mapping's parameters,
the initial state among them, set before initialisation), once with the actuator
force ``u = +force`` and once with ``u = -force`` held over a few communication steps,
the disturbance inputs at 0, and returns both trajectories of the mapped outputs in
SI. It needs nothing but stepping, so it works for any interface, Co-Simulation
only included: the mapping's plausibility check (:mod:`cosim.run.plausibility`)
compares half their difference with the controller's design model where the FMU
cannot be linearised.

Each run has a process of its own
---------------------------------
The probe executes the FMU's code before the run does, so that code must not be able
to take the caller with it: on a POSIX system each of the two runs is made in a
forked child process (one FMU instance per process, as in the run), which sends its
trajectory back through a pipe and ends without freeing its instance (the process's
end frees everything: an FMU that crashes in ``FreeInstance`` does so at the end of
its run, not in the probe). A child that crashes, or does not finish within
:data:`PROBE_TIMEOUT_S`, is a :class:`cosim.errors.FmuError` of the probe (the child
is killed; it is also killed when its parent dies). Where ``fork`` is not available the
runs are made in this process, each instance freed before the next.
"""

from __future__ import annotations

import ctypes
import faulthandler
import math
import os
import pickle
import select
import shutil
import signal
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import numpy as np

from cosim.errors import FmuError, MappingError, PlantSetupError, SimulationError
from cosim.fmi.extraction import extract_fmu
from cosim.fmi.mapping import PlantMapping
from cosim.fmi.plant import FmuPlant

__all__ = ["PROBE_TIMEOUT_S", "probe_fmu"]

#: How long (s) one probe run may take in its child process before it is killed.
PROBE_TIMEOUT_S = 60.0
#: ``prctl(PR_SET_PDEATHSIG, ...)``: the child gets this signal when its parent dies.
_PR_SET_PDEATHSIG = 1


def probe_fmu(
    fmu_path: str | Path,
    mapping: PlantMapping,
    *,
    force: float,
    step: float,
    n_steps: int,
    start_time: float = 0.0,
    interface: Literal["auto", "cs", "me"] = "auto",
    timeout: float = PROBE_TIMEOUT_S,
) -> np.ndarray:
    """The mapped outputs of two short runs with ``u = +force`` and ``u = -force``.

    Parameters
    ----------
    fmu_path : str or Path
        The plant FMU.
    mapping : PlantMapping
        Its mapping (parameters and initial state included).
    force : float, keyword-only
        The pulse's amplitude (N, SI), finite and > 0.
    step : float, keyword-only
        Communication step (s), > 0: the run's own.
    n_steps : int, keyword-only
        Steps of each run, >= 1: the pulse lasts ``n_steps * step``.
    start_time : float, keyword-only
        The FMU's start time (s).
    interface : {"auto", "cs", "me"}, keyword-only
        As for :class:`cosim.fmi.FmuPlant`.
    timeout : float, keyword-only
        Wall time (s) one run may take in its child process.

    Returns
    -------
    numpy.ndarray, shape (2, n_steps + 1, 4)
        ``[run, k, signal]``: run 0 with ``+force``, run 1 with ``-force``; row ``k`` the
        outputs at ``start_time + k * step`` (row 0 the initial state), in the master's
        order ``d, theta, d_dot, theta_dot`` (SI).

    Raises
    ------
    ValueError
        On a bad force, step, step count or timeout.
    cosim.errors.FmuError, cosim.errors.MappingError, cosim.errors.SimulationError
        As :class:`cosim.fmi.FmuPlant` raises them (a bad file or mapping, an FMU that
        fails to initialise or to step), and FmuError for a run whose process crashed
        or did not finish within ``timeout``.
    """
    if not (isinstance(force, (int, float)) and math.isfinite(force) and force > 0):
        raise ValueError(f"force must be a finite number > 0 (N), got {force!r}")
    if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        raise ValueError(f"step must be a finite number > 0 (s), got {step!r}")
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    if not (isinstance(timeout, (int, float)) and timeout > 0):
        raise ValueError(f"timeout must be a number > 0 (s), got {timeout!r}")
    isolated = hasattr(os, "fork")
    if isolated:
        # unpacked once here, so that both children (and the run after them) load it from one folder
        extract_fmu(fmu_path, shared=True).cleanup()
    runs = np.empty((2, n_steps + 1, 4))
    for run, u in enumerate((float(force), -float(force))):

        def one_run(u: float = u) -> np.ndarray:
            return _one_run(fmu_path, mapping, u, step, n_steps, float(start_time), interface, free=not isolated)

        runs[run] = _in_child(one_run, timeout=float(timeout), name=Path(fmu_path).name) if isolated else one_run()
    return runs


def _one_run(
    fmu_path: str | Path,
    mapping: PlantMapping,
    u: float,
    step: float,
    n_steps: int,
    start_time: float,
    interface: Literal["auto", "cs", "me"],
    *,
    free: bool,
) -> np.ndarray:
    """The outputs of one run with ``u`` held; the instance is freed only when ``free``
    (a probe child never frees it: its process ends instead)."""
    plant = FmuPlant(fmu_path, mapping, interface=interface, instance_name="probe", shared_extraction=True)
    try:
        inputs = np.zeros(len(plant.input_names))
        inputs[0] = u  # "u" is always the first mapped input
        plant.initialize(start_time)
        rows = np.empty((n_steps + 1, 4))
        rows[0] = plant.outputs()
        for k in range(n_steps):
            plant.set_inputs(inputs)
            plant.do_step(start_time + k * step, step)
            rows[k + 1] = plant.outputs()
        return rows
    finally:
        if free:
            plant.close()


def _die_with_parent() -> None:
    """Ask the kernel to kill this (child) process when its parent dies (Linux); elsewhere nothing."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass


def _in_child(work: Callable[[], np.ndarray], *, timeout: float, name: str) -> np.ndarray:
    """``work()`` in a forked child: its result, or the exception it raised, or an FmuError
    when the child crashed or ran longer than ``timeout`` s (then it is killed)."""
    scratch = tempfile.mkdtemp(prefix="cosim-probe-")
    parent = os.getpid()
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns, never runs the parent's exit handlers
        code = 0
        try:
            os.close(read_fd)
            # a crash here is the probe's answer (the parent reports it), not a traceback for the user's terminal
            faulthandler.disable()
            _die_with_parent()
            if os.getppid() != parent:  # the parent died before the request took hold
                os._exit(1)
            tempfile.tempdir = scratch  # a private extraction the child makes goes with the scratch folder
            try:
                payload: tuple[str, object] = ("ok", np.asarray(work(), dtype=float))
            except BaseException as exc:  # its kind and text, for the parent to raise (not every error pickles)
                payload = ("error", (type(exc).__name__, str(exc)))
            data = pickle.dumps(payload)
            with os.fdopen(write_fd, "wb") as stream:
                stream.write(data)
        except BaseException:
            code = 1
        finally:
            os._exit(code)
    os.close(write_fd)
    try:
        data, finished = _read_until(read_fd, time.monotonic() + timeout)
    finally:
        os.close(read_fd)
        if not finished:
            _kill(pid)
        status = _reap(pid)
        shutil.rmtree(scratch, ignore_errors=True)
    if not finished:
        raise FmuError(f"the probe of {name} did not finish within {timeout:g} s; its process was killed")
    if not data:
        raise FmuError(f"the probe of {name} ended without an answer: its process {_ending(status)}")
    kind, value = pickle.loads(data)
    if kind == "error":
        error_type, message = value
        raise _ERRORS.get(error_type, FmuError)(message if error_type in _ERRORS else f"{error_type}: {message}")
    return np.asarray(value, dtype=float)


#: The errors a probe run raises, by name, raised again in the parent with their text.
_ERRORS: dict[str, type[Exception]] = {
    "FmuError": FmuError,
    "MappingError": MappingError,
    "SimulationError": SimulationError,
    "PlantSetupError": PlantSetupError,
    "PlantTerminated": SimulationError,  # the FMU ended its model within the probe: no response to compare
    "ValueError": ValueError,
}


def _read_until(fd: int, deadline: float) -> tuple[bytes, bool]:
    """Everything written to ``fd`` until its end; ``(bytes, False)`` if ``deadline`` came first."""
    chunks: list[bytes] = []
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return b"".join(chunks), False
        ready, _, _ = select.select([fd], [], [], remaining)
        if not ready:
            continue
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            return b"".join(chunks), True
        chunks.append(chunk)


def _kill(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _reap(pid: int) -> int:
    """Wait for the child (briefly, then kill it: it has sent all it will); its wait status."""
    deadline = time.monotonic() + 5.0
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return status
        if time.monotonic() > deadline:
            _kill(pid)
            return os.waitpid(pid, 0)[1]
        time.sleep(0.005)


def _ending(status: int) -> str:
    if os.WIFSIGNALED(status):
        number = os.WTERMSIG(status)
        try:
            return f"was killed by signal {signal.Signals(number).name}"
        except ValueError:
            return f"was killed by signal {number}"
    return f"exited with code {os.WEXITSTATUS(status)}" if os.WIFEXITED(status) else "ended"
