"""The paper's Figures 1-5 of a run's result: drawn, rendered to bytes, written.

:func:`run_figure_jobs` says what each figure shows (not drawn yet, so that
:func:`cosim.report.render.render_figures` can draw them on both cores);
:func:`render_run_figures` renders them to bytes once for a run's files and its
report.html; :func:`write_figures` writes ``<stem>.<format>`` files
(:data:`cosim.results.folder.FIGURE_STEMS`). matplotlib is imported only when a figure is drawn.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.results.folder import FIGURE_STEMS
from cosim.results.writes import atomic_open

#: The columns the paper's Figures 1-5 read (a time series written with fewer,
#: ``[output] variables``, is not drawn from).
FIGURE_COLUMNS: tuple[str, ...] = (
    "time",
    *(f"{prefix}{name}" for prefix in ("", "e_") for name in ("d", "theta", "d_dot", "theta_dot")),
    *(f"{name}_ref" for name in ("d", "theta", "d_dot", "theta_dot")),
    "s",
    *(f"w_hat_{i}" for i in range(1, 5)),
    "u",
    "u_tilde",
    "xi_a",
)

if TYPE_CHECKING:
    import numpy.typing as npt
    from matplotlib.figure import Figure

    from cosim.metrics import RecordedResult


def _new_figure(
    nrows: int, title: str, height: float, *, width: float = 8.0, dpi: float | None = None
) -> tuple[Figure, np.ndarray]:
    from cosim.report.plot import new_figure

    fig, axes = new_figure(nrows, title=title, width=width, height=height, dpi=dpi)
    return fig, axes[:, 0]


def _has_signal(values: npt.ArrayLike) -> bool:
    return bool(np.any(np.isfinite(np.asarray(values, dtype=float))))


def one_axis_figure(
    title: str,
    t: np.ndarray,
    curves: Sequence[_Curve],
    *,
    ylabel: str,
    missing: str | None = None,
    width: float = 8.0,
    dpi: float = 110,
) -> Figure:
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


def transient_end(
    t: npt.ArrayLike,
    errors: Sequence[npt.ArrayLike],
    bands: Sequence[float] | None = None,
) -> float:
    """The end (s) of a run's transient, for the zoomed panel of Figures 1 and 2.

    The transient lasts until every error of ``errors`` stays within its band to the
    end: ``bands[i]`` (the t_c tolerances), or 5 % of the error's largest magnitude
    when no band is given. The window is that time plus 20 % (so the settling shows),
    or the first :data:`TRANSIENT_SHARE` of the run when the errors never settle,
    settle from the start, or settle after half of the run (then there is nothing
    to zoom into). Never beyond the last row.
    """
    t = np.asarray(t, dtype=float)
    t0, t1 = float(t[0]), float(t[-1])
    fallback = t0 + TRANSIENT_SHARE * (t1 - t0)
    outside = np.zeros(t.size, dtype=bool)
    for i, values in enumerate(errors):
        magnitude = np.abs(np.asarray(values, dtype=float))
        finite = magnitude[np.isfinite(magnitude)]
        if not finite.size:
            continue
        band = float(bands[i]) if bands is not None else 0.05 * float(finite.max())
        outside |= ~(magnitude <= band)  # NaN counts as outside
    if not outside.any() or outside[-1]:
        return fallback
    last_outside = int(np.flatnonzero(outside)[-1])
    settled = float(t[min(last_outside + 1, t.size - 1)])
    if settled - t0 > 0.5 * (t1 - t0):
        return fallback
    return min(t0 + 1.2 * (settled - t0), t1)


#: The share of the run shown in the transient panel when the errors do not settle early.
TRANSIENT_SHARE = 0.1


def _stacked_figure(
    title: str,
    t: np.ndarray,
    panels: Sequence[_Panel],
    *,
    width: float,
    dpi: float,
    height: float,
    transient: float | None = None,
) -> Figure:
    """Panels ``(ylabel, curves, bands)`` stacked on one time axis, curves ``(values, label, options)``.

    ``transient``: the end (s) of the transient (:func:`transient_end`); each panel
    then gets a second, narrower panel on its right showing ``t <= transient`` only,
    where everything of a run that settles early happens.
    """
    from cosim.report.plot import pixel_columns, plot_line, style_axis

    if transient is None:
        fig, axes = _new_figure(len(panels), title, height, width=width, dpi=dpi)
        grid: Any = [[ax] for ax in axes]
    else:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(width, height), layout="constrained", dpi=dpi)  # [output] width: the whole figure
        grid = fig.subplots(len(panels), 2, sharex="col", squeeze=False, gridspec_kw={"width_ratios": [3, 2]})
        fig.suptitle(title)
    n_bins = pixel_columns(fig, dpi=dpi)
    early = t <= transient if transient is not None else None
    for row, (ylabel, curves, bands) in zip(grid, panels, strict=True):
        for column, ax in enumerate(row):
            keep = early if column == 1 else None
            for values, label, options in curves:
                values = np.asarray(values, dtype=float)
                if keep is None:
                    plot_line(ax, t, values, n_bins=n_bins, label=label, **options)
                else:
                    plot_line(ax, t[keep], values[keep], n_bins=n_bins, label=label, **options)
            for tol, label in bands:
                ax.axhline(tol, color="tab:red", ls="--", lw=0.7, label=label)
                ax.axhline(-tol, color="tab:red", ls="--", lw=0.7)
            style_axis(ax, ylabel=ylabel if column == 0 else None, zero_line=True)
        row[-1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")
    grid[-1][0].set_xlabel("time (s)")
    if transient is not None:
        grid[0][1].set_title(f"transient: first {transient - t[0]:.3g} s", fontsize="medium")
        grid[0][0].set_title("whole run", fontsize="medium")
        grid[-1][1].set_xlabel("time (s)")
        for row in grid:
            row[1].set_xlim(t[0], transient)
    return fig


def run_figure_jobs(
    result: RecordedResult,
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
    callers can say it was left out. Figures 1 and 2 have a second column zoomed into
    the transient (:func:`transient_end`). Fig. 5 has three panels: u, the difference
    u_tilde - u between the force the plant got and u (computed from the rows), and
    the actuator fault xi_a as recorded (equal to that difference without
    effectiveness loss): next to u's +-50 N, a 0.4 N fault would be invisible.
    """
    from cosim.report.render import FigureJob

    suffix = f" ({label})" if label else ""
    t = np.asarray(result["time"], dtype=float)
    out: list[tuple[str, str, Any]] = []

    def stacked(title: str, panels: list[_Panel], height: float, transient: float | None = None) -> FigureJob:
        draw = functools.partial(
            _stacked_figure, title, t, panels, height=height, width=width, dpi=dpi, transient=transient
        )
        return FigureJob(draw, weight=1.0 + len(panels) * (1 if transient is None else 2))

    # the zoomed panel of Figures 1 and 2: a 60 s run mostly settles within its first seconds
    transient = (
        transient_end(t, [result["e_d"], result["e_theta"]], tolerances) if t.size >= 2 and t[-1] > t[0] else None
    )

    def one_axis(title: str, curves: list[_Curve], ylabel: str) -> FigureJob:
        return FigureJob(
            functools.partial(one_axis_figure, title, t, curves, ylabel=ylabel, width=width, dpi=dpi), weight=2.0
        )

    title = f"Tracking errors{suffix}"
    out.append((FIGURE_STEMS[0], title, stacked(title, _error_panels(result, tolerances), 8.0, transient)))

    title = f"Trajectory versus reference{suffix}"
    out.append((FIGURE_STEMS[1], title, stacked(title, _trajectory_panels(result), 8.0, transient)))

    title = f"Integral sliding variable{suffix}"
    if _has_signal(result["s"]):
        out.append((FIGURE_STEMS[2], title, one_axis(title, [(result["s"], "s (eq. 33)", {})], "s (N·s)")))
    else:
        out.append((FIGURE_STEMS[2], title, "left out: this controller has no sliding variable s (its column is NaN)"))

    title = f"RBF weight estimates{suffix}"
    weights: list[_Curve] = [(result[f"w_hat_{i}"], rf"$\hat{{w}}_{i}$", {}) for i in range(1, 5)]
    if any(_has_signal(values) for values, _, _ in weights):
        out.append((FIGURE_STEMS[3], title, one_axis(title, weights, r"$\hat{w}$ (N)")))
    else:
        out.append(
            (
                FIGURE_STEMS[3],
                title,
                "left out: this controller has no RBF weight estimates w_hat (their columns are NaN)",
            )
        )

    title = f"Control input{suffix}"
    out.append((FIGURE_STEMS[4], title, stacked(title, _control_panels(result), 7.0)))
    return out


def _error_panels(result: RecordedResult, tolerances: tuple[float, float] | None) -> list[_Panel]:
    """Fig. 1's panels: the tracking errors and their rates, the t_c tolerances as bands."""
    panels: list[_Panel] = []
    for name, sym, unit in (
        ("e_d", "e_d", "m"),
        ("e_theta", "e_θ", "rad"),
        # mathtext: a combining dot over a letter is lost by some fonts (the label then reads e_d)
        ("e_d_dot", r"$\dot{e}_d$", "m/s"),
        ("e_theta_dot", r"$\dot{e}_\theta$", "rad/s"),
    ):
        bands: list[tuple[float, str]] = []
        if tolerances is not None and name in ("e_d", "e_theta"):
            tol = tolerances[0] if name == "e_d" else tolerances[1]
            bands.append((tol, f"±{tol:g} {unit} (t_c tolerance)"))
        panels.append((f"{sym} ({unit})", [(result[name], sym, {})], bands))
    return panels


def _trajectory_panels(result: RecordedResult) -> list[_Panel]:
    """Fig. 2's panels: each state of the plant over its reference."""
    return [
        (
            f"{sym} ({unit})",
            [(result[name], f"{sym} (plant)", {}), (result[name + "_ref"], f"{ref} (reference)", {"ls": "--"})],
            [],
        )
        for name, sym, ref, unit in (
            ("d", "d", "d_r", "m"),
            ("theta", "θ", "θ_r", "rad"),
            ("d_dot", r"$\dot{d}$", r"$\dot{d}_r$", "m/s"),
            ("theta_dot", r"$\dot{\theta}$", r"$\dot{\theta}_r$", "rad/s"),
        )
    ]


def _control_panels(result: RecordedResult) -> list[_Panel]:
    """Fig. 5's panels: u, the force the plant got minus u, and the actuator fault."""
    # u and u_tilde differ by the fault (about 0.4 N on a +-50 N axis): drawn together they
    # are one line, so the force the plant got is shown as its difference from u
    difference = np.asarray(result["u_tilde"], dtype=float) - np.asarray(result["u"], dtype=float)
    return [
        ("u (N)", [(result["u"], "u (controller)", {})], []),
        (
            r"$\tilde{u} - u$ (N)",
            [(difference, r"$\tilde{u} - u$ (to the plant minus controller)", {"color": "tab:purple"})],
            [],
        ),
        (r"$\xi_a$ (N)", [(result["xi_a"], r"$\xi_a$ (actuator fault, eq. 10-11)", {"color": "tab:red"})], []),
    ]


def run_figures(
    result: RecordedResult,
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
    result: RecordedResult,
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
