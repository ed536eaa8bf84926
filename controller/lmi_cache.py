"""A persistent cache of :func:`controller.design.lmi_design` answers.

The LMI of eq. (44)-(45) is a semidefinite program: solving it (cvxpy + CLARABEL)
costs 1-3 s and importing cvxpy another second, on every run, for an answer that
depends only on the design model and the options. :func:`cached_lmi_design` keys
each answer by a SHA-256 of

- ``A`` and ``B`` as float64 bytes (after :func:`controller.design.as_system`),
- every option of :func:`~controller.design.lmi_design` (defaults filled in, floats
  by their exact ``repr``),
- the versions of cvxpy, the solver and this cache's format,

so an entry is reused only for a bit-identical problem solved by the same software,
and returns the stored :class:`~controller.design.LmiDesign` bit for bit. A hit is
checked again before use (shape, finiteness, ``H = K Q^-1`` and the decay rate);
an entry that fails, or cannot be read, is solved afresh and replaced.

Where: ``$COSIM_CACHE_DIR/lmi`` if ``COSIM_CACHE_DIR`` is set, else
``$XDG_CACHE_HOME/cosim/lmi``, else ``~/.cache/cosim/lmi`` (what pip, numba and
matplotlib do). ``COSIM_CACHE_DIR=off`` (or an empty value) disables the cache.
Entries are ``.npz`` files written atomically (a temporary file in the same folder,
then ``os.replace``), so concurrent runs never read half an entry; a folder that
cannot be written only costs the fresh solve.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import inspect
import json
import math
import os
import secrets
import stat
from pathlib import Path
from typing import Any

import numpy as np

from controller.design import as_system, closed_loop_poles
from controller.design_lmi import LmiDesign, lmi_design

#: bumped whenever the stored fields or the key change
CACHE_FORMAT = 1
_ARRAYS = ("H", "Q", "K", "P", "poles")
_SCALARS = ("alpha_d", "q_min", "margin", "weight_q", "h_max", "condition_Q", "solver", "status")


def cache_dir(kind: str = "lmi") -> Path | None:
    """The cache folder of ``kind`` (``lmi``; ``expm`` for :mod:`controller.expm_cache`),
    or None when disabled (``COSIM_CACHE_DIR=off`` or empty)."""
    configured = os.environ.get("COSIM_CACHE_DIR")
    if configured is not None:
        if configured.strip() in ("", "off", "0", "none"):
            return None
        return Path(configured).expanduser() / kind
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "cosim" / kind


def file_signature(path: str | os.PathLike) -> tuple[int, ...] | None:
    """A regular file's stat signature (device, inode, size, modification and change
    times in ns: what git's index trusts to tell that a file changed), None if there is
    none. For the per-process memories of files read once (LMI answers, FMU checks)."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    if not stat.S_ISREG(st.st_mode):
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


@functools.cache
def package_version(package: str) -> str:
    """The installed version of ``package`` (``"absent"`` if it is not installed).

    Read once per process: reading a package's metadata costs about 20 ms, and a
    sweep's child asks for it in every sample (two caches' keys)."""
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "absent"


#: lmi_design's keyword-only options and their defaults (part of every key)
_OPTION_DEFAULTS = {
    name: p.default for name, p in inspect.signature(lmi_design).parameters.items() if p.kind is p.KEYWORD_ONLY
}


def _options_with_defaults(options: dict[str, Any]) -> dict[str, Any]:
    unknown = set(options) - set(_OPTION_DEFAULTS)
    if unknown:
        raise TypeError(f"lmi_design() got unexpected keyword arguments {sorted(unknown)}")
    return {name: options.get(name, default) for name, default in _OPTION_DEFAULTS.items()}


def cache_key(A: Any, B: Any, **options: Any) -> str:
    """SHA-256 (hex) of the problem: A, B, every option of ``lmi_design``, software versions."""
    A_arr, B_arr = as_system(A, B)
    resolved = _options_with_defaults(options)
    described = {
        name: (repr(float(v)) if isinstance(v, (int, float)) and not isinstance(v, bool) else repr(v))
        for name, v in sorted(resolved.items())
    }
    solver = str(resolved["solver"]).lower()
    header = json.dumps(
        {
            "format": CACHE_FORMAT,
            "shape": [list(A_arr.shape), list(B_arr.shape)],
            "options": described,
            "cvxpy": package_version("cvxpy"),
            solver: package_version(solver),
            "numpy": np.__version__,
        },
        sort_keys=True,
    ).encode()
    digest = hashlib.sha256(header)
    digest.update(np.ascontiguousarray(A_arr, dtype="<f8").tobytes())
    digest.update(np.ascontiguousarray(B_arr, dtype="<f8").tobytes())
    return digest.hexdigest()


def _load(path: Path, A: np.ndarray, B: np.ndarray) -> LmiDesign | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: np.array(data[name]) for name in _ARRAYS}
            scalars = json.loads(str(data["scalars"]))
    except (OSError, KeyError, ValueError):
        return None
    n = A.shape[0]
    H, Q, K = arrays["H"], arrays["Q"], arrays["K"]
    if (
        H.shape != (n,)
        or Q.shape != (n, n)
        or K.shape != (n,)
        or not all(np.all(np.isfinite(arrays[name])) for name in ("H", "Q", "K", "P"))
    ):
        return None
    # the entry must still be an answer to this problem: H = K Q^-1, poles left of -alpha_d
    if not np.allclose(Q @ H, K, rtol=1e-9, atol=1e-12 * max(1.0, float(np.max(np.abs(K))))):
        return None
    if float(np.max(closed_loop_poles(A, B, H).real)) >= -float(scalars["alpha_d"]) + 1e-6 * max(
        1.0, float(np.max(np.abs(arrays["poles"])))
    ):
        return None
    return LmiDesign(H=H, Q=Q, K=K, P=arrays["P"], poles=arrays["poles"], **scalars)


def _store(path: Path, design: LmiDesign) -> None:
    scalars = {name: getattr(design, name) for name in _SCALARS}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
    try:
        with open(tmp, "xb") as handle:
            np.savez(handle, scalars=np.array(json.dumps(scalars)), **{name: getattr(design, name) for name in _ARRAYS})
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def cached_lmi_design(A: Any, B: Any, **options: Any) -> LmiDesign:
    """:func:`controller.design.lmi_design` through the cache (same arguments, same answer).

    Returns the stored answer when this exact problem was solved before by the same
    software, else solves it (importing cvxpy) and stores the answer. Errors of
    :func:`~controller.design.lmi_design` (bad options, infeasible problems) are
    raised as by it, and never cached.
    """
    A_arr, B_arr = as_system(A, B)
    folder = cache_dir()
    if folder is None:
        return lmi_design(A, B, **options)
    path = folder / f"{cache_key(A_arr, B_arr, **options)}.npz"
    signature = file_signature(path)
    known = _READ.get(str(path))
    if known is not None and signature is not None and known[0] == signature:
        return known[1]
    design = _load(path, A_arr, B_arr) if signature is not None else None
    if design is None:
        design = lmi_design(A, B, **options)
        if all(math.isfinite(float(x)) for x in design.H):
            try:
                _store(path, design)
            except OSError:
                pass  # a read-only or full cache folder costs only the next solve
            signature = file_signature(path)
    if signature is not None:
        for name in _ARRAYS:  # shared by every later call in this process
            getattr(design, name).flags.writeable = False
        _READ[str(path)] = (signature, design)
    return design


#: Entries this process has read or written, by path, with the file's stat signature:
#: a sweep's child designs the same nominal controller for every sample, and reading
#: the .npz back cost 6 ms; an entry replaced or removed since is read again.
_READ: dict[str, tuple[tuple[int, ...], LmiDesign]] = {}
