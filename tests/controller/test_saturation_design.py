"""The input-constrained LMI (Boyd et al. 1994, 7.2.3), H = 'lqr', and the anti-windup of the proposed controller."""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from vendor_plant.reference import A_PAPER, B_PAPER

from controller import make_controller
from controller.design_classical import lqr_gain
from controller.errors import ControllerConfigError, DesignError
from controller.saturation_design import (
    lmi_saturation_design,
    max_decay_rate_under_saturation,
)

E0_PAPER = [0.12, 0.34, 0.23, 0.19]


# Scalar x' = a x + b u, b > 0, a + alpha > 0. With Q = q, Y = y the LMIs read
# y <= -(a + alpha) q / b, q >= e0^2, y^2 <= u_max^2 q; the objective mu^2 + w q with
# mu^2 >= y^2 / q >= (a + alpha)^2 q / b^2 grows with q, so q* = max e0^2,
# y* = -(a + alpha) q* / b: H* = -(a + alpha) / b and the peak (a + alpha) max|e0| / b.
# Feasible iff that peak <= u_max: alpha <= b u_max / max|e0| - a.
@pytest.mark.parametrize(
    "a, b, alpha, errors, u_max",
    [
        (1.0, 2.0, 1.0, [[0.5]], 3.0),
        (-0.5, 0.8, 2.0, [[0.3], [-0.7]], 5.0),
    ],
)
def test_scalar_closed_form(a, b, alpha, errors, u_max):
    design = lmi_saturation_design(
        [[a]], [b], u_max=u_max, initial_errors=errors, alpha_d=alpha, margin=0.0, weight_q=1e-6
    )
    e_max = max(abs(e[0]) for e in errors)
    assert design.H[0] == pytest.approx(-(a + alpha) / b, rel=1e-5)
    assert design.Q[0, 0] == pytest.approx(e_max**2, rel=1e-5)
    assert design.peak_input == pytest.approx((a + alpha) * e_max / b, rel=1e-5)
    alpha_max = b * u_max / e_max - a
    assert max_decay_rate_under_saturation(
        [[a]], [b], u_max=u_max, initial_errors=errors, tolerance=1e-4
    ) == pytest.approx(alpha_max, abs=2e-3)
    with pytest.raises(DesignError, match="infeasible"):
        lmi_saturation_design([[a]], [b], u_max=u_max, initial_errors=errors, alpha_d=alpha_max * 1.05 + 0.05)


@pytest.fixture(scope="module")
def cart_design():
    return lmi_saturation_design(
        A_PAPER, B_PAPER, u_max=30.0, initial_errors=[E0_PAPER, [-0.1, 0.2, 0.0, 0.0]], alpha_d=0.8
    )


def test_cart_pendulum_design_holds_the_errors_and_the_decay(cart_design):
    d = cart_design
    for e0 in d.initial_errors:
        assert e0 @ d.P @ e0 <= 1.0 + 1e-6
    assert d.peak_input <= 30.0 * (1 + 1e-6)
    assert np.max(np.linalg.eigvals(A_PAPER + np.outer(B_PAPER, d.H)).real) < -0.8 + 1e-6


def test_an_infeasible_decay_rate_is_reported_as_such_with_the_largest_feasible_one():
    """The paper's e(0) at 30 N with the default alpha_d = 1: CLARABEL fails rather than saying infeasible."""
    with pytest.raises(DesignError, match=r"infeasible: no gain gives decay rate alpha_d = 1.0 1/s") as info:
        lmi_saturation_design(A_PAPER, B_PAPER, u_max=30.0, initial_errors=[E0_PAPER], alpha_d=1.0)
    largest = float(re.search(r"the largest feasible alpha_d is ([0-9.]+) 1/s", str(info.value)).group(1))
    assert 0.8 < largest < 1.0
    design = lmi_saturation_design(A_PAPER, B_PAPER, u_max=30.0, initial_errors=[E0_PAPER], alpha_d=0.99 * largest)
    assert design.peak_input <= 30.0 * (1 + 1e-6)


def test_no_saturation_from_the_ellipsoid_boundary(cart_design):
    """x' = (A + B H) x from points on e^T P e = 1: |H x(t)| <= u_max all along (solve_ivp, dense)."""
    d = cart_design
    closed = A_PAPER + np.outer(B_PAPER, d.H)
    L = np.linalg.cholesky(d.Q)
    rng = np.random.default_rng(1994)
    directions = rng.standard_normal((40, 4))
    peaks = []
    for v in directions:
        x0 = L @ (v / np.linalg.norm(v))
        assert x0 @ d.P @ x0 == pytest.approx(1.0, rel=1e-9)
        sol = solve_ivp(
            lambda _t, x: closed @ x,
            (0.0, 8.0),
            x0,
            method="DOP853",
            rtol=1e-10,
            atol=1e-12,
            t_eval=np.linspace(0.0, 8.0, 4001),
        )
        u = d.H @ sol.y
        peaks.append(np.max(np.abs(u)))
        V = np.einsum("it,ij,jt->t", sol.y, d.P, sol.y)
        assert np.all(V <= np.exp(-2 * 0.8 * sol.t) * (1 + 1e-6))  # invariant, decaying at alpha
    assert max(peaks) <= 30.0 * (1 + 1e-6)
    assert max(peaks) > 0.9 * d.peak_input  # the bound is tight on the boundary, not vacuous


def test_factory_H_choices():
    e0 = [E0_PAPER]
    c = make_controller(
        "proposed", A=A_PAPER, B=B_PAPER, h=1e-3, options={"H": "lqr", "lqr_Q": [10.0, 1.0, 1.0, 1.0], "lqr_R": 2e-3}
    )
    assert np.allclose(c.report()["H"], lqr_gain(A_PAPER, B_PAPER, Q=np.diag([10.0, 1, 1, 1]), R=2e-3), rtol=1e-12)
    assert c.report()["H_source"] == "lqr"
    s = make_controller(
        "proposed",
        A=A_PAPER,
        B=B_PAPER,
        h=1e-3,
        options={"H": "lmi-saturation", "u_max": 30.0, "initial_errors": e0, "alpha_d": 0.8},
    )
    reference = lmi_saturation_design(A_PAPER, B_PAPER, u_max=30.0, initial_errors=e0, alpha_d=0.8)
    assert np.allclose(s.report()["H"], reference.H, rtol=1e-6)
    with pytest.raises(ControllerConfigError, match="needs the option initial_errors"):
        make_controller("proposed", A=A_PAPER, B=B_PAPER, h=1e-3, options={"H": "lmi-saturation", "u_max": 30.0})
    with pytest.raises(ControllerConfigError, match="initial_errors"):
        make_controller(
            "proposed",
            A=A_PAPER,
            B=B_PAPER,
            h=1e-3,
            options={"H": "lmi-saturation", "u_max": 30.0, "initial_errors": [[1, 2]]},
        )


@pytest.mark.parametrize("u_max", [None, 5.0])
def test_anti_windup_integrates_the_applied_force(u_max):
    """s_(k+1) - s_k = E (e_(k+1) - e_k) - h [E (A + B H) e_k + Phi (u_k - u_c,k)], u_c = u_n + u_d + u_s."""
    h = 1e-3
    options = {"H": "lqr"} if u_max is None else {"H": "lqr", "u_max": u_max}
    c = make_controller("proposed", A=A_PAPER, B=B_PAPER, h=h, options=options)
    E, H = np.asarray(c.report()["E"]), np.asarray(c.report()["H"])
    Phi = float(E @ B_PAPER)
    names = list(c.signal_names)
    closed = A_PAPER + np.outer(B_PAPER, H)
    x = np.array(E0_PAPER)
    c.reset(x, 0.0)
    rows = []
    for k in range(300):  # an Euler plant: any error sequence serves the identity
        u = c.step(k * h, x.copy(), 0.0)
        sig = dict(zip(names, c.signals(), strict=True))
        rows.append((x.copy(), u, sig["s"], sig["u_n"] + sig["u_d"] + sig["u_s"]))
        x = x + h * (A_PAPER @ x + B_PAPER * u)
    saturated = 0
    for (e0, u0, s0, uc0), (e1, _, s1, _) in itertools.pairwise(rows):
        if u_max is not None:
            assert abs(u0) <= u_max and u0 == pytest.approx(np.clip(uc0, -u_max, u_max), abs=1e-12)
            saturated += abs(uc0) > u_max
        else:
            assert u0 == pytest.approx(uc0, abs=1e-12)
        expected = E @ (e1 - e0) - h * (E @ closed @ e0 + Phi * (u0 - uc0))
        assert s1 - s0 == pytest.approx(expected, abs=1e-10)
    if u_max is not None:
        assert saturated > 20  # the protection was exercised


@pytest.mark.parametrize(
    "bad, message",
    [
        ({"u_max": 0.0}, "u_max must be a finite number > 0.0, got 0.0"),
        ({"u_max": True}, "u_max must be a finite number > 0.0, got True"),
        ({"u_max": float("inf")}, "u_max must be a finite number > 0.0, got inf"),
        ({"alpha_d": -0.1}, "alpha_d must be a finite number >= 0.0, got -0.1"),
        ({"margin": float("nan")}, "margin must be a finite number >= 0.0, got nan"),
        ({"weight_q": 0.0}, "weight_q must be a finite number > 0.0, got 0.0"),
        (
            {"initial_errors": [0.1, 0.2, 0.3]},
            "initial_errors must be one or more finite 4-vectors, got [0.1, 0.2, 0.3]",
        ),
        ({"initial_errors": np.zeros((0, 4))}, "initial_errors must be one or more finite 4-vectors, got []"),
        ({"initial_errors": [[0.1, 0.2, 0.3, 0.4, 0.5]]}, "initial_errors must be one or more finite 4-vectors"),
        ({"initial_errors": [[0.1, np.nan, 0.0, 0.0]]}, "initial_errors must be one or more finite 4-vectors"),
        ({"initial_errors": [[[0.1, 0.2, 0.3, 0.4]]]}, "initial_errors must be one or more finite 4-vectors"),
    ],
)
def test_each_bad_argument_is_refused_by_name_before_solving(bad, message):
    arguments = {"u_max": 30.0, "initial_errors": [E0_PAPER], "alpha_d": 0.5, "margin": 1e-6, "weight_q": 1e-3}
    with pytest.raises(DesignError) as caught:
        lmi_saturation_design(A_PAPER, B_PAPER, **{**arguments, **bad})
    assert str(caught.value).startswith(f"lmi_saturation_design: {message}")


def test_the_defaults_and_one_initial_error_as_a_vector():
    """Documented defaults: alpha_d = 0.5, margin = 1e-6, weight_q = 1e-3, CLARABEL; one
    initial error may be given as a vector of shape (n,) instead of (1, n)."""
    design = lmi_saturation_design([[1.0]], [2.0], u_max=3.0, initial_errors=[0.5])
    explicit = lmi_saturation_design(
        [[1.0]], [2.0], u_max=3.0, initial_errors=[[0.5]], alpha_d=0.5, margin=1e-6, weight_q=1e-3, solver="CLARABEL"
    )
    assert (design.alpha_d, design.solver, design.initial_errors.tolist()) == (0.5, "CLARABEL", [[0.5]])
    np.testing.assert_array_equal(design.H, explicit.H)
