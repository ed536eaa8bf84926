"""The column schema of a run's rows: the one place the master, the compiled loop,
the sizing check and the result files read it from.

A row is ``BASE_COLUMNS`` (time, plant outputs, reference, errors, r, u and the
blocks' values), then ``STANDARD_CONTROLLER_COLUMNS`` (NaN where a controller has no
such signal), then a controller's own extra signals, then the hardware chain's
columns (:func:`cosim.loop.hardware.hardware_columns`).
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "BASE_COLUMNS",
    "CONTROLLER_COLUMNS_START",
    "STANDARD_CONTROLLER_COLUMNS",
    "controller_columns",
    "result_columns",
]

#: Columns every result has, in this order (controller columns follow).
BASE_COLUMNS: tuple[str, ...] = (
    "time",
    "d",
    "theta",
    "d_dot",
    "theta_dot",
    "d_ref",
    "theta_ref",
    "d_dot_ref",
    "theta_dot_ref",
    "e_d",
    "e_theta",
    "e_d_dot",
    "e_theta_dot",
    "r",
    "u",
    "xi_a",
    "u_tilde",
    "F_dist",
    "tau_dist",
)

#: Controller signals every result has (NaN when the controller has no such signal).
STANDARD_CONTROLLER_COLUMNS: tuple[str, ...] = (
    "s",
    "xi_hat",
    "w_hat_1",
    "w_hat_2",
    "w_hat_3",
    "w_hat_4",
)


def result_columns(signal_names: Sequence[str]) -> tuple[str, ...]:
    """Columns of a run with a controller having ``signal_names``: base, standard, extras."""
    extras = tuple(n for n in signal_names if n not in STANDARD_CONTROLLER_COLUMNS)
    clash = [n for n in extras if n in BASE_COLUMNS]
    if clash:
        raise ValueError(
            f"controller signal names {clash} clash with the master's own columns "
            f"{list(BASE_COLUMNS)}; the controller must name its signals otherwise"
        )
    return BASE_COLUMNS + STANDARD_CONTROLLER_COLUMNS + extras


#: Index of the first controller column in a row (the compiled loop writes the
#: controller's signals from here on).
CONTROLLER_COLUMNS_START = len(BASE_COLUMNS)


def controller_columns(signal_names: Sequence[str]) -> tuple[str, ...]:
    """The controller columns of a run whose controller has ``signal_names``: standard, then extras."""
    return result_columns(signal_names)[CONTROLLER_COLUMNS_START:]
