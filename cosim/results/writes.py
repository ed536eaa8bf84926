"""Atomic writers of a run's result files; they only consume the recorded result.

Files (each written atomically: a temporary file in the same folder, then
``os.replace``, so a reader never sees a half-written file):

- ``timeseries.csv``: one header row, ``time`` first, one row per communication
  point, every float as its shortest repr that round-trips exactly (readable by
  ``fmpy.util.read_csv`` and pandas).
- ``metadata.json``: units and descriptions of the columns, the resolved scenario,
  FMU facts, package versions, seeds, status and wall time (assembled by
  :mod:`cosim.run.scenario_run`).
- ``summary.json``: the metrics of :mod:`cosim.metrics`.
- ``fig1_tracking_errors.png`` .. ``fig5_control_input.png``: the paper's Figures 1-5,
  drawn by :mod:`cosim.report.run_figures` (:data:`cosim.results.folder.FIGURE_FILES`
  names them).

The columns' units and descriptions are :mod:`cosim.results.columns`.
"""

from __future__ import annotations

import json
import math
import os
import secrets
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import IO, Any

import numpy as np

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
            line = "{" + ", ".join(_encode_string(str(k)) + ": " + _leaf_text(v) for k, v in value.items()) + "}"
            if len(pad) + len(line) <= _ONE_LINE:
                return line
        items = ",\n".join(inner + _encode_string(str(k)) + ": " + _indented(v, inner) for k, v in value.items())
        return "{\n" + items + "\n" + pad + "}"
    if all(type(v) in _PLAIN_LEAVES for v in value):
        return "[" + ", ".join(map(_leaf_text, value)) + "]"
    return "[\n" + ",\n".join(inner + _indented(v, inner) for v in value) + "\n" + pad + "]"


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
    The cells are formatted column by column by :func:`cosim.results.csv_format.csv_rows`,
    byte-identical to ``repr`` and several times faster than calling it per cell.
    """
    from cosim.results.csv_format import csv_rows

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
