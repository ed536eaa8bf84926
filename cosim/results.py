"""Writers of a run's result folder; they only consume the recorded result.

Files (each written atomically: a temporary file in the same folder, then
``os.replace``, so a reader never sees a half-written file):

- ``timeseries.csv``: one header row, ``time`` first, one row per communication
  point, every float as its shortest repr that round-trips exactly (readable by
  ``fmpy.util.read_csv`` and pandas).
- ``metadata.json``: units and descriptions of the columns, the resolved scenario,
  FMU facts, package versions, seeds, status and wall time (assembled by
  :mod:`cosim.run`).
- ``summary.json``: the metrics of :mod:`cosim.metrics`.
- ``fig1_tracking_errors.png`` .. ``fig5_control_input.png``: the paper's Figures 1-5.
"""

from __future__ import annotations

import io
import json
import math
import os
import secrets
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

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
    "r": ("N", "reference input r(t_k) of the reference model z_r' = A z_r + B r (enters like a force; continuous sum of sinusoids)"),
    "u": ("N", "controller force u_k, held over [t_k, t_k + h)"),
    "xi_a": ("N", "actuator fault/bias xi_a(t_k, e_k) (eq. 10-11)"),
    "u_tilde": ("N", "force given to the plant over [t_k, t_k + h): u + xi_a"),
    "F_dist": ("N", "disturbance force given to the plant over [t_k, t_k + h): first row of -M0 delta_D"),
    "tau_dist": ("N.m", "disturbance torque given to the plant over [t_k, t_k + h): second row of -M0 delta_D"),
    "s": ("N.s", "integral sliding variable s_k behind u_k (eq. 33); NaN if the controller has none"),
    "xi_hat": ("N", "RBF estimate phi(e)^T w_hat of the lumped uncertainty; NaN if none"),
    "w_hat_1": ("N", "RBF weight estimate 1 (eq. 31; N, as phi is dimensionless); NaN if none"),
    "w_hat_2": ("N", "RBF weight estimate 2 (eq. 31); NaN if none"),
    "w_hat_3": ("N", "RBF weight estimate 3 (eq. 31); NaN if none"),
    "w_hat_4": ("N", "RBF weight estimate 4 (eq. 31); NaN if none"),
}

#: Columns the master itself records (plant, reference, errors, blocks): a controller's
#: ``signal_info`` cannot redefine them.
MASTER_COLUMN_NAMES: frozenset[str] = frozenset(COLUMN_INFO) - {"s", "xi_hat", "w_hat_1", "w_hat_2", "w_hat_3", "w_hat_4"}

FINAL_ROW_NOTE = (
    "The last row (t = stop) holds the outputs at stop and the controller, fault and "
    "disturbance evaluated there; those inputs are not applied to the plant (the run ends)."
)

FIGURE_FILES: tuple[str, ...] = (
    "fig1_tracking_errors.png",
    "fig2_trajectory.png",
    "fig3_sliding_variable.png",
    "fig4_weight_estimates.png",
    "fig5_control_input.png",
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
            raise TypeError(f"signal_info must map signal names to (unit, description), got {type(signal_info).__name__}")
        for name, entry in signal_info.items():
            if (not isinstance(entry, (tuple, list)) or len(entry) != 2
                    or not all(isinstance(x, str) for x in entry)):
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


# --------------------------------------------------------------------------- atomic files


def _create_temporary_next_to(path: Path) -> tuple[int, str]:
    """Create a new, uniquely named file in ``path``'s folder; the kernel applies the umask."""
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), str(tmp)
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name next to {path} after 100 tries")


@contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w") -> Iterator[io.IOBase]:
    """Open a temporary file next to ``path``; on success it replaces ``path`` atomically.

    On an exception the temporary file is removed and ``path`` is left as it was. The
    file gets the mode an ordinary ``open(path, "w")`` would give (0666 minus the
    umask, typically 0644), not :func:`tempfile.mkstemp`'s private 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temporary_next_to(path)
    try:
        kwargs = {"encoding": "utf-8", "newline": "\n"} if "b" not in mode else {}
        with os.fdopen(fd, mode, **kwargs) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _json_safe(value: Any) -> Any:
    """Replace non-finite floats (not valid JSON) by None, numpy scalars by Python ones."""
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: str | os.PathLike, data: Mapping[str, Any]) -> Path:
    """Write ``data`` as indented JSON atomically (non-finite floats become null)."""
    text = json.dumps(_json_safe(data), indent=2, allow_nan=False) + "\n"
    with atomic_open(path, "w") as handle:
        handle.write(text)
    return Path(path)


def write_timeseries_csv(result: np.ndarray, path: str | os.PathLike) -> Path:
    """Write a structured result as CSV: header row, then rows of repr floats.

    ``repr`` of a Python float is the shortest string that parses back to the same
    double, so ``float(text) == value`` exactly for every cell (NaN is written ``nan``).
    The cells are formatted column by column by :func:`cosim.csv_format.csv_rows`,
    byte-identical to ``repr`` and several times faster than calling it per cell.
    """
    from cosim.csv_format import csv_rows

    names = result.dtype.names
    if not names or names[0] != "time":
        raise ValueError(f"result columns must start with 'time', got {names}")
    block = np.column_stack([np.asarray(result[n], dtype=float) for n in names]) if len(result) else None
    with atomic_open(path, "w") as handle:
        handle.write(",".join(names) + "\n")
        if block is not None:
            chunk = 65536  # rows per formatted block: bounded memory for long runs
            for start in range(0, len(block), chunk):
                handle.write(csv_rows(block[start : start + chunk]))
    return Path(path)


# --------------------------------------------------------------------------- figures


def save_figure(fig, path: Path) -> Path:
    """Render a matplotlib ``Figure`` (no pyplot) with the Agg canvas to a PNG, atomically."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    with atomic_open(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=110)
    return path


def _new_figure(nrows: int, title: str, height: float):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, height), layout="constrained")
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    fig.suptitle(title)
    return fig, axes


def _one_axis_figure(path: Path, title: str, t: np.ndarray, curves, *, ylabel: str,
                     missing: str | None = None) -> Path:
    """Write :func:`one_axis_figure` to ``path``."""
    return save_figure(one_axis_figure(title, t, curves, ylabel=ylabel, missing=missing), path)


def one_axis_figure(title: str, t: np.ndarray, curves, *, ylabel: str, missing: str | None = None):
    """One panel (a matplotlib ``Figure``) of ``curves`` ``(values, label, plot options)``
    against t (s), the legend outside the axes; a note instead when ``missing`` is given
    and every curve is all NaN (the controller has no such signal)."""
    fig, axes = _new_figure(1, title, 4.0)
    ax = axes[0]
    if missing is not None and all(np.all(np.isnan(values)) for values, _, _ in curves):
        ax.text(0.5, 0.5, missing, ha="center", transform=ax.transAxes)
    else:
        for values, label, options in curves:
            ax.plot(t, values, label=label, **{"lw": 1.0, **options})
        # outside the axes: inside, four weight estimates or u and u_tilde always hide a curve
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")
    ax.set_ylabel(ylabel)
    ax.set_xlabel("time (s)")
    ax.grid(True, alpha=0.3)
    return fig


def write_figures(
    result: np.ndarray,
    out_dir: str | os.PathLike,
    *,
    label: str = "",
    tolerances: tuple[float, float] | None = None,
) -> list[Path]:
    """Draw the paper's Figures 1-5 from a result into ``out_dir``; return the paths.

    Parameters
    ----------
    result : structured array
        The recorded rows.
    out_dir : path-like
        Folder of the PNG files (:data:`FIGURE_FILES`).
    label : str
        Appended to the titles (the scenario name).
    tolerances : (float, float), optional
        Convergence tolerances on e_d (m) and e_theta (rad), drawn as dashed bands.

    Uses matplotlib's object API with the Agg canvas (no pyplot, no global state).
    """
    out_dir = Path(out_dir)
    suffix = f" ({label})" if label else ""
    if len(result) == 0:
        return []
    t = result["time"]
    paths = []

    fig, axes = _new_figure(4, f"Tracking errors{suffix}", 8.0)
    for ax, (name, sym, unit) in zip(
        axes,
        (("e_d", "e_d", "m"), ("e_theta", "e_θ", "rad"), ("e_d_dot", "ė_d", "m/s"), ("e_theta_dot", "ė_θ", "rad/s")),
    ):
        ax.plot(t, result[name], label=sym, lw=1.0)
        ax.axhline(0.0, color="0.6", lw=0.6)
        if tolerances is not None and name in ("e_d", "e_theta"):
            tol = tolerances[0] if name == "e_d" else tolerances[1]
            ax.axhline(tol, color="tab:red", ls="--", lw=0.7, label=f"±{tol:g} {unit} (t_c tolerance)")
            ax.axhline(-tol, color="tab:red", ls="--", lw=0.7)
        ax.set_ylabel(f"{sym} ({unit})")
        ax.legend(loc="upper right")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    paths.append(save_figure(fig, out_dir / FIGURE_FILES[0]))

    fig, axes = _new_figure(4, f"Trajectory versus reference{suffix}", 8.0)
    for ax, (name, sym, unit) in zip(
        axes, (("d", "d", "m"), ("theta", "θ", "rad"), ("d_dot", "ḋ", "m/s"), ("theta_dot", "θ̇", "rad/s"))
    ):
        ax.plot(t, result[name], label=f"{sym} (plant)", lw=1.0)
        ax.plot(t, result[name + "_ref"], "--", label=f"{sym}_r (reference)", lw=1.0)
        ax.set_ylabel(f"{sym} ({unit})")
        ax.legend(loc="upper right")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    paths.append(save_figure(fig, out_dir / FIGURE_FILES[1]))

    paths.append(_one_axis_figure(
        out_dir / FIGURE_FILES[2], f"Integral sliding variable{suffix}", t,
        [(result["s"], "s (eq. 33)", {})], ylabel="s (N·s)",
        missing="this controller has no sliding variable",
    ))
    paths.append(_one_axis_figure(
        out_dir / FIGURE_FILES[3], f"RBF weight estimates{suffix}", t,
        [(result[f"w_hat_{i}"], f"ŵ_{i}", {}) for i in range(1, 5)], ylabel="ŵ (N)",
        missing="this controller has no weight estimates",
    ))
    paths.append(_one_axis_figure(
        out_dir / FIGURE_FILES[4], f"Control input{suffix}", t,
        [(result["u"], "u (controller)", {}),
         (result["u_tilde"], "ũ = u + ξ_a (to the plant)", {"lw": 0.8, "alpha": 0.8})],
        ylabel="force (N)",
    ))
    return paths
