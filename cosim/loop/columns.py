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
    "BASE_COLUMN_INFO",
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


#: Unit and description of every column of :data:`BASE_COLUMNS` and
#: :data:`STANDARD_CONTROLLER_COLUMNS` (metadata.json states them; a requirement's units
#: are checked against them when its scenario is loaded).
BASE_COLUMN_INFO: dict[str, tuple[str, str]] = {
    "time": ("s", "communication point t_k = t0 + k h"),
    "d": ("m", "cart position read from the plant at t_k"),
    "theta": ("rad", "pendulum angle read from the plant at t_k (0 = hanging down)"),
    "d_dot": ("m/s", "cart velocity read from the plant at t_k"),
    "theta_dot": ("rad/s", "pendulum angular velocity read from the plant at t_k"),
    "d_ref": ("m", "reference-model cart position z_r,1(t_k) (eq. 12)"),
    "theta_ref": ("rad", "reference-model angle z_r,2(t_k) (eq. 12)"),
    "d_dot_ref": ("m/s", "reference-model cart velocity z_r,3(t_k)"),
    "theta_dot_ref": ("rad/s", "reference-model angular velocity z_r,4(t_k)"),
    "e_d": ("m", "tracking error d - d_ref (eq. 13)"),
    "e_theta": ("rad", "tracking error theta - theta_ref"),
    "e_d_dot": ("m/s", "tracking error d_dot - d_dot_ref"),
    "e_theta_dot": ("rad/s", "tracking error theta_dot - theta_dot_ref"),
    "r": (
        "N",
        "reference input r(t_k) of the reference model z_r' = A z_r + B r "
        "(enters like a force; continuous sum of sinusoids)",
    ),
    "u": (
        "N",
        "controller force u_k, held over [t_k, t_k + h); with a [hardware.actuator] computation delay c "
        "it reaches the actuator over [t_(k+c), t_(k+c+1)) (u_delayed)",
    ),
    "xi_a": (
        "N",
        "actuator fault/bias xi_a(t_k, e_k) (eq. 10-11) on the command reaching the actuator (u, or u_delayed)",
    ),
    "u_tilde": (
        "N",
        "force given to the plant over [t_k, t_k + h): u + xi_a; with [hardware.actuator], "
        "u_demand = u_delayed + xi_a after its saturation and rate limit",
    ),
    "F_dist": ("N", "disturbance force given to the plant over [t_k, t_k + h): first row of -M0 delta_D"),
    "tau_dist": ("N.m", "disturbance torque given to the plant over [t_k, t_k + h): second row of -M0 delta_D"),
    "s": ("N.s", "integral sliding variable s_k behind u_k (eq. 33); NaN if the controller has none"),
    "xi_hat": ("N", "RBF estimate phi(e)^T w_hat of the lumped uncertainty; NaN if none"),
    "w_hat_1": ("N", "RBF weight estimate 1 (eq. 31; N, as phi is dimensionless); NaN if none"),
    "w_hat_2": ("N", "RBF weight estimate 2 (eq. 31); NaN if none"),
    "w_hat_3": ("N", "RBF weight estimate 3 (eq. 31); NaN if none"),
    "w_hat_4": ("N", "RBF weight estimate 4 (eq. 31); NaN if none"),
}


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
