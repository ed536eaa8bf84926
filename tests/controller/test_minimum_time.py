"""controller.minimum_time: the physical limit t_floor against closed-form minimum-time answers.

Every expected time below is computed by hand in the test's docstring (Pontryagin's
bang-bang solutions); the sampled programme may differ from the continuous answer by
at most one of its steps T (the switching instants fall between samples, and the box
is checked at the samples only).
"""

import math

import numpy as np
import pytest
from scipy.signal import cont2discrete

from controller.errors import DesignError
from controller.minimum_time import cached_minimum_time, minimum_time, zoh_model

INF = math.inf
DOUBLE_INTEGRATOR = ([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0])


def test_double_integrator_rest_to_rest_takes_two_sqrt_x0_over_a():
    """x'' = u, |u| <= a = 2, from rest at x0 = 1 to rest at 0 (a box of 1e-4 on x and x').

    Bang-bang: accelerate at -a for t1, brake at +a for t1, x0 = a t1^2, so
    T = 2 sqrt(x0 / a) = 2 sqrt(0.5) = 1.41421 s.
    """
    step = 0.005
    result = minimum_time(*DOUBLE_INTEGRATOR, [1.0, 0.0], u_max=2.0, tolerances=[1e-4, 1e-4], step=step)
    assert abs(result.t_floor - 2.0 * math.sqrt(0.5)) <= step
    assert result.held  # at rest inside the box: u = 0 holds it for ever


def test_double_integrator_time_to_enter_a_box_and_stay():
    """x'' = u, |u| <= a = 2, from rest at X = 1; the box |x| <= d = 0.02, x' free.

    To stay, the cart must enter at x = d with a speed it can brake within the box's
    width 2 d: v^2 / (2 a) = 2 d, v = 2 sqrt(a d). Accelerate for t1, brake to v at x = d:
    a t1^2 - v^2 / (2 a) = X - d gives t1 = sqrt((X + d) / a), and
    T = 2 t1 - v / a = 2 sqrt((X + d) / a) - 2 sqrt(d / a)
      = 2 sqrt(0.51) - 2 sqrt(0.01) = 1.428286 - 0.2 = 1.228286 s,
    shorter than rest to rest (1.41421 s).
    """
    step = 0.005
    expected = 2.0 * math.sqrt(1.02 / 2.0) - 2.0 * math.sqrt(0.02 / 2.0)
    result = minimum_time(*DOUBLE_INTEGRATOR, [1.0, 0.0], u_max=2.0, tolerances=[0.02, INF], step=step)
    assert abs(result.t_floor - expected) <= step
    assert result.slack_before is not None and result.slack_before > 0  # a step sooner misses the box


def test_a_rate_bound_adds_the_ramps():
    """x' = u, |u| <= a = 1, |u'| <= r = 10 N/s from u = 0; box |x| <= d = 0.01 from X = 1.

    Ramp up (a / r = 0.1 s, a^2 / (2 r) = 0.05 m), cruise, ramp down to rest at -d (the
    speed on entering must brake within 2 d: r tau^2 / 2 = 2 d, tau = sqrt(4 d / r) =
    0.063246 s before stopping). Distance X + d = 1.01: stop at
    (X + d) / a + a / r = 1.11 s; entry at 1.11 - sqrt(4 d / r) = 1.046754 s.
    """
    step = 0.005
    expected = 1.01 + 0.1 - math.sqrt(4 * 0.01 / 10.0)
    result = minimum_time([[0.0]], [1.0], [1.0], u_max=1.0, tolerances=[0.01], step=step, rate_max=10.0)
    assert abs(result.t_floor - expected) <= step
    assert np.all(np.abs(np.diff(np.concatenate([[0.0], result.u]))) <= 10.0 * step * (1 + 1e-6))
    without = minimum_time([[0.0]], [1.0], [1.0], u_max=1.0, tolerances=[0.01], step=step)
    assert abs(without.t_floor - 0.99) <= step  # (X - d) / a: full speed from the start


def test_the_input_found_does_it_on_an_independent_discretisation():
    """The returned input, replayed on scipy's own zero-order hold of the model, puts the
    state in the box from t_floor to the horizon's end, within |u| <= u_max."""
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])  # a damped oscillator, omega = 2 rad/s
    B = np.array([0.0, 1.0])
    step = 0.01
    result = minimum_time(A, B, [0.5, 0.0], u_max=1.5, tolerances=[0.05, INF], step=step)
    Ad, Bd, *_ = cont2discrete((A, B.reshape(2, 1), np.eye(2), np.zeros((2, 1))), step, method="zoh")
    x = np.array([0.5, 0.0])
    trajectory = [x]
    for u in result.u:
        x = Ad @ x + Bd[:, 0] * u
        trajectory.append(x)
    positions = np.array(trajectory)[:, 0]
    assert np.all(np.abs(positions[result.steps :]) <= 0.05 * (1 + 1e-6))
    assert np.max(np.abs(result.u)) <= 1.5 * (1 + 1e-9)
    assert np.abs(positions[result.steps - 1]) > 0.05 or result.slack_before > 0
    assert np.allclose(result.x[:, 0], positions, atol=1e-9)


def test_zoh_model_is_scipys():
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -2.0, -3.0]])
    B = np.array([0.0, 0.0, 1.0])
    Ad, Bd = zoh_model(A, B, 0.05)
    ref_A, ref_B, *_ = cont2discrete((A, B.reshape(3, 1), np.eye(3), np.zeros((3, 1))), 0.05, method="zoh")
    assert np.allclose(Ad, ref_A, rtol=0, atol=1e-14) and np.allclose(Bd, ref_B[:, 0], rtol=0, atol=1e-14)


def test_an_error_inside_the_box_at_rest_takes_no_time():
    result = minimum_time(*DOUBLE_INTEGRATOR, [0.005, 0.0], u_max=1.0, tolerances=[0.01, INF], step=0.01)
    assert result.t_floor == 0.0 and result.slack_before is None and result.held


def test_a_box_that_cannot_be_held_for_ever_says_so():
    """x'' = -x + u, |u| <= 0.05, from x = 0.2 at rest; box |x| <= 0.2 (x' free).

    The undamped oscillation of amplitude 0.2 stays in the box for as long as one
    likes (so the box is entered and held over the horizon from t = 0), but an
    equilibrium (x = u_e, |u_e| <= 0.05) needs the amplitude brought from 0.2 to
    0.05 or less: each half period (pi s) takes at most 2 u_max = 0.1 off, so at
    least 1.5 half periods, 4.7 s, more than the 1 s hold.
    """
    result = minimum_time(
        [[0.0, 1.0], [-1.0, 0.0]], [0.0, 1.0], [0.2, 0.0], u_max=0.05, tolerances=[0.2, INF], step=0.02, hold_time=1.0
    )
    assert result.t_floor == 0.0
    assert not result.held


def test_the_cache_gives_the_same_answer_and_checks_what_it_reads(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_CACHE_DIR", str(tmp_path))
    from controller import minimum_time as module

    monkeypatch.setattr(module, "_MEMORY", {})
    args = (*DOUBLE_INTEGRATOR, [1.0, 0.0])
    options = {"u_max": 2.0, "tolerances": [0.02, INF], "step": 0.01}
    first = cached_minimum_time(*args, **options)
    stored = list((tmp_path / "floor").glob("*.npz"))
    assert len(stored) == 1
    module._MEMORY.clear()
    again = cached_minimum_time(*args, **options)
    assert again.t_floor == first.t_floor and np.array_equal(again.u, first.u)
    # an entry whose trajectory leaves the box is not an answer: solved afresh
    with np.load(stored[0]) as data:
        scalars, u, x = str(data["scalars"]), data["u"], data["x"].copy()
    x[-1, 0] = 1.0
    np.savez(stored[0], scalars=np.array(scalars), u=u, x=x)
    module._MEMORY.clear()
    fresh = cached_minimum_time(*args, **options)
    assert fresh.t_floor == first.t_floor and abs(fresh.x[-1, 0]) <= 0.02 * (1 + 1e-6)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"u_max": 0.0}, "u_max must be a finite number > 0"),
        ({"u_max": float("nan")}, "u_max must be a finite number > 0"),
        ({"step": -0.01}, "step must be a finite number > 0"),
        ({"tolerances": [0.0, INF]}, "tolerances must be 2 numbers > 0"),
        ({"tolerances": [INF, INF]}, "bound no state"),
        ({"rate_max": 0.0}, r"rate_max must be a number > 0 \(inf for none\)"),
        ({"u_initial": 5.0}, "u_initial must be a number within"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    options = {"u_max": 1.0, "tolerances": [0.01, INF], "step": 0.01, **kwargs}
    with pytest.raises(DesignError, match=message):
        minimum_time(*DOUBLE_INTEGRATOR, [1.0, 0.0], **options)


def test_a_box_out_of_reach_is_a_design_error():
    # x' = x + u with |u| <= 0.5 cannot bring x0 = 1 back: the drift outgrows the input
    with pytest.raises(DesignError, match="no input within"):
        minimum_time([[1.0]], [1.0], [1.0], u_max=0.5, tolerances=[0.1], step=0.05, horizon_max=4.0)


def test_on_solve_hears_of_every_programme_and_stays_out_of_the_cache_key(tmp_path, monkeypatch):
    """Rest to rest as above (T = 1.41421 s at a 5 ms step: entry step 283): ``on_solve``
    is called once per linear programme, with its entry step, the last two (the answer's
    and the hold-for-ever check) at the answer's step; a cached answer is found whatever
    the callback."""
    monkeypatch.setenv("COSIM_CACHE_DIR", str(tmp_path))
    from controller import minimum_time as module

    monkeypatch.setattr(module, "_MEMORY", {})
    heard: list[int] = []
    options = {"u_max": 2.0, "tolerances": [1e-4, 1e-4], "step": 0.005}
    result = cached_minimum_time(*DOUBLE_INTEGRATOR, [1.0, 0.0], on_solve=heard.append, **options)
    assert len(heard) == result.solves and heard[-2:] == [result.steps, result.steps]
    assert result.steps == round(result.t_floor / 0.005) and abs(result.t_floor - 2.0 * math.sqrt(0.5)) <= 0.005
    again: list[int] = []
    assert cached_minimum_time(*DOUBLE_INTEGRATOR, [1.0, 0.0], on_solve=again.append, **options) is result
    assert again == []
