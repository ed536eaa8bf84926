"""Vectorised shortest round-trip formatting of float64 columns, byte for byte ``repr``.

Python's ``repr(float)`` gives the shortest decimal string that parses back to the
same double (David Gay's algorithm): fixed notation when the decimal exponent X of
the leading digit satisfies -4 <= X < 16 (``.0`` appended to integral values),
scientific notation otherwise with at least two exponent digits (``1e-05``,
``1.5e+16``). Calling ``repr`` on the 1.5 million floats of a 60 s result is most of
the cost of writing it. Arrow's float-to-string cast (C++, the double-conversion
library's ``ToShortest``) produces the same shortest digits several times faster,
in a layout that differs from Python's only for: integral values below 1e9 (no
``.0``), X in [-9, -5] (fixed notation for -6 and -5, a one-digit exponent for -9 to
-7) and X in [10, 15] (scientific notation).

:func:`format_shortest` keeps Arrow's text where the layouts agree and formats the
elements of those bands (chosen from the values, with a margin around each band
edge) with ``repr`` itself, so every cell is byte-identical to ``repr`` (tested on
random bit patterns over every exponent, signed zeros, integers, subnormals and
non-finite values).
"""

from __future__ import annotations

import numpy as np

#: |x| bands where Arrow's layout differs from Python's, widened by a margin so that
#: a value whose shortest digits round across a band edge is still formatted by repr.
_REPR_BANDS: tuple[tuple[float, float], ...] = ((0.9e-10, 1.1e-4), (0.9e9, 1.1e17))
#: integral values below this are written by Arrow without '.0'
_INTEGRAL_BELOW = 1.1e9


def _needs_repr(values: np.ndarray) -> np.ndarray:
    magnitude = np.abs(values)
    mask = (magnitude < _INTEGRAL_BELOW) & (values == np.floor(values))
    for low, high in _REPR_BANDS:
        mask |= (magnitude >= low) & (magnitude < high)
    return mask


def format_shortest(values: np.ndarray):
    """The ``repr`` of every element of a 1-D float64 array, as a ``pyarrow`` string array.

    Parameters
    ----------
    values : ndarray of float64, shape (n,)

    Returns
    -------
    pyarrow.StringArray
        ``result[i].as_py() == repr(float(values[i]))`` for every i.
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    values = np.ascontiguousarray(values, dtype=np.float64)
    if values.size and (np.all(values == values[0]) or np.all(np.isnan(values))):
        # a constant column (zeros, NaN for a signal the controller lacks): one repr
        return pa.array(np.full(values.size, repr(float(values[0])), dtype=object), type=pa.string())
    with np.errstate(invalid="ignore"):
        by_repr = _needs_repr(values)
    text = pa.array(values).cast(pa.string())
    if by_repr.any():
        replacements = pa.array([repr(v) for v in values[by_repr].tolist()], type=pa.string())
        text = pc.replace_with_mask(text, pa.array(by_repr), replacements)
    return text


def csv_rows(block: np.ndarray) -> str:
    """Rows of a 2-D float64 block as CSV text (``,`` between cells, ``\\n`` after each row).

    Each cell is ``repr(float(cell))`` (see :func:`format_shortest`).
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    n_rows, n_cols = block.shape
    if n_rows == 0:
        return ""
    columns = [format_shortest(block[:, j]) for j in range(n_cols)]
    # "a,b,...,z" and "" joined by "\n": every row ends with a newline; the rows' bytes
    # are then one contiguous Arrow buffer, decoded once (no Python string per row)
    rows = pc.binary_join_element_wise(*columns, ",") if n_cols > 1 else columns[0]
    lines = pc.binary_join_element_wise(rows, pa.scalar(""), "\n")
    offsets = np.frombuffer(lines.buffers()[1], dtype=np.int32, count=len(lines) + 1, offset=4 * lines.offset)
    return lines.buffers()[2].to_pybytes()[offsets[0] : offsets[-1]].decode("ascii")
