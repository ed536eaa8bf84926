"""The LMI cache: a hit is bit-identical to a fresh solve, any change of the problem misses."""

import os
import subprocess
import sys

import numpy as np
import pytest

from controller.design_lmi import lmi_design
from controller.lmi_cache import cache_dir, cache_key, cached_lmi_design


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_CACHE_DIR", str(tmp_path))
    return tmp_path / "lmi"


def _entries(folder):
    return sorted(folder.glob("*.npz")) if folder.exists() else []


def test_hit_equals_fresh_solve_and_closed_form(cache):
    # scalar closed form (see test_controller_design): q = q_min, H = -(m/(2 q_min) + a + alpha)/b
    a, b, alpha, q_min, margin = 1.0, 2.0, 0.5, 2.0, 1e-3
    options = dict(alpha_d=alpha, q_min=q_min, margin=margin)
    fresh = lmi_design([[a]], [b], **options)
    first = cached_lmi_design([[a]], [b], **options)
    assert len(_entries(cache)) == 1
    second = cached_lmi_design([[a]], [b], **options)
    assert len(_entries(cache)) == 1
    for name in ("H", "Q", "K", "P", "poles"):
        assert np.array_equal(getattr(first, name), getattr(fresh, name)), name
        assert np.array_equal(getattr(second, name), getattr(fresh, name)), name
    assert second.to_dict() == fresh.to_dict()
    assert second.H[0] == pytest.approx(-(margin / (2 * q_min) + a + alpha) / b, abs=1e-6)


def test_a_hit_does_not_solve(cache, monkeypatch):
    A, B = [[0.0, 1.0], [2.0, 0.0]], [0.0, 1.0]
    expected = cached_lmi_design(A, B, alpha_d=1.0)
    import controller.lmi_cache as module

    def fail(*args, **kwargs):
        raise AssertionError("solved again")

    monkeypatch.setattr(module, "lmi_design", fail)
    assert np.array_equal(cached_lmi_design(A, B, alpha_d=1.0).H, expected.H)


@pytest.mark.parametrize(
    "change",
    [
        dict(alpha_d=1.5),
        dict(q_min=2.0),
        dict(margin=1e-5),
        dict(weight_q=1e-2),
        dict(h_max=50.0),
        dict(solver="SCS"),
        dict(cond_max=1e7),
    ],
)
def test_a_changed_option_misses(cache, change):
    A, B = [[0.0, 1.0], [2.0, 0.0]], [0.0, 1.0]
    base = dict(alpha_d=1.0)
    cached_lmi_design(A, B, **base)
    changed = {**base, **change}
    assert cache_key(A, B, **changed) != cache_key(A, B, **base)
    design = cached_lmi_design(A, B, **changed)
    assert len(_entries(cache)) == 2
    assert np.array_equal(design.H, lmi_design(A, B, **changed).H)


def test_a_changed_matrix_by_one_ulp_misses(cache):
    A = np.array([[0.0, 1.0], [2.0, 0.0]])
    B = np.array([0.0, 1.0])
    nudged = A.copy()
    nudged[1, 0] = np.nextafter(2.0, 3.0)
    assert cache_key(A, B) != cache_key(nudged, B)
    assert cache_key(A, B) != cache_key(A, np.array([0.0, np.nextafter(1.0, 2.0)]))
    assert cache_key(A, B, alpha_d=0.5) == cache_key(A.tolist(), B.reshape(2, 1))  # defaults filled in


def test_a_corrupt_or_wrong_entry_is_solved_again(cache):
    A, B = [[0.0, 1.0], [2.0, 0.0]], [0.0, 1.0]
    fresh = cached_lmi_design(A, B, alpha_d=1.0)
    (entry,) = _entries(cache)
    entry.write_bytes(b"not an npz")
    assert np.array_equal(cached_lmi_design(A, B, alpha_d=1.0).H, fresh.H)
    # an entry whose H does not meet the decay rate (a foreign file under this key) is not used
    with np.load(entry) as data:
        stored = {k: data[k] for k in data.files}
    stored["H"] = np.zeros(2)
    stored["K"] = np.zeros(2)
    np.savez(entry.with_suffix(""), **stored)
    assert np.array_equal(cached_lmi_design(A, B, alpha_d=1.0).H, fresh.H)


def test_disabled_and_default_location(monkeypatch, tmp_path):
    monkeypatch.setenv("COSIM_CACHE_DIR", "off")
    assert cache_dir() is None
    cached_lmi_design([[1.0]], [1.0])  # still solves
    monkeypatch.delenv("COSIM_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache_dir() == tmp_path / "cosim" / "lmi"


def test_unknown_option_is_rejected(cache):
    with pytest.raises(TypeError, match="alpha"):
        cached_lmi_design([[1.0]], [1.0], alpha=1.0)


def test_concurrent_writers_leave_a_valid_entry(cache):
    code = (
        "from controller.lmi_cache import cached_lmi_design; "
        "print(cached_lmi_design([[0.0, 1.0], [2.0, 0.0]], [0.0, 1.0], alpha_d=0.7).H.tolist())"
    )
    env = {**os.environ, "COSIM_CACHE_DIR": str(cache.parent)}
    procs = [
        subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True) for _ in range(2)
    ]
    outputs = [p.communicate(timeout=120)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert outputs[0] == outputs[1]
    assert len(_entries(cache)) == 1 and not list(cache.glob(".*.tmp"))
    assert repr(cached_lmi_design([[0.0, 1.0], [2.0, 0.0]], [0.0, 1.0], alpha_d=0.7).H.tolist()) + "\n" == outputs[0]


def test_an_entry_read_once_is_not_read_again_until_it_changes(cache, monkeypatch):
    import controller.lmi_cache as module

    A, B = [[0.0, 1.0], [3.0, 0.0]], [0.0, 1.0]
    first = cached_lmi_design(A, B, alpha_d=1.0)
    reads = []
    real_load = module._load
    monkeypatch.setattr(module, "_load", lambda *args: reads.append(args) or real_load(*args))
    again = cached_lmi_design(A, B, alpha_d=1.0)
    assert reads == [] and again is first  # a sweep's child designs its nominal controller per sample
    assert not again.H.flags.writeable  # shared by every later call: nobody may change it
    (entry,) = _entries(cache)
    entry.write_bytes(b"not an npz")  # replaced since: read again (refused), solved again
    fresh = cached_lmi_design(A, B, alpha_d=1.0)
    assert len(reads) == 1 and fresh is not first and np.array_equal(fresh.H, first.H)
    entry.unlink()
    assert cached_lmi_design(A, B, alpha_d=1.0) is not fresh and len(_entries(cache)) == 1
