"""cosim.requirements: requirements' robustness against values computed by hand, and against rtamt's own
offline interpreter operator by operator.

Closed forms (signals sampled at t_k = k h, every bound a whole number of steps):

* e_d(t) = a exp(-t/T) decreases, so ``always[2, 60] (abs(e_d) <= 0.02)`` has its least
  margin at the window's first sample, t = 2: rho = 0.02 - a exp(-2/T). With a = 0.5,
  T = 0.5: 0.02 - 0.5 e^-4 = 0.0108422 (met); a = 2: 0.02 - 2 e^-4 = -0.0166313 (violated).
* ``eventually[0, 5] (abs(e_d) <= 0.02)``: the largest margin in [0, 5] s, at t = 5:
  0.02 - a exp(-5/T).
* u(t) = 35 sin(pi t / 2) peaks at t = 1 s (a sample at h = 0.01): ``always (abs(u) <= 30)``
  has rho = 30 - 35 = -5.
* the same input saturated at 30 N: rho = 0 exactly; ``<=`` is met, ``<`` is violated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.requirements import FormulaError, check_windows, evaluate, formula_unit, parse_formula, robustness_signal

H = 0.01


def decay(a: float, T: float, stop: float = 60.0, h: float = H) -> dict[str, np.ndarray]:
    t = np.arange(round(stop / h) + 1) * h
    return {"e_d": a * np.exp(-t / T), "e_theta": np.zeros_like(t)}


@pytest.mark.parametrize(("a", "met"), [(0.5, True), (2.0, False)])
def test_always_after_two_seconds_of_a_decaying_error_is_its_margin_at_two_seconds(a, met):
    formula = parse_formula("always[2, 60] (abs(e_d) <= 0.02 and abs(e_theta) <= 0.02)")
    judged = evaluate(formula, decay(a, 0.5), H)
    assert judged.robustness == pytest.approx(0.02 - a * math.exp(-2 / 0.5), rel=1e-12)
    assert judged.satisfied is met


def test_eventually_within_five_seconds_is_the_margin_at_five_seconds():
    judged = evaluate(parse_formula("eventually[0, 5] (abs(e_d) <= 0.02)"), decay(1.0, 1.0), H)
    assert judged.robustness == pytest.approx(0.02 - math.exp(-5.0), rel=1e-12)
    assert judged.satisfied is True


def test_bounds_in_milliseconds_are_the_same_window():
    seconds = evaluate(parse_formula("always[2, 60] (abs(e_d) <= 0.02)"), decay(0.5, 0.5), H)
    millis = evaluate(parse_formula("always[2000ms, 60s] (abs(e_d) <= 0.02)"), decay(0.5, 0.5), H)
    assert millis == seconds


def test_a_force_bound_is_the_peak_margin_and_a_saturated_input_meets_it_at_zero():
    t = np.arange(0, 4 + H / 2, H)
    u = 35.0 * np.sin(np.pi * t / 2)
    over = evaluate(parse_formula("always (abs(u_tilde) <= 30)"), {"u_tilde": u}, H)
    assert over.robustness == pytest.approx(-5.0, abs=1e-12) and over.satisfied is False
    saturated = {"u_tilde": np.clip(u, -30.0, 30.0)}
    at = evaluate(parse_formula("always (abs(u_tilde) <= 30)"), saturated, H)
    assert at.robustness == 0.0 and at.satisfied is True
    strict = evaluate(parse_formula("always (abs(u_tilde) < 30)"), saturated, H)
    assert strict.robustness == 0.0 and strict.satisfied is False


def test_until_is_the_best_release_with_the_guard_held_until_then():
    # x = 5, 4, 3, 2, 1, 0 (h = 1): "x <= 4.5 until x <= 1.5" fails at row 0 (x = 5 > 4.5 and not
    # yet released): rho = max over j of min(1.5 - x_j, min_{i<j} (4.5 - x_i)) = max(-3.5, ...) with
    # row 0's guard -0.5 in every later term: -0.5.
    x = np.array([5.0, 4.0, 3.0, 2.0, 1.0, 0.0])
    assert evaluate(parse_formula("x <= 4.5 until x <= 1.5"), {"x": x}, 1.0).robustness == -0.5
    # from row 1 on the guard holds (margins 0.5, 1.5, 2.5, 3.5) and the release at row 4 has 0.5
    assert robustness_signal(parse_formula("x <= 4.5 until x <= 1.5"), {"x": x}, 1.0)[1] == 0.5


def test_units_of_a_formula_are_its_predicates_and_a_mix_is_refused():
    units = {"e_d": "m", "e_theta": "rad", "u_tilde": "N", "d": "m", "d_ref": "m"}
    assert formula_unit(parse_formula("always[2, 60] (abs(e_d) <= 0.02 and abs(e_theta) <= 0.02)"), units) == ("m, rad")
    assert formula_unit(parse_formula("always (abs(u_tilde) <= 30)"), units) == "N"
    assert formula_unit(parse_formula("always (d - d_ref <= 0.1)"), units) == "m"
    with pytest.raises(FormulaError, match="between a quantity in m and one in rad"):
        formula_unit(parse_formula("e_d <= e_theta"), units)
    with pytest.raises(FormulaError, match=r"'[+]' between a quantity in m and one in N"):
        formula_unit(parse_formula("e_d + u_tilde <= 1"), units)


def test_windows_are_checked_against_the_step_and_the_run():
    assert check_windows(parse_formula("always[2, 60] (e_d <= 1)"), 0.001, 60.0) == []
    (late,) = check_windows(parse_formula("always[2, 61] (e_d <= 1)"), 0.001, 60.0)
    assert "ends at 61 s, after the run's end at 60 s" in late
    (nested,) = check_windows(parse_formula("always[0, 40] (eventually[0, 30] (e_d <= 1))"), 0.001, 60.0)
    assert "eventually[0 s, 30 s]" in nested and "ends at 70 s" in nested
    (odd,) = check_windows(parse_formula("always[0.0005, 1] (e_d <= 1)"), 0.001, 60.0)
    assert "whole numbers of the step h = 0.001 s" in odd
    (backwards,) = check_windows(parse_formula("always[2, 1] (e_d <= 1)"), 0.001, 60.0)
    assert "lower bound exceeds the upper" in backwards


def test_nan_and_missing_signals_are_not_judged():
    nan = evaluate(parse_formula("always (s_x <= 1)"), {"s_x": np.array([0.0, np.nan])}, H)
    assert nan.robustness is None and nan.satisfied is None and "NaN" in nan.note
    missing = evaluate(parse_formula("always (e_d <= 1)"), {"u": np.zeros(3)}, H)
    assert missing.robustness is None and "not recorded: e_d" in missing.note


@pytest.mark.parametrize(
    "text",
    [
        "always (x >= 1 or y < 0.5)",
        "eventually (x - y >= 0.2)",
        "always[0.2, 0.7] (abs(x) <= 0.8)",
        "eventually[0.1, 0.4] (x > y)",
        "historically[0.1, 0.5] (x <= 0.9)",
        "once[0, 0.3] (y >= 0.9)",
        "historically (x <= 0.99)",
        "once (x + y >= 1.6)",
        "x >= 0.5 until y >= 0.8",
        "x >= 0.2 since y >= 0.9",
        "next (x <= 0.5)",
        "prev (x <= 0.5)",
        "rise (x >= 0.5)",
        "fall (x >= 0.5)",
        "not (x <= 0.3) implies y >= 0.1",
        "always[0, 0.5] (eventually[0.1, 0.3] (2 * x - y / 2 >= 0.1))",
        "always (sqrt(x) <= 0.9 and exp(y) <= 2.5 and pow(x, 2) >= 0.01)",
        "x == 0.5 or y !== 0.5",
    ],
)
def test_every_operator_agrees_with_rtamts_offline_interpreter_at_every_row(text):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import rtamt

    rng = np.random.default_rng(abs(hash(text)) % 2**32)
    n, h = 40, 0.1
    x, y = rng.random(n), rng.random(n)
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = text
    spec.set_sampling_period(100, "ms", 0.1)
    spec.parse()
    times = (np.arange(n) * h).tolist()
    theirs = np.array([value for _, value in spec.evaluate({"time": times, "x": x.tolist(), "y": y.tolist()})])
    ours = robustness_signal(parse_formula(text), {"x": x, "y": y}, h)
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12)
    judged = evaluate(parse_formula(text), {"x": x, "y": y}, h)
    if judged.robustness is not None and judged.robustness != 0:
        assert judged.satisfied is (judged.robustness > 0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("always (x <= )", "does not parse: 1:13: Syntax ERROR"),
        ("x = 1", "'=' assigns"),
        ("abs(s) <= 1", "s is a time unit in rtamt's syntax"),
        ("x <= 1 until[0, 1] x >= 0", "bounded until"),
        ("x - -3 >= 0", "ambiguous"),
        ("", "empty formula"),
        ("(x <= 0.5) iff (y >= 0.5)", "iff is not supported"),
    ],
)
def test_formulas_that_cannot_be_judged_are_refused_with_the_reason(text, message):
    with pytest.raises(FormulaError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_formula(text)
