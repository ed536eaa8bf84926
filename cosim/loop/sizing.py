"""How much memory a run needs, checked before anything runs.

The master's recorder (:class:`cosim.loop.observers.Recorder`) holds the whole result
table: one float64 per row and column, allocated at the start, and
:meth:`~cosim.loop.observers.Recorder.result` copies it once at the end. Before the loop
the master also builds, for every row, the reference trajectory (4 floats), the
communication times (1) and the reference input r as a Python list (one float
object and one list slot, 32 bytes). So a run of ``n_rows`` rows and ``n_columns``
columns needs about::

    n_rows * (2 * n_columns * 8 + PER_ROW_OVERHEAD_BYTES)   bytes

at its peak. The streamed CSV is on disk and does not count.

The limit is :data:`MEMORY_FRACTION` (one half) of the machine's physical memory
(``os.sysconf``: page size times physical pages): the loop needs all of it at
once, and the rest is left to the interpreter, the FMU, the figures, and the other
runs of a comparison or sweep (``--jobs``) on the same machine. Available memory
is not used: it changes from moment to moment, and a scenario should be accepted
or refused the same way on the same machine. Where ``os.sysconf`` cannot tell,
nothing is refused.
"""

from __future__ import annotations

import os

from cosim.errors import UsageError
from cosim.loop.columns import BASE_COLUMNS, STANDARD_CONTROLLER_COLUMNS

__all__ = [
    "MEMORY_FRACTION",
    "PER_ROW_OVERHEAD_BYTES",
    "block_bytes_per_row",
    "check_run_fits",
    "check_steps_fit",
    "estimate_run_bytes",
    "format_bytes",
    "memory_limit_bytes",
]

#: Fraction of physical memory one run may need.
MEMORY_FRACTION = 0.5
#: Bytes per row besides the recorded table: reference trajectory (4 x 8), times (8),
#: r as a list of Python floats (24 + 8).
PER_ROW_OVERHEAD_BYTES = 4 * 8 + 8 + 32


def estimate_run_bytes(n_rows: int, n_columns: int, *, block_bytes_per_row: int = 0) -> int:
    """Peak memory (bytes) of a run of ``n_rows`` rows and ``n_columns`` result columns (see
    above), plus ``block_bytes_per_row`` (:func:`block_bytes_per_row`) for its blocks."""
    return int(n_rows) * (2 * int(n_columns) * 8 + PER_ROW_OVERHEAD_BYTES + int(block_bytes_per_row))


def block_bytes_per_row(*, reference_terms: int, fault_terms: int = 0, n_states: int = 4) -> int:
    """Bytes per row the signal blocks hold while the master prepares a run, besides the table.

    The reference model (:class:`cosim.loop.blocks.ReferenceModel`) evaluates its
    exosystem at every row: ``2 m + 1`` columns for ``m`` terms, built as columns and
    stacked (twice that), then the forcing and the blocked recurrence (about five arrays
    of ``n_states``). A sum of sinusoids evaluated at every row (the reference input, the
    actuator fault's time terms) holds its value and two temporaries while it is built.
    """
    reference = 2 * (2 * int(reference_terms) + 1) * 8 + 5 * int(n_states) * 8
    sums = 3 * 8 * (1 + (1 if fault_terms else 0))
    return reference + sums


def memory_limit_bytes() -> int | None:
    """:data:`MEMORY_FRACTION` of physical memory (bytes), or None where ``os.sysconf`` cannot tell."""
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return None
    return int(physical * MEMORY_FRACTION) if physical > 0 else None


def format_bytes(n_bytes: float) -> str:
    """``n_bytes`` in the largest binary unit that keeps it >= 1 (``"218.3 TiB"``)."""
    if n_bytes >= 2**1000:  # past what a float holds: the power of two
        return f"about 2^{int(n_bytes).bit_length() - 1} B"
    value = float(n_bytes)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(value) < 1024.0 or unit == "PiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024.0
    raise AssertionError  # unreachable


def check_run_fits(
    n_rows: int,
    n_columns: int,
    *,
    what: str,
    error: type[Exception] = UsageError,
    block_bytes: int = 0,
) -> None:
    """Refuse a run whose table would not fit in memory, before anything runs.

    Parameters
    ----------
    n_rows, n_columns : int
        Rows (communication points, n_steps + 1) and result columns.
    what : str, keyword-only
        What sets the size, quoted first in the message (e.g. the scenario keys).
    error : exception class, keyword-only
        Raised with the message (a :class:`cosim.errors.CosimError`: exit code 2).
    block_bytes : int, keyword-only
        Bytes per row of the run's blocks (:func:`block_bytes_per_row`); 0 for the table alone.

    Raises
    ------
    error
        Naming ``what``, the row count, the estimated memory and the limit.
    """
    limit = memory_limit_bytes()
    needed = estimate_run_bytes(n_rows, n_columns, block_bytes_per_row=block_bytes)
    if limit is not None and needed > limit:
        blocks = f" and {block_bytes} bytes per row of its signal blocks" if block_bytes else ""
        raise error(
            f"{what}: the run would record {n_rows:,} rows x {n_columns} columns, about "
            f"{format_bytes(needed)} of memory (rows x columns x 8 bytes, held and copied once, plus "
            f"{PER_ROW_OVERHEAD_BYTES} bytes per row of inputs{blocks}); the limit is {format_bytes(limit)} "
            f"({MEMORY_FRACTION:.0%} of this machine's physical memory): choose a larger step or a "
            f"shorter span (at most about {limit // (needed // n_rows):,} rows)"
        )


def check_steps_fit(n_steps: int, *, what: str, error: type[Exception] = UsageError, block_bytes: int = 0) -> None:
    """:func:`check_run_fits` for ``n_steps`` steps before the controller is known (the loader).

    The columns are the master's and the standard controller columns, the least any
    run records; :class:`cosim.loop.master.Master` checks again with the exact count.
    """
    check_run_fits(
        n_steps + 1,
        len(BASE_COLUMNS) + len(STANDARD_CONTROLLER_COLUMNS),
        what=what,
        error=error,
        block_bytes=block_bytes,
    )
