"""Units and descriptions of a result's columns, as metadata.json states them."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from cosim.loop.columns import STANDARD_CONTROLLER_COLUMNS
from cosim.loop.hardware import HARDWARE_COLUMN_INFO

__all__ = ["COLUMN_INFO", "FINAL_ROW_NOTE", "MASTER_COLUMN_NAMES", "column_metadata"]

#: Unit and description of every standard column.
COLUMN_INFO: dict[str, tuple[str, str]] = {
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

COLUMN_INFO.update(HARDWARE_COLUMN_INFO)

#: Columns the master itself records (plant, reference, errors, blocks): a controller's
#: ``signal_info`` cannot redefine them.
MASTER_COLUMN_NAMES: frozenset[str] = frozenset(COLUMN_INFO) - set(STANDARD_CONTROLLER_COLUMNS)

FINAL_ROW_NOTE = (
    "The last row (t = stop) holds the outputs at stop and the controller, fault and "
    "disturbance evaluated there; those inputs are not applied to the plant (the run ends)."
)


def column_metadata(
    columns: Sequence[str], *, signal_info: Mapping[str, Sequence[str]] | None = None
) -> dict[str, dict[str, str]]:
    """Unit and description of each column.

    Parameters
    ----------
    columns : sequence of str
        The recorded columns.
    signal_info : mapping, optional
        The controller's ``signal_info`` (signal name -> ``(unit, description)``, see
        :mod:`controller.base`). It wins for the signals it names, standard ones
        included (the controller knows what its ``s`` is); the master's own columns
        always keep :data:`COLUMN_INFO`. Without it, a standard controller column keeps
        :data:`COLUMN_INFO` and an extra one gets an empty unit and a generic description.

    Raises
    ------
    TypeError
        ``signal_info`` is not a mapping, or an entry is not a pair of strings (the
        message names the signal).
    """
    declared: dict[str, tuple[str, str]] = {}
    if signal_info is not None:
        if not isinstance(signal_info, Mapping):
            raise TypeError(
                f"signal_info must map signal names to (unit, description), got {type(signal_info).__name__}"
            )
        for name, entry in signal_info.items():
            if not isinstance(entry, (tuple, list)) or len(entry) != 2 or not all(isinstance(x, str) for x in entry):
                raise TypeError(f"signal_info[{name!r}] = {entry!r}: expected a pair of strings (unit, description)")
            declared[str(name)] = (entry[0], entry[1])
    out = {}
    for name in columns:
        if name in declared and name not in MASTER_COLUMN_NAMES:
            unit, description = declared[name]
        else:
            unit, description = COLUMN_INFO.get(
                name, ("", f"controller signal {name!r} (its controller declares no unit or description)")
            )
        out[name] = {"unit": unit, "description": description}
    return out
