"""A persistent cache of small matrix exponentials (``scipy.linalg.expm``).

The reference model's exact step (:meth:`cosim.loop.blocks.ReferenceModel.trajectory`)
needs ``expm`` of one small matrix per run, and importing ``scipy.linalg`` for it
costs about 0.6 s of a run that otherwise takes a few seconds. :func:`cached_expm`
keys each answer by a SHA-256 of the matrix (float64 bytes and shape) and of the
versions of scipy and numpy, so an entry is reused only for a bit-identical matrix
with the same software, and gives the very bits ``scipy.linalg.expm`` gave. A hit is
checked again before use (shape, finiteness, and agreement with a Taylor series by
scaling and squaring to 1e-10, in numpy); an entry that fails or cannot be read is
computed afresh and replaced.

Where: the ``expm`` folder beside the LMI cache (:func:`controller.lmi_cache.cache_dir`:
``$COSIM_CACHE_DIR/expm``, else ``~/.cache/cosim/expm``); ``COSIM_CACHE_DIR=off``
disables it. Entries are ``.npy`` files written atomically.
"""

from __future__ import annotations

import hashlib
import math
import os
import secrets
from pathlib import Path

import numpy as np

from controller.lmi_cache import cache_dir, package_version

__all__ = ["cached_expm"]

_FORMAT = "expm-cache-1"
#: largest matrix kept (entries): the cache is for small systems
_MAX_ENTRIES = 64 * 64


def _key(M: np.ndarray) -> str:
    digest = hashlib.sha256()
    for part in (_FORMAT, repr(M.shape), package_version("scipy"), package_version("numpy")):
        digest.update(part.encode())
        digest.update(b"\0")
    digest.update(M.tobytes())
    return digest.hexdigest()


def _taylor_expm(M: np.ndarray) -> np.ndarray:
    """exp(M) by scaling and squaring of a 20-term Taylor series (the check of a hit)."""
    norm = float(np.max(np.sum(np.abs(M), axis=0))) if M.size else 0.0
    squarings = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    A = M / 2.0**squarings
    term = np.eye(M.shape[0])
    total = term.copy()
    for k in range(1, 21):
        term = term @ A / k
        total += term
    for _ in range(squarings):
        total = total @ total
    return total


def _load(path: Path, M: np.ndarray) -> np.ndarray | None:
    try:
        E = np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        return None
    if E.shape != M.shape or E.dtype != np.float64 or not np.all(np.isfinite(E)):
        return None
    reference = _taylor_expm(M)
    if not np.all(np.isfinite(reference)):
        return None
    if float(np.max(np.abs(E - reference))) > 1e-10 * max(1.0, float(np.max(np.abs(reference)))):
        return None
    return E


def _store(path: Path, E: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
    try:
        with open(tmp, "xb") as handle:
            np.save(handle, E, allow_pickle=False)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def cached_expm(M: np.ndarray) -> np.ndarray:
    """``scipy.linalg.expm(M)`` through the cache: the same bits, without importing scipy on a hit.

    Parameters
    ----------
    M : array_like, shape (n, n)
        A finite square matrix (dimensionless: e.g. a system matrix times the step h).

    Returns
    -------
    numpy.ndarray, shape (n, n)
        A new array.
    """
    M = np.ascontiguousarray(M, dtype=np.float64)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ValueError(f"cached_expm: expected a square matrix, got shape {M.shape}")
    folder = cache_dir("expm") if M.size <= _MAX_ENTRIES and np.all(np.isfinite(M)) else None
    path = folder / f"{_key(M)}.npy" if folder is not None else None
    if path is not None and path.exists():
        hit = _load(path, M)
        if hit is not None:
            return hit
    import scipy.linalg

    E = np.ascontiguousarray(scipy.linalg.expm(M), dtype=np.float64)
    if path is not None and np.all(np.isfinite(E)):
        try:
            _store(path, E)
        except OSError:
            pass  # a read-only or full cache folder costs only the next import of scipy
    return E
