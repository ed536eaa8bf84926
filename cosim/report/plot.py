"""The look shared by every figure, lines thinned to the pixels, deterministic files.

Thinning (:func:`decimate_minmax`): a 60 000-row run drawn on an 800-pixel-wide axis
puts 75 samples in each pixel column; all a raster (or a viewer of a vector file at
that size) can show of them is the vertical extent they cover. Each pixel column
(bin of equal time width) keeps its first and last sample and its minimum and
maximum, in time order, so a one-sample spike survives and the drawn line looks the
same as with every sample, while the files shrink by an order of magnitude
(:func:`plot_line` uses two bins per pixel column, for the antialiased edges).

Files (:func:`save_figure_as`): PNG, PDF or SVG at any dpi. SVG and PDF are written
without a date and SVG with a fixed ``svg.hashsalt``, so the same data give the same
bytes; SVG text is kept as paths (``svg.fonttype = "path"``) so a browser without
the font draws the same glyphs. The constrained layout is computed once, at the
figure's first render, and then kept: a figure rendered to several formats (a run's
PNG files, then the SVG of its report.html) gives in each the bytes a fresh figure
would, whatever the order, and pays for the layout once.
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.errors import CosimError
from cosim.report.defaults import DEFAULT_DPI, DEFAULT_WIDTH_IN, FIGURE_FORMATS

if TYPE_CHECKING:
    import numpy.typing as npt
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

#: Fixed salt of matplotlib's SVG ids (deterministic SVG).
SVG_HASHSALT = "cosim-report"

LINE_WIDTH = 1.0


def decimate_minmax(t: np.ndarray, y: np.ndarray, n_bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Thin a line to at most 4 samples per pixel column (min/max decimation).

    Parameters
    ----------
    t : array, shape (n,)
        Increasing sample times (any unit).
    y : array, shape (n,)
        Values; NaN samples are kept where a bin holds nothing else (gaps survive).
    n_bins : int
        Number of pixel columns across ``t[0] .. t[-1]`` (>= 1).

    Returns
    -------
    t_thin, y_thin : arrays
        A time-ordered subset of the samples: per bin, its first and last sample and
        (the first occurrence of) its minimum and maximum. Returned unchanged when
        ``n <= 4 n_bins``.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = t.size
    if n_bins < 1 or n <= 4 * n_bins or not (np.isfinite(t[0]) and np.isfinite(t[-1])) or t[-1] <= t[0]:
        return t, y
    edges = np.linspace(t[0], t[-1], n_bins + 1)
    starts = np.searchsorted(t, edges[:-1], side="left")
    if np.all(starts[1:] >= starts[:-1]):  # increasing t: drop repeats in order (np.unique, without its sort)
        starts = starts[np.concatenate(([True], starts[1:] != starts[:-1]))]
    else:
        starts = np.unique(starts)
    starts = starts[starts < n]
    ends = np.append(starts[1:], n) - 1
    counts = ends - starts + 1
    if np.isnan(y).any():  # fmin/fmax skip NaN; on NaN-free data minimum/maximum give the same, much faster
        lows, highs = np.fmin.reduceat(y, starts), np.fmax.reduceat(y, starts)
    else:
        lows, highs = np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)
    position = np.arange(n)
    # first index in each bin where the bin's min (max) occurs; n where the bin is all NaN
    first_low = np.minimum.reduceat(np.where(y == np.repeat(lows, counts), position, n), starts)
    first_high = np.minimum.reduceat(np.where(y == np.repeat(highs, counts), position, n), starts)
    keep = np.zeros(n, dtype=bool)  # the sorted union of the indices (np.unique, without its sort)
    for indices in (starts, ends, first_low[first_low < n], first_high[first_high < n]):
        keep[indices] = True
    return t[keep], y[keep]


def pixel_columns(fig: Figure, *, dpi: float | None = None) -> int:
    """The number of pixel columns across the figure (an upper bound of any axis' width)."""
    width_in = fig.get_size_inches()[0]
    return max(round(width_in * max(dpi or fig.get_dpi(), 72.0)), 100)


def new_figure(
    nrows: int,
    ncols: int = 1,
    *,
    title: str | None = None,
    width: float = DEFAULT_WIDTH_IN,
    height: float | None = None,
    sharex: bool = True,
    dpi: float | None = None,
) -> tuple[Figure, np.ndarray]:
    """A constrained-layout ``Figure`` (no pyplot) with a grid of axes; returns (fig, axes 2-D).

    ``dpi``: the figure's own resolution, at which its layout is computed (matplotlib's
    default if None); a PNG written at this dpi costs one render instead of two.
    """
    from matplotlib.figure import Figure

    height = height if height is not None else 1.0 + 2.0 * nrows
    fig = Figure(figsize=(width, height), layout="constrained", dpi=dpi)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    if title:
        fig.suptitle(title)
    return fig, axes


def style_axis(ax: Axes, *, ylabel: str | None = None, xlabel: str | None = None, zero_line: bool = False) -> None:
    """The common look: light grid, labels, optional zero line."""
    if zero_line:
        ax.axhline(0.0, color="0.6", lw=0.6)
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    if xlabel is not None:
        ax.set_xlabel(xlabel)
    ax.grid(True, alpha=0.3)


def plot_line(ax: Axes, t: npt.ArrayLike, y: npt.ArrayLike, *, n_bins: int, **options: Any) -> list[Line2D]:
    """``ax.plot`` of a line thinned to ``n_bins`` pixel columns (:func:`pixel_columns`) with the
    common line width. Each pixel column gets two bins: antialiasing draws at sub-pixel
    positions, and with one bin 5 % of the line's pixels change, with two 0.5 %."""
    t_thin, y_thin = decimate_minmax(np.asarray(t, dtype=float), np.asarray(y, dtype=float), 2 * n_bins)
    return ax.plot(t_thin, y_thin, **{"lw": LINE_WIDTH, **options})


def check_format(path: str | os.PathLike, fmt: str | None = None) -> str:
    """The figure format of ``path`` (its suffix) or ``fmt``; CosimError if not one of :data:`FIGURE_FORMATS`."""
    chosen = (fmt or Path(path).suffix.lstrip(".")).lower()
    if chosen not in FIGURE_FORMATS:
        raise CosimError(
            f"figure file {str(path)!r}: unknown format {chosen or '(no suffix)'!r}; expected one of "
            + ", ".join(f".{f}" for f in FIGURE_FORMATS)
        )
    return chosen


def freeze_layout(fig: Figure) -> None:
    """Lay ``fig`` out once, at its own dpi, and keep that layout (drop its layout engine).

    An active engine would lay the figure out again at every render, from the previous
    render's positions, so the bytes would depend on which formats were rendered before.
    Runs the engine as ``Figure.draw`` would (not a whole draw: only the text extents and
    tick labels it measures) and then removes it: with no engine at all (not the
    placeholder of ``set_layout_engine("none")``), ``savefig`` does not draw the figure
    once more, with rendering disabled, before it renders it.
    """
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    engine = fig.get_layout_engine()
    if engine is None:
        return
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)  # the engine measures text with the Agg renderer at the figure's dpi
    if fig.axes:  # as Figure.draw does
        try:
            engine.execute(fig)
        except ValueError:  # as Figure.draw does (a figure too small for its decorations)
            pass
    with matplotlib.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)


def figure_bytes(fig: Figure, fmt: str, *, dpi: float = DEFAULT_DPI) -> bytes:
    """Render ``fig`` to bytes in ``fmt`` (png, pdf, svg), deterministically for pdf and svg.

    The first call lays the figure out at its own dpi (:func:`freeze_layout`); each call
    then costs one draw of the figure.
    """
    import matplotlib

    if fmt not in FIGURE_FORMATS:
        raise CosimError(f"unknown figure format {fmt!r}; expected one of {', '.join(FIGURE_FORMATS)}")
    freeze_layout(fig)
    metadata = {
        "png": {"Software": None},
        "pdf": {"CreationDate": None, "ModDate": None, "Producer": None},
        "svg": {"Date": None},
    }[fmt]
    buffer = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": SVG_HASHSALT, "svg.fonttype": "path"}):
        fig.savefig(buffer, format=fmt, dpi=dpi, metadata=metadata)
    return buffer.getvalue()


def save_figure_as(fig: Figure, path: str | os.PathLike, *, dpi: float = DEFAULT_DPI, fmt: str | None = None) -> Path:
    """Write ``fig`` to ``path`` atomically in the format of its suffix (or ``fmt``)."""
    from cosim.results.writes import atomic_open

    chosen = check_format(path, fmt)
    data = figure_bytes(fig, chosen, dpi=dpi)
    with atomic_open(path, "wb") as handle:
        handle.write(data)
    return Path(path)


def plot_columns(
    runs: Sequence[tuple[str, Mapping[str, np.ndarray]]],
    columns: Sequence[str],
    *,
    units: Mapping[str, str] | None = None,
    descriptions: Mapping[str, str] | None = None,
    title: str | None = None,
    width: float = DEFAULT_WIDTH_IN,
    dpi: float = DEFAULT_DPI,
) -> Figure:
    """One panel per column, every run a line in it (a matplotlib ``Figure``).

    Parameters
    ----------
    runs : sequence of (label, data)
        ``data`` maps column names to arrays and holds ``time`` (s).
    columns : sequence of str
        The columns to draw, one panel each, in order.
    units, descriptions : mapping, optional
        Column -> unit (as in metadata.json) / description (shown as the panel title
        when a single column is drawn).
    title : str, optional
        Figure title.
    """
    from cosim.report.labels import with_unit

    units = units or {}
    fig, axes = new_figure(len(columns), title=title, width=width, height=1.2 + 2.2 * len(columns))
    n_bins = pixel_columns(fig, dpi=dpi)
    for ax, column in zip(axes[:, 0], columns, strict=True):
        for label, data in runs:
            if column in data:
                plot_line(ax, data["time"], data[column], n_bins=n_bins, label=label)
        style_axis(ax, ylabel=with_unit(column, units.get(column, "")))
        if len(runs) > 1 or len(columns) == 1:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")
        if descriptions and len(columns) == 1 and descriptions.get(column):
            ax.set_title(descriptions[column], fontsize="small")
    axes[-1, 0].set_xlabel("time (s)")
    return fig


def labels_of(paths: Iterable[Path]) -> list[str]:
    """Short labels for run folders: the parts of their paths that differ."""
    paths = [Path(p).resolve() for p in paths]
    if len(paths) <= 1:
        return [p.name for p in paths]
    parts = [p.parts for p in paths]
    common = 0
    while all(len(x) > common for x in parts) and len({x[common] for x in parts}) == 1:
        common += 1
    return ["/".join(x[common:]) or p.name for x, p in zip(parts, paths, strict=True)]
