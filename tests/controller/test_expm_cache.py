"""controller.expm_cache: the reference model's matrix exponential, cached bit for bit."""

import numpy as np
import pytest
import scipy.linalg

from controller.expm_cache import cached_expm


def _matrix(seed: int = 3, n: int = 9) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(scale=0.4, size=(n, n))


def test_a_miss_then_a_hit_give_the_bits_of_scipy(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_CACHE_DIR", str(tmp_path))
    M = _matrix()
    expected = scipy.linalg.expm(M)
    first = cached_expm(M)
    entries = list((tmp_path / "expm").glob("*.npy"))
    assert len(entries) == 1
    second = cached_expm(M.copy())
    np.testing.assert_array_equal(first, expected)
    np.testing.assert_array_equal(second, expected)
    # a matrix differing in its last bit is another entry
    other = M.copy()
    other[0, 0] = np.nextafter(other[0, 0], np.inf)
    np.testing.assert_array_equal(cached_expm(other), scipy.linalg.expm(other))
    assert len(list((tmp_path / "expm").glob("*.npy"))) == 2


def test_the_closed_form_of_a_rotation(tmp_path, monkeypatch):
    # exp([[0, w], [-w, 0]] t) = [[cos wt, sin wt], [-sin wt, cos wt]]
    monkeypatch.setenv("COSIM_CACHE_DIR", str(tmp_path))
    w, t = 2.0, 0.3
    for _ in range(2):  # the miss, then the hit
        E = cached_expm(np.array([[0.0, w], [-w, 0.0]]) * t)
        np.testing.assert_allclose(E, [[np.cos(w * t), np.sin(w * t)], [-np.sin(w * t), np.cos(w * t)]], atol=1e-15)


@pytest.mark.parametrize("damage", ["other numbers", "not an array", "wrong shape"])
def test_a_damaged_entry_is_computed_afresh_and_replaced(tmp_path, monkeypatch, damage):
    monkeypatch.setenv("COSIM_CACHE_DIR", str(tmp_path))
    M = _matrix(5)
    cached_expm(M)
    (entry,) = (tmp_path / "expm").glob("*.npy")
    if damage == "other numbers":
        np.save(entry, scipy.linalg.expm(M) * (1 + 1e-6))
    elif damage == "not an array":
        entry.write_bytes(b"torn")
    else:
        np.save(entry, np.eye(3))
    np.testing.assert_array_equal(cached_expm(M), scipy.linalg.expm(M))
    np.testing.assert_array_equal(np.load(entry), scipy.linalg.expm(M))  # replaced


def test_off_disables_it_and_bad_input_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_CACHE_DIR", "off")
    M = _matrix(7, 4)
    np.testing.assert_array_equal(cached_expm(M), scipy.linalg.expm(M))
    with pytest.raises(ValueError, match=r"expected a square matrix, got shape \(2, 3\)"):
        cached_expm(np.zeros((2, 3)))
