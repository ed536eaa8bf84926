"""The largest difference between runs, column by column, on a common time grid.

Grids: when both runs have the same communication points (same length, times equal
to 1e-9 relative), the rows are compared one to one. Otherwise the second run is
interpolated linearly onto the first run's points inside the interval both cover
(``max(t0) .. min(t_end)``); points outside it are not compared, and the result says
so (:attr:`GridComparison.note`). Linear interpolation of a zero-order-hold input
(``u``) between two grids smears its steps: a difference there is partly the grid's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cosim.report.folders import RunFolder


@dataclass(frozen=True)
class ColumnDifference:
    """The largest ``|b - a|`` of one column.

    Attributes
    ----------
    column : str
    max_abs : float or None
        ``None`` when no row has a finite value in both runs.
    time : float or None
        The (first) time of the largest difference (s, the first run's clock).
    nan_mismatch : int
        Rows where exactly one of the two values is NaN (e.g. a controller signal one
        run has and the other has not).
    unit : str
    """

    column: str
    max_abs: float | None
    time: float | None
    nan_mismatch: int
    unit: str


@dataclass(frozen=True)
class GridComparison:
    """How two runs' grids were matched, and the differences."""

    same_grid: bool
    compared_rows: int
    t_start: float
    t_end: float
    note: str
    differences: tuple[ColumnDifference, ...]


def same_grid(t_a: np.ndarray, t_b: np.ndarray) -> bool:
    """Whether two time vectors are the same communication points (1e-9 relative)."""
    if t_a.shape != t_b.shape:
        return False
    scale = max(1.0, float(np.max(np.abs(t_a))) if t_a.size else 1.0)
    return bool(np.all(np.abs(t_a - t_b) <= 1e-9 * scale))


def diff_runs(a: RunFolder, b: RunFolder, columns: Sequence[str]) -> GridComparison:
    """The largest difference of each column of ``b`` from ``a`` (module docstring for grids)."""
    t_a, t_b = a.data["time"], b.data["time"]
    if same_grid(t_a, t_b):
        rows = np.ones(t_a.size, dtype=bool)
        values_b = {c: b.data[c] for c in columns}
        note = f"same grid ({t_a.size} rows)"
        matched = True
    else:
        lo = max(t_a[0], t_b[0]) if t_a.size and t_b.size else math.nan
        hi = min(t_a[-1], t_b[-1]) if t_a.size and t_b.size else math.nan
        rows = (t_a >= lo) & (t_a <= hi)
        values_b = {c: np.interp(t_a, t_b, b.data[c]) if t_b.size else np.full(t_a.size, np.nan) for c in columns}
        note = (
            (
                f"different grids ({t_a.size} rows over [{t_a[0]:g}, {t_a[-1]:g}] s vs {t_b.size} rows over "
                f"[{t_b[0]:g}, {t_b[-1]:g}] s): the second run interpolated linearly onto the first's "
                f"{int(rows.sum())} points in [{lo:g}, {hi:g}] s"
            )
            if t_a.size and t_b.size
            else "one run has no rows"
        )
        matched = False
    differences = []
    units = a.units
    for column in columns:
        va = a.data[column][rows]
        vb = values_b[column][rows]
        finite = np.isfinite(va) & np.isfinite(vb)
        mismatch = int(np.sum(np.isnan(va) != np.isnan(vb)))
        if not finite.any():
            differences.append(ColumnDifference(column, None, None, mismatch, units.get(column, "")))
            continue
        delta = np.where(finite, np.abs(vb - va), -np.inf)
        k = int(np.argmax(delta))
        differences.append(
            ColumnDifference(column, float(delta[k]), float(t_a[rows][k]), mismatch, units.get(column, ""))
        )
    t_rows = t_a[rows]
    return GridComparison(
        same_grid=matched,
        compared_rows=int(rows.sum()),
        t_start=float(t_rows[0]) if t_rows.size else math.nan,
        t_end=float(t_rows[-1]) if t_rows.size else math.nan,
        note=note,
        differences=tuple(differences),
    )


def format_differences(label_a: str, label_b: str, comparison: GridComparison) -> str:
    """The differences as aligned lines for the terminal."""
    lines = [f"{label_b} - {label_a}: {comparison.note}"]
    width = max([len(d.column) for d in comparison.differences] + [6])
    for d in comparison.differences:
        if d.max_abs is None:
            text = "no finite value in both runs"
        else:
            text = f"{d.max_abs:.6g} {d.unit}".rstrip() + f"  at t = {d.time:g} s"
        if d.nan_mismatch:
            text += f"  (NaN in one run only at {d.nan_mismatch} rows)"
        lines.append(f"  {d.column:<{width}}  max |Δ| = {text}")
    return "\n".join(lines)
