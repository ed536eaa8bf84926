"""The Co-Simulation step of :class:`cosim.fmi.plant.FmuPlant`: the FMU's own doStep and what its status means."""

from __future__ import annotations

from cosim.fmi.calls import FmiCalls, FmuLog, status_label


class StepFailed(Exception):
    """A Co-Simulation step failed; carries what IntegratorError carries, for one handler."""

    def __init__(self, message: str, *, status: int | None = None, terminated_at: float | None = None):
        super().__init__(message)
        self.status = status
        self.terminated_at = terminated_at


class CoSimulationStep:
    """``advance(t, h)`` with the FMU's own doStep."""

    def __init__(self, calls: FmiCalls, log: FmuLog):
        self._calls = calls
        self._log = log
        self._do_step = calls.do_step
        self._terminate_requested = calls.terminate_requested

    def start(self, t0: float) -> None:
        pass

    def advance(self, t: float, h: float) -> None:
        status = self._do_step(t, h)
        self.after_step(t, h, status)

    def after_step(self, t: float, h: float, status: int) -> None:
        """What the doStep from ``t`` over ``h`` returning ``status`` means: a warning
        counted, or :class:`StepFailed` (also for a terminate request)."""
        if status == 1:
            self._log.warn("doStep", f"doStep from t = {t:.12g} s (h = {h:.6g} s) returned Warning", time=t)
        elif status:
            calls = self._calls
            reached = calls.last_successful_time() if status == 2 else None
            extra = f"; last successful time {reached:.12g} s" if reached is not None else ""
            what = f"doStep from t = {t:.12g} s (h = {h:.6g} s) returned {status_label(status)}{extra}"
            if status == 2 and calls.discard_is_terminate():
                raise StepFailed(
                    f"the FMU requested to terminate the simulation: {what}",
                    terminated_at=t if reached is None else reached,
                )
            raise StepFailed(what, status=status)
        if self._terminate_requested():
            raise StepFailed(
                f"the FMU requested to terminate the simulation in doStep from t = {t:.12g} s (h = {h:.6g} s)",
                terminated_at=t + h,
            )
