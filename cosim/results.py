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

import functools
import json
import math
import os
import secrets
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import IO, Any

import numpy as np

from cosim.hardware import HARDWARE_COLUMN_INFO
from cosim.master import STANDARD_CONTROLLER_COLUMNS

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
        "reference input r(t_k) of the reference model z_r' = A z_r + B r (enters like a force; continuous sum of sinusoids)",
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


#: False inside :func:`scratch_writes`: result files are still replaced atomically, not fsynced.
_FSYNC: ContextVar[bool] = ContextVar("cosim_results_fsync", default=True)


def durable_writes() -> bool:
    """Whether result files are fsynced before they replace the old ones (see :func:`scratch_writes`)."""
    return _FSYNC.get()


@contextmanager
def scratch_writes() -> Iterator[None]:
    """Write result files without fsync inside this block (each still replaces its old file atomically).

    For a folder that is scratch by design: a sweep sample's run folder lives in a
    temporary folder the worker reads back at once and ships to the client, which
    writes the sweep's own files durably. An fsync there only costs time (about
    70 ms a sample, most of a lean sample's writing).
    """
    token = _FSYNC.set(False)
    try:
        yield
    finally:
        _FSYNC.reset(token)


@contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; on success it replaces ``path`` atomically.

    On an exception the temporary file is removed and ``path`` is left as it was. The
    file gets the mode an ordinary ``open(path, "w")`` would give (0666 minus the
    umask, typically 0644), not :func:`tempfile.mkstemp`'s private 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temporary_next_to(path)
    try:
        binary = "b" in mode
        with os.fdopen(fd, mode, encoding=None if binary else "utf-8", newline=None if binary else "\n") as handle:
            yield handle
            handle.flush()
            if _FSYNC.get():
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


_encode_string = json.encoder.encode_basestring_ascii  # what json.dumps does by default
_compact = json.JSONEncoder(allow_nan=False, separators=(", ", ": ")).encode


def _leaf_text(value: Any) -> str:
    kind = type(value)
    if kind is str:
        return _encode_string(value)
    if kind is float:
        return float.__repr__(value) if math.isfinite(value) else "null"
    if value is None:
        return "null"
    if value is True:
        return "true"
    if value is False:
        return "false"
    if kind is int:
        return int.__repr__(value)
    return _compact(_json_safe(value))  # numpy scalars, paths, subclasses; a TypeError for what JSON cannot hold


_PLAIN_LEAVES = (str, float, int, bool, type(None))
#: A table of plain values this short (with its indentation) is written on one line.
_ONE_LINE = 100


def json_text(data: Any) -> str:
    """``data`` as JSON indented by two spaces, as :func:`write_json` writes it.

    Non-finite floats become null, numpy values plain ones (as :func:`_json_safe`). A
    list of plain values stays on one line (a matrix is one line per row), and so does
    a table of plain values that fits in 100 characters: easier to read than one number
    per line, and the text is made without the pure-Python encoder
    ``json.dumps(indent=...)`` falls back to.
    """
    return _indented(data, "") + "\n"


def _indented(value: Any, pad: str) -> str:
    kind = type(value)
    if kind is not dict and kind is not list and kind is not tuple:
        if kind in _PLAIN_LEAVES:
            return _leaf_text(value)
        if isinstance(value, np.ndarray):
            return _indented(value.tolist(), pad)
        if isinstance(value, Mapping):
            value = dict(value)
        elif isinstance(value, (list, tuple)):
            value = list(value)
        else:
            return _leaf_text(value)
    if not value:
        return "{}" if isinstance(value, dict) else "[]"
    inner = pad + "  "
    if isinstance(value, dict):
        if all(type(v) in _PLAIN_LEAVES for v in value.values()):  # e.g. a column's unit and meaning
            line = _flat_text(value) if all(type(k) is str for k in value) else None
            if line is None:
                line = "{" + ", ".join(_encode_string(str(k)) + ": " + _leaf_text(v) for k, v in value.items()) + "}"
            if len(pad) + len(line) <= _ONE_LINE:
                return line
        items = ",\n".join(inner + _encode_string(str(k)) + ": " + _indented(v, inner) for k, v in value.items())
        return "{\n" + items + "\n" + pad + "}"
    if all(type(v) in _PLAIN_LEAVES for v in value):
        return _flat_text(value) or "[" + ", ".join(map(_leaf_text, value)) + "]"
    return "[\n" + ",\n".join(inner + _indented(v, inner) for v in value) + "\n" + pad + "]"


def _flat_text(value: dict | list) -> str | None:
    """A list, or a dict with string keys, of plain values on one line, by the json module's C
    encoder: the text :func:`_leaf_text` would give, faster; None when a value is a
    non-finite float (null here, which the encoder does not write)."""
    try:
        return _compact(value)
    except ValueError:
        return None


def write_json(path: str | os.PathLike, data: Mapping[str, Any]) -> Path:
    """Write ``data`` as indented JSON atomically (non-finite floats become null; see :func:`json_text`)."""
    text = json_text(data)
    with atomic_open(path, "w") as handle:
        handle.write(text)
    return Path(path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) atomically."""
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

#: File stems of the paper's Figures 1-5 (the suffix is the format).
FIGURE_STEMS: tuple[str, ...] = tuple(name.rsplit(".", 1)[0] for name in FIGURE_FILES)


def save_figure(fig, path: Path, *, dpi: float = 110) -> Path:
    """Render a matplotlib ``Figure`` (no pyplot) to ``path`` atomically, in the format of
    its suffix (png, pdf, svg; deterministic for pdf and svg, see :mod:`cosim.report.plot`)."""
    from cosim.report.plot import save_figure_as

    return save_figure_as(fig, path, dpi=dpi)


def _new_figure(nrows: int, title: str, height: float, *, width: float = 8.0, dpi: float | None = None):
    from cosim.report.plot import new_figure

    fig, axes = new_figure(nrows, title=title, width=width, height=height, dpi=dpi)
    return fig, axes[:, 0]


def _has_signal(values) -> bool:
    return bool(np.any(np.isfinite(np.asarray(values, dtype=float))))


def one_axis_figure(
    title: str, t: np.ndarray, curves, *, ylabel: str, missing: str | None = None, width: float = 8.0, dpi: float = 110
):
    """One panel (a matplotlib ``Figure``) of ``curves`` ``(values, label, plot options)``
    against t (s), thinned to the pixels, the legend outside the axes; a note instead when
    ``missing`` is given and every curve is all NaN (:func:`run_figures` leaves such a
    figure out instead)."""
    from cosim.report.plot import pixel_columns, plot_line, style_axis

    fig, axes = _new_figure(1, title, 4.0, width=width, dpi=dpi)
    ax = axes[0]
    if missing is not None and not any(_has_signal(values) for values, _, _ in curves):
        ax.text(0.5, 0.5, missing, ha="center", transform=ax.transAxes)
    else:
        n_bins = pixel_columns(fig, dpi=dpi)
        for values, label, options in curves:
            plot_line(ax, t, values, n_bins=n_bins, label=label, **options)
        # outside the axes: inside, four weight estimates or u and u_tilde always hide a curve
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")
    style_axis(ax, ylabel=ylabel, xlabel="time (s)")
    return fig


#: One curve of a figure: ``(values, label, plot options)``.
_Curve = tuple[Any, str, dict[str, Any]]
#: One panel of a stacked figure: ``(ylabel, curves, bands)``, a band ``(tolerance, label)``.
_Panel = tuple[str, list[_Curve], list[tuple[float, str]]]


def _stacked_figure(title: str, t, panels, *, width: float, dpi: float, height: float):
    """Panels ``(ylabel, curves, bands)`` stacked on one time axis, curves ``(values, label, options)``."""
    from cosim.report.plot import pixel_columns, plot_line, style_axis

    fig, axes = _new_figure(len(panels), title, height, width=width, dpi=dpi)
    n_bins = pixel_columns(fig, dpi=dpi)
    for ax, (ylabel, curves, bands) in zip(axes, panels):
        for values, label, options in curves:
            plot_line(ax, t, values, n_bins=n_bins, label=label, **options)
        for tol, label in bands:
            ax.axhline(tol, color="tab:red", ls="--", lw=0.7, label=label)
            ax.axhline(-tol, color="tab:red", ls="--", lw=0.7)
        style_axis(ax, ylabel=ylabel, zero_line=True)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")
    axes[-1].set_xlabel("time (s)")
    return fig


def run_figure_jobs(
    result,
    *,
    label: str = "",
    tolerances: tuple[float, float] | None = None,
    width: float = 8.0,
    dpi: float = 110,
) -> list[tuple[str, str, Any]]:
    """The paper's Figures 1-5 of a result, not drawn yet, as ``(stem, title, job or reason)``.

    A job is a :class:`cosim.report.render.FigureJob`: ``job.draw()`` draws the figure,
    ``job.weight`` (1 + its panels) estimates its cost. A figure whose signals the
    controller does not have (no sliding variable ``s``, no weight estimates
    ``w_hat_*``: all NaN) has no job; its third entry is the reason (a string), so that
    callers can say it was left out. Fig. 5 has two panels: u and ũ (the force the
    plant got), and the actuator bias ξ_a as recorded (= ũ - u without effectiveness
    loss), which at ±50 N of u would otherwise be invisible.
    """
    from cosim.report.render import FigureJob

    suffix = f" ({label})" if label else ""
    t = np.asarray(result["time"], dtype=float)
    out: list[tuple[str, str, Any]] = []

    def stacked(title: str, panels: list[_Panel], height: float) -> FigureJob:
        draw = functools.partial(_stacked_figure, title, t, panels, height=height, width=width, dpi=dpi)
        return FigureJob(draw, weight=1.0 + len(panels))

    def one_axis(title: str, curves: list[_Curve], ylabel: str) -> FigureJob:
        return FigureJob(
            functools.partial(one_axis_figure, title, t, curves, ylabel=ylabel, width=width, dpi=dpi), weight=2.0
        )

    title = f"Tracking errors{suffix}"
    panels: list[_Panel] = []
    for name, sym, unit in (
        ("e_d", "e_d", "m"),
        ("e_theta", "e_θ", "rad"),
        ("e_d_dot", "ė_d", "m/s"),
        ("e_theta_dot", "ė_θ", "rad/s"),
    ):
        bands: list[tuple[float, str]] = []
        if tolerances is not None and name in ("e_d", "e_theta"):
            tol = tolerances[0] if name == "e_d" else tolerances[1]
            bands.append((tol, f"±{tol:g} {unit} (t_c tolerance)"))
        panels.append((f"{sym} ({unit})", [(result[name], sym, {})], bands))
    out.append((FIGURE_STEMS[0], title, stacked(title, panels, 8.0)))

    title = f"Trajectory versus reference{suffix}"
    panels = [
        (
            f"{sym} ({unit})",
            [(result[name], f"{sym} (plant)", {}), (result[name + "_ref"], f"{sym}_r (reference)", {"ls": "--"})],
            [],
        )
        for name, sym, unit in (
            ("d", "d", "m"),
            ("theta", "θ", "rad"),
            ("d_dot", "ḋ", "m/s"),
            ("theta_dot", "θ̇", "rad/s"),
        )
    ]
    out.append((FIGURE_STEMS[1], title, stacked(title, panels, 8.0)))

    title = f"Integral sliding variable{suffix}"
    if _has_signal(result["s"]):
        out.append((FIGURE_STEMS[2], title, one_axis(title, [(result["s"], "s (eq. 33)", {})], "s (N·s)")))
    else:
        out.append((FIGURE_STEMS[2], title, "left out: this controller has no sliding variable s (its column is NaN)"))

    title = f"RBF weight estimates{suffix}"
    weights: list[_Curve] = [(result[f"w_hat_{i}"], f"ŵ_{i}", {}) for i in range(1, 5)]
    if any(_has_signal(values) for values, _, _ in weights):
        out.append((FIGURE_STEMS[3], title, one_axis(title, weights, "ŵ (N)")))
    else:
        out.append(
            (FIGURE_STEMS[3], title, "left out: this controller has no RBF weight estimates ŵ (their columns are NaN)")
        )

    title = f"Control input{suffix}"
    panels = [
        (
            "force (N)",
            [
                (result["u"], "u (controller)", {}),
                (result["u_tilde"], "ũ = u + ξ_a (to the plant)", {"lw": 0.8, "alpha": 0.8}),
            ],
            [],
        ),
        ("ξ_a (N)", [(result["xi_a"], "ξ_a (actuator bias, eq. 10-11)", {"color": "tab:red"})], []),
    ]
    out.append((FIGURE_STEMS[4], title, stacked(title, panels, 5.5)))
    return out


def run_figures(
    result,
    *,
    label: str = "",
    tolerances: tuple[float, float] | None = None,
    width: float = 8.0,
    dpi: float = 110,
) -> list[tuple[str, str, Any]]:
    """The paper's Figures 1-5 of a result, drawn in this process, as ``(stem, title, figure or
    reason)``: :func:`run_figure_jobs` with each job's matplotlib ``Figure`` in its place (the
    plain drawing that :func:`render_run_figures`' bytes are tested against)."""
    jobs = run_figure_jobs(result, label=label, tolerances=tolerances, width=width, dpi=dpi)
    return [(stem, title, job if isinstance(job, str) else job.draw()) for stem, title, job in jobs]


def render_run_figures(
    result,
    renders: Sequence[tuple[str, float]],
    *,
    label: str = "",
    tolerances: tuple[float, float] | None = None,
    width: float = 8.0,
    dpi: float = 110,
    processes: int | None = None,
) -> list[tuple[str, str, Any]]:
    """The paper's Figures 1-5 of a result rendered to bytes, as ``(stem, title, rendered or reason)``.

    ``renders``: the (format, dpi) pairs every figure is rendered to (a run's files and
    its report.html's SVG); each figure is drawn once, on both cores where that is safe
    (:func:`cosim.report.render.render_figures`, ``processes``), and a
    :class:`cosim.report.render.RenderedFigure` holds its bytes (those of
    :func:`run_figure_jobs`' figure rendered with :func:`cosim.report.plot.figure_bytes`).
    """
    from cosim.report.render import render_figures

    jobs = run_figure_jobs(result, label=label, tolerances=tolerances, width=width, dpi=dpi)
    drawable = [job for _, _, job in jobs if not isinstance(job, str)]
    rendered = iter(render_figures(drawable, renders, processes=processes))
    return [(stem, title, job if isinstance(job, str) else next(rendered)) for stem, title, job in jobs]


def write_figures(
    result: np.ndarray,
    out_dir: str | os.PathLike,
    *,
    label: str = "",
    tolerances: tuple[float, float] | None = None,
    formats: Sequence[str] = ("png",),
    dpi: float = 110,
    width: float = 8.0,
    figures: Sequence[tuple[str, str, Any]] | None = None,
) -> list[Path]:
    """Draw the paper's Figures 1-5 from a result into ``out_dir``; return the paths.

    Parameters
    ----------
    result : structured array or mapping of column -> array
        The recorded rows.
    out_dir : path-like
        Folder of the files ``<stem>.<format>`` (:data:`FIGURE_STEMS`).
    label : str
        Appended to the titles (the scenario name).
    tolerances : (float, float), optional
        Convergence tolerances on e_d (m) and e_theta (rad), drawn as dashed bands.
    formats : sequence of str
        Any of ``"png"``, ``"pdf"``, ``"svg"``.
    dpi : float
        Raster resolution (png) and the pixel grid lines are thinned to.
    width : float
        Figure width (inches); heights follow the panels.
    figures : sequence of (stem, title, rendered figure or reason), optional
        The figures of the same result and options, already rendered by
        :func:`render_run_figures` with each of ``formats`` at ``dpi`` among its
        renderings (a run renders its report.html's SVG along); by default rendered
        here (on both cores where that is safe).

    A figure the controller has no signal for is left out (see :func:`run_figure_jobs`).
    Uses matplotlib's object API (no pyplot, no global state).
    """
    from cosim.report.plot import check_format

    out_dir = Path(out_dir)
    if len(result["time"]) == 0:
        return []
    paths = []
    if figures is None:
        renders = [(fmt, dpi) for fmt in formats]
        figures = render_run_figures(result, renders, label=label, tolerances=tolerances, width=width, dpi=dpi)
    for stem, _, figure in figures:
        if isinstance(figure, str):
            continue
        for fmt in formats:
            path = out_dir / f"{stem}.{fmt}"
            with atomic_open(path, "wb") as handle:
                handle.write(figure.data(check_format(path, fmt), dpi))
            paths.append(path)
    return paths
