"""Metrics vs hand and closed-form computations on synthetic signals."""

import math

import numpy as np
import pytest

from cosim.metrics import METRIC_NAMES, MetricOptions, compute_metrics, convergence_time, extract_T_max


def _signals(t, e_d, e_theta, u):
    return {"time": t, "e_d": e_d, "e_theta": e_theta, "u": u}


def test_rmse_and_overshoot_closed_form():
    h = 1e-3
    t = np.arange(0, 40000 + 1) * h  # 0..40 s, whole periods of sin(2 pi t / 4)
    e_d = 0.3 * np.sin(2 * np.pi * t / 4)
    e_theta = np.where(t < 20, 0.5, 0.1)
    m = compute_metrics(_signals(t, e_d, e_theta, np.zeros_like(t)))
    # RMS of A sin over whole periods is A / sqrt 2 (the grid adds one sample: ~1e-5)
    assert m["rmse_e_d"] == pytest.approx(0.3 / math.sqrt(2), rel=1e-4)
    n_before, n_after = 20000, 20001
    assert m["rmse_e_theta"] == pytest.approx(
        math.sqrt((n_before * 0.25 + n_after * 0.01) / (n_before + n_after)), rel=1e-12
    )
    assert m["rmse_ss_e_theta"] == pytest.approx(0.1, rel=1e-12)
    assert m["rmse_ss_e_d"] == pytest.approx(0.3 / math.sqrt(2), rel=1e-4)
    assert m["max_overshoot_e_theta"] == 0.5


def test_convergence_time_exponential_decay_closed_form():
    h = 1e-3
    t = np.arange(0, 30001) * h
    e_d = 0.12 * np.exp(-t / 2.0)  # crosses 0.02 at t = 2 ln 6
    e_theta = -0.34 * np.exp(-t / 3.0)  # crosses 0.02 at t = 3 ln 17
    m = compute_metrics(_signals(t, e_d, e_theta, np.zeros_like(t)), T_max=100.0)
    t_expected = 3 * math.log(17.0)
    assert m["t_c"] == pytest.approx(t_expected, abs=h)
    assert m["t_c"] >= t_expected  # the first sample inside, never before the crossing
    assert m["ratio_T_max_t_c"] == pytest.approx(100.0 / m["t_c"])
    # configurable tolerances
    m2 = compute_metrics(
        _signals(t, e_d, e_theta, np.zeros_like(t)),
        options=MetricOptions(tolerance_e_d=0.05, tolerance_e_theta=0.1),
    )
    assert m2["t_c"] == pytest.approx(3 * math.log(3.4), abs=h)


def test_convergence_time_requires_staying_inside_to_the_end():
    t = np.arange(11) * 1.0
    e_d = np.zeros(11)
    e_theta = np.array([0.5, 0.0, 0.0, 0.03, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert convergence_time(t, e_d, e_theta, tolerance_e_d=0.02, tolerance_e_theta=0.02) == 4.0
    e_theta[-1] = 0.021
    assert convergence_time(t, e_d, e_theta, tolerance_e_d=0.02, tolerance_e_theta=0.02) is None
    m = compute_metrics(_signals(t, e_d, e_theta, np.zeros(11)), T_max=10.0)
    assert m["t_c"] is None and m["ratio_T_max_t_c"] is None
    # inside from the start: t_c = 0, ratio undefined; measured from t0
    t2 = 5.0 + t
    assert convergence_time(t2, e_d, 0 * e_theta, tolerance_e_d=0.02, tolerance_e_theta=0.02) == 0.0
    assert compute_metrics(_signals(t2, e_d, 0 * e_theta, np.zeros(11)), T_max=3.0)["ratio_T_max_t_c"] is None


def test_input_metrics_hand_computed():
    h = 0.5
    t = np.arange(5) * h  # 4 applied steps and the final row
    u = np.array([1.0, -2.0, 3.0, 3.0, 100.0])  # the final row's 100 is never applied
    m = compute_metrics(_signals(t, np.zeros(5), np.zeros(5), u))
    assert m["u_max"] == 3.0
    assert m["u_effort"] == pytest.approx((1 + 4 + 9 + 9) * h)
    assert m["chattering"] == pytest.approx(((3 + 5 + 0) / h) / 3)
    # a failed run: every recorded row's input was applied
    mf = compute_metrics(_signals(t, np.zeros(5), np.zeros(5), u), completed=False)
    assert mf["u_max"] == 100.0
    assert mf["u_effort"] == pytest.approx((1 + 4 + 9 + 9 + 10000) * h)


def test_zoh_effort_of_sine_matches_integral():
    h = 1e-3
    t = np.arange(0, 10001) * h
    u = 2.0 * np.sin(t)
    m = compute_metrics(_signals(t, np.zeros_like(t), np.zeros_like(t), u))
    exact = 4.0 * (10.0 / 2 - math.sin(20.0) / 4)  # integral_0^10 4 sin^2
    assert m["u_effort"] == pytest.approx(exact, rel=1e-3)
    assert m["chattering"] == pytest.approx(2.0 * np.mean(np.abs(np.cos(t[:-2] + h / 2))), rel=1e-4)


def test_all_metric_names_present_and_empty_window():
    t = np.arange(11) * 0.1
    m = compute_metrics(_signals(t, t, t, t))
    assert tuple(m) == METRIC_NAMES
    assert m["rmse_ss_e_d"] is None and m["T_max"] is None


def test_extract_T_max():
    assert extract_T_max({"T_max": 106.1}) == 106.1
    assert extract_T_max({"T_max": {"value": 12.0}}) == 12.0
    assert extract_T_max({"T_max": "inf"}) is None
    assert extract_T_max({"T_max": float("inf")}) is None
    assert extract_T_max({}) is None and extract_T_max(None) is None
    assert extract_T_max({"fixed_time_bound": {"applicable": True, "T_max": 46.5}}) == 46.5
    assert extract_T_max({"fixed_time_bound": {"applicable": False, "T_max": 46.5}}) is None
    assert extract_T_max({"fixed_time_bound": {"T_max": "inf"}}) is None


def test_metric_options_validation():
    with pytest.raises(ValueError, match="tolerance_e_d"):
        MetricOptions(tolerance_e_d=0.0)
    with pytest.raises(ValueError, match="steady_start"):
        MetricOptions(steady_start=float("nan"))


def test_missing_metrics_have_one_word_each_in_the_cli_summary():
    from cosim.run.scenario_run import format_summary

    summary = {
        "scenario": "x",
        "status": "completed",
        "rows": 3,
        "units": {"rmse_e_d": "m"},
        "t_c": None,
        "rmse_e_d": 0.25,
        "rmse_e_theta": math.nan,
        "u_max": math.inf,
    }
    lines = {line.split()[0]: line.split(None, 1)[1] for line in format_summary(summary).splitlines()[1:]}
    assert lines["t_c"] == "not converged"
    assert lines["rmse_e_d"] == "0.25 m"
    assert lines["rmse_e_theta"] == lines["u_max"] == lines["chattering"] == "n/a"
    notes = {"rmse_ss_e_d": "steady window starts at 20 s, after the end of the run (last row at 10 s)"}
    lines = format_summary({**summary, "metric_notes": notes}).splitlines()
    assert f"  {'rmse_ss_e_d':<22} n/a ({notes['rmse_ss_e_d']})" in lines


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_convergence_band_includes_its_edge(sign):
    """scenarios.md: |e_d| <= 0.02 m and |e_theta| <= 0.02 rad: an error exactly on the
    tolerance is inside, up to and including the last row."""
    t = np.arange(8) * 0.5
    e_d = sign * np.array([0.3, 0.02, 0.02, 0.0, 0.02, 0.02, 0.02, 0.02])
    e_theta = sign * np.array([0.1, 0.5, 0.02, 0.02, 0.0, 0.02, 0.01, 0.02])
    # both inside (edges included) from row 2 on: t_c = 1.0 s
    assert convergence_time(t, e_d, e_theta, tolerance_e_d=0.02, tolerance_e_theta=0.02) == 1.0
    assert compute_metrics(_signals(t, e_d, e_theta, np.zeros(8)))["t_c"] == 1.0
    # each error alone exactly on its (different) tolerance at every row: t_c = 0
    on_edge = np.full(8, sign * 0.05)
    assert convergence_time(t, on_edge, np.zeros(8), tolerance_e_d=0.05, tolerance_e_theta=0.02) == 0.0
    assert convergence_time(t, np.zeros(8), on_edge, tolerance_e_d=0.02, tolerance_e_theta=0.05) == 0.0
    # just outside at the last row: not converged
    e_theta[-1] = sign * np.nextafter(0.02, 1.0)
    assert convergence_time(t, e_d, e_theta, tolerance_e_d=0.02, tolerance_e_theta=0.02) is None


def test_steady_window_includes_its_start():
    """scenarios.md: the steady window is t >= 20 s; a sample exactly at 20 s is in it."""
    t = np.arange(0, 45) * 0.5  # 0 .. 22 s; t = 20.0 exactly at row 40
    assert t[40] == 20.0
    e_d = np.where(t < 20.0, 1.0, 0.0)
    e_d[40] = 0.4  # the sample at the window's start
    e_theta = np.zeros_like(t)
    e_theta[40] = -0.3
    m = compute_metrics(_signals(t, e_d, e_theta, np.zeros_like(t)))
    # window rows 40..44: values (0.4, 0, 0, 0, 0) and (-0.3, 0, 0, 0, 0)
    assert m["rmse_ss_e_d"] == pytest.approx(math.sqrt(0.16 / 5), rel=1e-15)
    assert m["rmse_ss_e_theta"] == pytest.approx(math.sqrt(0.09 / 5), rel=1e-15)
    # a window starting on a sample and one starting just after it differ by that sample
    later = compute_metrics(
        _signals(t, e_d, e_theta, np.zeros_like(t)), options=MetricOptions(steady_start=np.nextafter(20.0, 21.0))
    )
    assert later["rmse_ss_e_d"] == 0.0 and later["rmse_ss_e_theta"] == 0.0
