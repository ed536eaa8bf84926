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

:func:`format_shortest` keeps Arrow's text where the layouts agree and rewrites the
first two bands with regular expressions applied to those elements only, and
formats the third (|x| in [1e9, 1e17): rare in a result) with ``repr`` itself (the
bands are chosen from the values, with a margin around each edge), so every cell is byte-identical to ``repr`` (tested
on random bit patterns over every exponent, signed zeros, integers, subnormals and
non-finite values).
"""

from __future__ import annotations

import ctypes
import functools
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from concurrent.futures import ThreadPoolExecutor

    import pyarrow as pa

#: |x| band where Arrow writes scientific and Python fixed notation, widened by a
#: margin so that a value whose shortest digits round across an edge is inside it:
#: formatted by repr itself.
_REPR_BAND = (0.9e9, 1.1e17)
#: |x| band of X in [-9, -5] (margin included): Arrow's text rewritten by _REWRITES
_SMALL_BAND = (0.9e-10, 1.1e-4)
#: integral values below this are written by Arrow without '.0' (also by _REWRITES)
_INTEGRAL_BELOW = 1.1e9

# Arrow -> Python layout for the small band and integral values, in order (RE2).
_REWRITES: tuple[tuple[str, str], ...] = (
    # X = -6 and X = -5: Arrow writes fixed notation, Python scientific
    (r"^(-?)0\.00000([1-9])$", r"\1\2e-06"),
    (r"^(-?)0\.00000([1-9])(\d+)$", r"\1\2.\3e-06"),
    (r"^(-?)0\.0000([1-9])$", r"\1\2e-05"),
    (r"^(-?)0\.0000([1-9])(\d+)$", r"\1\2.\3e-05"),
    # Python pads the exponent to two digits (RE2: "\10" is group 1, then "0")
    (r"e([+-])(\d)$", r"e\10\2"),
    # integral values in fixed notation (0 and -0 included) get '.0'
    (r"^(-?\d+)$", r"\1.0"),
)


def _masks(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    magnitude = np.abs(values)
    by_rewrite = (magnitude < _INTEGRAL_BELOW) & (values == np.floor(values))
    by_rewrite |= (magnitude >= _SMALL_BAND[0]) & (magnitude < _SMALL_BAND[1])
    by_repr = (magnitude >= _REPR_BAND[0]) & (magnitude < _REPR_BAND[1])
    return by_rewrite & ~by_repr, by_repr


# Arrow arrays are built from their buffers: pa.array and pa.scalar look for pandas
# objects first and so import pandas (most of a second), which a run does not need.


def _float64_array(values: np.ndarray) -> pa.Array:
    import pyarrow as pa

    return pa.Array.from_buffers(pa.float64(), values.size, [None, pa.py_buffer(values)])


def _bool_array(mask: np.ndarray) -> pa.Array:
    import pyarrow as pa

    bits = np.packbits(mask, bitorder="little")
    return pa.Array.from_buffers(pa.bool_(), mask.size, [None, pa.py_buffer(bits)])


def _string_array(texts: list[str], *, repeat: int = 1) -> pa.StringArray:
    """An Arrow string array of the ASCII ``texts`` (each ``repeat`` times, for one text)."""
    import pyarrow as pa

    if repeat > 1:
        (text,) = texts
        data = text.encode("ascii") * repeat
        offsets = np.arange(repeat + 1, dtype=np.int32) * len(text)
    else:
        data = "".join(texts).encode("ascii")
        offsets = np.zeros(len(texts) + 1, dtype=np.int32)
        np.cumsum([len(t) for t in texts], out=offsets[1:])
    return pa.Array.from_buffers(pa.string(), offsets.size - 1, [None, pa.py_buffer(offsets), pa.py_buffer(data)])


def _arrow_texts(values: np.ndarray) -> pa.StringArray:
    """Arrow's shortest texts of ``values``, with repr's own where Arrow's notation differs in
    more than a rewrite of the text (:data:`_REPR_BAND`); the rewrites are left to the caller."""
    import pyarrow as pa
    import pyarrow.compute as pc

    values = np.ascontiguousarray(values, dtype=np.float64)
    if values.size and (np.all(values == values[0]) or np.all(np.isnan(values))):
        return _string_array([repr(float(values[0]))], repeat=values.size)
    with np.errstate(invalid="ignore"):
        magnitude = np.abs(values)
        by_repr = (magnitude >= _REPR_BAND[0]) & (magnitude < _REPR_BAND[1])
    text = _float64_array(values).cast(pa.string())
    if by_repr.any():
        replacements = _string_array([repr(v) for v in values[by_repr].tolist()])
        text = pc.replace_with_mask(text, _bool_array(by_repr), replacements)
    return text


def format_shortest(values: np.ndarray) -> pa.StringArray:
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
        return _string_array([repr(float(values[0]))], repeat=values.size)
    with np.errstate(invalid="ignore"):
        by_rewrite, by_repr = _masks(values)
    text = _float64_array(values).cast(pa.string())
    if by_rewrite.any():
        subset = pc.filter(text, _bool_array(by_rewrite))
        for pattern, replacement in _REWRITES:
            subset = pc.replace_substring_regex(subset, pattern=pattern, replacement=replacement)
        text = pc.replace_with_mask(text, _bool_array(by_rewrite), subset)
    if by_repr.any():
        replacements = _string_array([repr(v) for v in values[by_repr].tolist()])
        text = pc.replace_with_mask(text, _bool_array(by_repr), replacements)
    return text


#: Blocks of at least this many cells are formatted in two halves at once (see csv_rows).
PARALLEL_CELLS = 16384
_HALF_POOL: ThreadPoolExecutor | None = None


def _half_pool() -> ThreadPoolExecutor:
    """The one thread that formats a block's second half (created on first use)."""
    global _HALF_POOL
    if _HALF_POOL is None:
        from concurrent.futures import ThreadPoolExecutor

        _HALF_POOL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="csv-format")
    return _HALF_POOL


def csv_rows(block: np.ndarray) -> str:
    """Rows of a 2-D float64 block as CSV text (``,`` between cells, ``\\n`` after each row).

    Each cell is ``repr(float(cell))`` (see :func:`format_shortest`). A block of at
    least :data:`PARALLEL_CELLS` cells on a machine with more than one CPU is cut in
    two halves of rows, formatted at the same time (Arrow's kernels release the GIL;
    measured 2.1 times faster on two cores) and joined in order: the same text.
    """
    n_rows, n_cols = block.shape
    if n_rows >= 2 and n_rows * n_cols >= PARALLEL_CELLS and (os.cpu_count() or 1) > 1:
        middle = n_rows // 2
        second = _half_pool().submit(_csv_rows_serial, block[middle:])
        first = _csv_rows_serial(block[:middle])
        return first + second.result()
    return _csv_rows_serial(block)


def _csv_rows_serial(block: np.ndarray) -> str:
    n_rows, n_cols = block.shape
    if n_rows == 0:
        return ""
    # one formatting pass over the whole block, column after column: Arrow's per-call
    # overhead is paid once per block instead of once per column; then one C pass lays the
    # texts out as repr does and joins them into rows (csrc/csv_rows.c)
    text = _arrow_texts(np.ascontiguousarray(block.T).reshape(-1))
    offsets = np.frombuffer(text.buffers()[1], dtype=np.int32, count=len(text) + 1, offset=4 * text.offset)
    data = text.buffers()[2]
    if text.offset or not offsets.flags.c_contiguous:
        offsets = np.ascontiguousarray(offsets)
    out = ctypes.create_string_buffer(int(offsets[-1] - offsets[0]) + 3 * n_rows * n_cols + 1)
    n = csv_library().cosim_csv_rows(
        offsets.ctypes.data, data.address if data is not None else None, n_rows, n_cols, out
    )
    return out.raw[:n].decode("ascii")


#: The C pass of :func:`csv_rows` (``csrc/csv_rows.c``).
SOURCES = tuple(sorted(Path(__file__).resolve().with_name("csrc").glob("*.[ch]")))


@functools.cache
def csv_library() -> ctypes.CDLL:
    """The C pass of :func:`csv_rows`, built on first use (``make kernels`` builds it ahead)."""
    from cosim.fmi.c_library import c_library

    library = c_library("cosim_csv_rows", SOURCES, "the CSV rows' C pass (cosim/results/csrc)")
    library.cosim_csv_rows.restype = ctypes.c_int64
    library.cosim_csv_rows.argtypes = [
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_int64,
        ctypes.c_int64,
        ctypes.c_char_p,
    ]
    return library


if __name__ == "__main__":  # make kernels: build the library if missing, print where it is
    print(csv_library()._name)  # noqa: SLF001 (ctypes keeps the library's path there only)
