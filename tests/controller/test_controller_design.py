"""Design functions against printed numbers, closed forms and independent computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from controller.design import (
    E_PAPER,
    H_PAPER,
    PAPER_PARAMETERS,
    closed_loop_poles,
    default_E,
    linear_model,
    linearisation_terms,
    nominal_mass_matrix,
)
from controller.design_classical import ackermann_surface, lqr_gain, sliding_poles
from controller.design_fixed_time import fixed_time_bound
from controller.design_lmi import lmi_design
from controller.errors import DesignError


@pytest.fixture(scope="module")
def paper_plant():
    return linear_model(**PAPER_PARAMETERS)


def test_A_B_match_plant_md_printed_numbers(paper_plant):
    A, B = paper_plant
    # plant.md, "Linearisation", g = 9.8; tolerance = half a unit of the last printed digit
    printed = {
        (2, 1): (1.0727, 4),
        (2, 2): (-2.2510, 4),
        (2, 3): (0.0002, 4),
        (3, 1): (-29.195, 3),
        (3, 2): (6.0445, 4),
        (3, 3): (-0.0055, 4),
    }
    for (i, j), (value, digits) in printed.items():
        assert abs(A[i, j] - value) <= 0.5 * 10.0**-digits, (i, j, A[i, j])
    assert np.array_equal(A[0:2], np.array([[0, 0, 1, 0], [0, 0, 0, 1]]))
    assert A[2, 0] == 0 and A[3, 0] == 0
    assert B[0] == 0 and B[1] == 0
    assert abs(B[2] - 0.0502) <= 0.5e-4 and abs(B[3] - -0.1348) <= 0.5e-4


def _nonlinear_rhs(z, u, p):
    """Eq. (1) of plant.md solved for the accelerations (written here from the spec)."""
    _d, th, dd, thd = z
    Mc, Mp, lg, Ir, eta_c, eta_p, g = (p[k] for k in ("Mc", "Mp", "lg", "Ir", "eta_c", "eta_p", "g"))
    M = np.array([[Mc + Mp, Mp * lg * math.cos(th)], [Mp * lg * math.cos(th), Ir + Mp * lg**2]])
    rhs = np.array([u - eta_c * dd + Mp * lg * thd**2 * math.sin(th), -eta_p * thd - Mp * g * lg * math.sin(th)])
    acc = np.linalg.solve(M, rhs)
    return np.array([dd, thd, acc[0], acc[1]])


def test_A_B_are_the_jacobian_of_the_nonlinear_model(paper_plant):
    A, B = paper_plant
    step = 1e-6
    J = np.column_stack(
        [
            (
                _nonlinear_rhs(step * np.eye(4)[k], 0.0, PAPER_PARAMETERS)
                - _nonlinear_rhs(-step * np.eye(4)[k], 0.0, PAPER_PARAMETERS)
            )
            / (2 * step)
            for k in range(4)
        ]
    )
    JB = (
        _nonlinear_rhs(np.zeros(4), step, PAPER_PARAMETERS) - _nonlinear_rhs(np.zeros(4), -step, PAPER_PARAMETERS)
    ) / (2 * step)
    assert np.allclose(A, J, rtol=1e-7, atol=1e-8)
    assert np.allclose(B, JB, rtol=1e-7, atol=1e-10)


def test_linearisation_terms_and_mass_matrix():
    p = PAPER_PARAMETERS
    terms = linearisation_terms(**p)
    M0 = nominal_mass_matrix(Mc=p["Mc"], Mp=p["Mp"], lg=p["lg"], Ir=p["Ir"])
    assert np.allclose(M0, [[22.1, 0.812], [0.812, 0.3024]])
    assert terms.D == pytest.approx(np.linalg.det(M0), rel=1e-12)
    adj = terms.D * np.linalg.inv(M0)
    assert np.allclose(terms.G, adj[:, 0])
    assert np.allclose(terms.V, adj @ np.diag([p["eta_c"], p["eta_p"]]))
    assert np.allclose(terms.J, adj @ np.array([[0, 0], [0, p["Mp"] * p["g"] * p["lg"]]]))


@pytest.mark.parametrize("bad", [{"Mc": 0.0}, {"lg": -0.2}, {"eta_c": -1.0}, {"g": float("nan")}])
def test_linear_model_rejects_unphysical_parameters(bad):
    with pytest.raises(DesignError, match=next(iter(bad))):
        linear_model(**{**PAPER_PARAMETERS, **bad})


def test_E_paper_B_and_default_E(paper_plant):
    _A, B = paper_plant
    assert E_PAPER @ B == pytest.approx(1.0048, abs=5e-5)
    assert default_E(B) @ B == pytest.approx(1.0, rel=1e-15)


def test_H_paper_poles_are_controller_md(paper_plant):
    A, B = paper_plant
    poles = closed_loop_poles(A, B, H_PAPER)
    expected = np.array([-2.10, -0.18 - 5.54j, -0.18 + 5.54j, -0.028])
    expected = expected[np.lexsort((expected.imag, expected.real))]
    assert np.all(poles.real < 0)
    # controller.md prints two significant digits
    assert np.allclose(poles, expected, atol=0.006)


def _check_lmi(A, B, design):
    Acl = A + np.outer(B, design.H)
    lyap = Acl.T @ design.P + design.P @ Acl + 2 * design.alpha_d * design.P
    scale = np.max(np.abs(design.P)) * max(1.0, np.max(np.abs(Acl)))
    assert np.max(np.linalg.eigvalsh(0.5 * (lyap + lyap.T))) < 1e-7 * scale
    assert np.min(np.linalg.eigvalsh(design.Q)) >= design.q_min * (1 - 1e-6)
    assert np.max(np.linalg.eigvals(Acl).real) < -design.alpha_d


@pytest.mark.parametrize("alpha_d", [0.3, 1.0])
def test_lmi_on_paper_plant_meets_decay_rate(paper_plant, alpha_d):
    A, B = paper_plant
    design = lmi_design(A, B, alpha_d=alpha_d)
    _check_lmi(A, B, design)
    # minimum-gain objective: the slowest pole sits at the decay bound, not far beyond it
    assert np.max(design.poles.real) == pytest.approx(-alpha_d, abs=0.05)


def test_lmi_answer_is_unique_across_solvers(paper_plant):
    A, B = paper_plant
    h_clarabel = lmi_design(A, B, alpha_d=1.0, solver="CLARABEL").H
    h_scs = lmi_design(A, B, alpha_d=1.0, solver="SCS").H
    assert np.allclose(h_clarabel, h_scs, rtol=3e-3, atol=1e-3 * np.max(np.abs(h_clarabel)))


@pytest.mark.parametrize("a, b", [(1.0, 2.0), (-3.0, 0.5)])
def test_lmi_scalar_closed_form(a, b):
    # scalar: 2 q (a + alpha) + 2 b k <= -m, q >= q_min, minimise k^2 + w q^2.
    # The objective grows with q, so q = q_min; if a + alpha > 0 the constraint is active:
    # k = -(m/2 + q_min (a + alpha)) / b, H = k / q_min, pole a + b H = -alpha - m / (2 q_min).
    alpha, q_min, margin = 0.5, 2.0, 1e-3
    design = lmi_design([[a]], [b], alpha_d=alpha, q_min=q_min, margin=margin)
    if a + alpha + margin / (2 * q_min) > 0:
        expected_H = -(margin / (2 * q_min) + a + alpha) / b
    else:
        expected_H = 0.0
    assert design.H[0] == pytest.approx(expected_H, abs=1e-6)
    assert design.Q[0, 0] == pytest.approx(q_min, rel=1e-6)
    _check_lmi(np.array([[a]]), np.array([b]), design)


def test_lmi_errors_name_the_cause(paper_plant):
    A, B = paper_plant
    with pytest.raises(DesignError, match="infeasible"):
        lmi_design(A, B, alpha_d=20.0, h_max=1.0)
    with pytest.raises(DesignError, match="infeasible"):  # unstable mode that B cannot reach
        lmi_design(np.diag([1.0, -1.0]), [0.0, 1.0], alpha_d=0.1)
    with pytest.raises(DesignError, match="badly conditioned"):
        lmi_design(A, B, alpha_d=1.0, cond_max=10.0)
    with pytest.raises(DesignError, match="alpha_d"):
        lmi_design(A, B, alpha_d=-1.0)
    with pytest.raises(DesignError, match="shape"):
        lmi_design(A, B[:3])


def test_an_optimal_answer_that_misses_the_decay_rate_is_refused(paper_plant, monkeypatch):
    """The solver's word "optimal" is not taken for the decay rate: the poles of A + B H are checked.

    SCS (first-order, tolerance about 1e-4) on the paper plant at alpha_d = 2 1/s ends
    "optimal" with a gain whose slowest pole lies right of -2 (max Re = -1.9...): it
    must be refused, or else (another SCS release) meet the rate. Then a solver made
    inexact on purpose: CLARABEL's optimum with K halved, still reported "optimal",
    which for alpha_d = 1 gives H/2: the scalar plant a = 1, b = 2 (closed form of
    test_lmi_scalar_closed_form with q_min = 1: H = -(1e-3/2 + 1 + 1) / 2 = -1.00025,
    pole 1 + 2 H = -1.0005) gets H = -0.500125, pole 1 + 2 H = -0.00025 > -1.
    """
    A, B = paper_plant
    try:
        design = lmi_design(A, B, alpha_d=2.0, solver="SCS")
    except DesignError as exc:
        assert "misses the decay rate" in str(exc) and ">= -alpha_d = -2.0" in str(exc)
    else:
        assert np.max(design.poles.real) < -2.0

    import cvxpy as cp

    solve = cp.Problem.solve

    def solve_then_halve_K(problem, *args, **kwargs):
        value = solve(problem, *args, **kwargs)
        (K,) = (v for v in problem.variables() if v.shape == (1, 1) and not v.attributes["symmetric"])
        K.value = 0.5 * K.value
        return value

    assert lmi_design([[1.0]], [2.0], alpha_d=1.0, margin=1e-3).H[0] == pytest.approx(-1.00025, rel=1e-6)
    monkeypatch.setattr(cp.Problem, "solve", solve_then_halve_K)
    with pytest.raises(DesignError, match=r"misses the decay rate: max Re\(pole\) = -0.00025\d* >= -alpha_d = -1.0"):
        lmi_design([[1.0]], [2.0], alpha_d=1.0, margin=1e-3)


def test_lqr_scalar_closed_form_and_riccati(paper_plant):
    # scalar ARE 2 a X - b^2 X^2 / r + q = 0  ->  closed-loop pole -sqrt(a^2 + b^2 q / r)
    a, b, q, r = 1.0, 2.0, 3.0, 0.5
    H = lqr_gain([[a]], [b], Q=[[q]], R=r)
    assert a + b * H[0] == pytest.approx(-math.sqrt(a * a + b * b * q / r), rel=1e-12)
    A, B = paper_plant
    H = lqr_gain(A, B, Q=[1, 1, 1, 1], R=1e-3)
    # the optimal closed-loop poles are the stable eigenvalues of the Hamiltonian matrix
    Hm = np.block([[A, -np.outer(B, B) / 1e-3], [-np.eye(4), -A.T]])
    stable = np.sort_complex(np.linalg.eigvals(Hm)[np.linalg.eigvals(Hm).real < 0])
    assert np.allclose(np.sort_complex(closed_loop_poles(A, B, H)), stable, atol=1e-8)
    with pytest.raises(DesignError, match="R"):
        lqr_gain(A, B, Q=[1, 1, 1, 1], R=0.0)


def test_ackermann_surface_places_sliding_poles(paper_plant):
    A, B = paper_plant
    E = ackermann_surface(A, B, poles=[-1.0, -2.0, -3.0])
    assert E @ B == pytest.approx(1.0, rel=1e-10)
    # the sliding poles are the transmission zeros of (A, B, E): the finite generalised
    # eigenvalues of the Rosenbrock pencil, an independent computation
    pencil = np.block([[A, B.reshape(4, 1)], [E.reshape(1, 4), np.zeros((1, 1))]])
    mass = np.block([[np.eye(4), np.zeros((4, 1))], [np.zeros((1, 5))]])
    zeros = scipy.linalg.eigvals(pencil, mass)
    zeros = zeros[np.isfinite(zeros)]
    assert np.allclose(np.sort(zeros.real), [-3, -2, -1], atol=1e-6)
    assert np.allclose(np.sort(sliding_poles(A, B, E).real), [-3, -2, -1], atol=1e-8)


def test_fixed_time_bound_hand_computation():
    # lambda_max(Lambda^-1) = 1/0.6 = 5/3
    # beta  = min(sqrt2 * 5 * 1^2, sqrt2 * 0.2 / sqrt(5/3)) = min(7.0711, 0.21909) = 0.21909
    # alpha = min(2^1.5 * 6 * 1^2, sqrt2 * 6 * 0.5^2 / (5/3)^1.5) = min(16.971, 0.98590) = 0.98590
    # T_max = 2/(0.98590 * 0.5) + 2/(0.21909 * 0.5) = 4.0572 + 18.2574 = 22.3146 s
    bound = fixed_time_bound(a3=6.0, a4=5.0, Phi=1.0, mu=6.0, mu0=0.2, Lambda=0.6, lambda_min_P=0.5, theta_L=0.5)
    assert bound.beta == pytest.approx(0.219089, rel=1e-5)
    assert bound.alpha == pytest.approx(0.985901, rel=1e-5)
    assert bound.T_max == pytest.approx(22.3146, rel=1e-5)
    assert (bound.alpha_limited_by, bound.beta_limited_by, bound.dominant_term) == ("estimator", "estimator", "beta")
    assert bound.lambda_min_P == 0.5 and bound.theta_L == 0.5
    # a strongly excited estimator: alpha limited by the controller's a3 term
    big = fixed_time_bound(a3=0.1, a4=5.0, Phi=2.0, mu=6.0, mu0=0.2, Lambda=[0.6, 1.0], lambda_min_P=10.0, theta_L=0.25)
    assert big.alpha == pytest.approx(2**1.5 * 0.1 * 4.0)
    assert big.alpha_limited_by == "controller"
    assert big.T_max == pytest.approx(2 / (2**1.5 * 0.4 * 0.25) + 2 / (math.sqrt(2) * 0.2 / math.sqrt(1 / 0.6) * 0.25))


def test_fixed_time_bound_limited_by_the_controller_terms():
    # Phi = 2, so lambda_min(Phi Phi^T) = 4; Lambda = 0.5, so lambda_max(Lambda^-1) = 2
    # beta  = min(sqrt2 * 0.05 * 4, sqrt2 * 2 / sqrt2)     = min(0.2 sqrt2, 2)  = 0.2 sqrt2 = 0.28284
    # alpha = min(2^1.5 * 0.25 * 4, sqrt2 * 6 * 1^2 / 2^1.5) = min(2^1.5, 3)     = 2^1.5     = 2.82843
    # T_alpha = 2 / (2^1.5 * 0.5) = sqrt2, T_beta = 2 / (0.2 sqrt2 * 0.5) = 10 sqrt2, T_max = 11 sqrt2
    bound = fixed_time_bound(a3=0.25, a4=0.05, Phi=2.0, mu=6.0, mu0=2.0, Lambda=0.5, lambda_min_P=1.0, theta_L=0.5)
    assert bound.beta_controller == pytest.approx(0.2 * math.sqrt(2), rel=1e-12)
    assert bound.beta_estimator == pytest.approx(2.0, rel=1e-12)
    assert bound.alpha_controller == pytest.approx(2**1.5, rel=1e-12)
    assert bound.alpha_estimator == pytest.approx(3.0, rel=1e-12)
    assert bound.beta == pytest.approx(0.2 * math.sqrt(2), rel=1e-12)
    assert bound.alpha == pytest.approx(2**1.5, rel=1e-12)
    assert bound.T_alpha == pytest.approx(math.sqrt(2), rel=1e-12)
    assert bound.T_beta == pytest.approx(10 * math.sqrt(2), rel=1e-12)
    assert bound.T_max == pytest.approx(11 * math.sqrt(2), rel=1e-12)
    assert (bound.alpha_limited_by, bound.beta_limited_by, bound.dominant_term) == ("controller", "controller", "beta")
    # a3 = 0.01: alpha = 2^1.5 * 0.04 = 0.08 sqrt2 (still the controller's), T_alpha = 2 / (0.04 sqrt2) = 25 sqrt2
    # now exceeds T_beta = 10 sqrt2, so alpha dominates
    slow = fixed_time_bound(a3=0.01, a4=0.05, Phi=2.0, mu=6.0, mu0=2.0, Lambda=0.5, lambda_min_P=1.0, theta_L=0.5)
    assert slow.alpha == pytest.approx(0.08 * math.sqrt(2), rel=1e-12)
    assert slow.T_max == pytest.approx(35 * math.sqrt(2), rel=1e-12)
    assert (slow.alpha_limited_by, slow.beta_limited_by, slow.dominant_term) == ("controller", "controller", "alpha")


def test_fixed_time_bound_infinite_without_excitation():
    bound = fixed_time_bound(a3=6.0, a4=5.0, Phi=1.0, mu=6.0, mu0=0.2, Lambda=0.6, lambda_min_P=0.0)
    assert math.isinf(bound.T_max) and bound.dominant_term == "alpha"
    assert bound.to_dict()["T_max"] == "inf"
    with pytest.raises(DesignError, match="theta_L"):
        fixed_time_bound(a3=6.0, a4=5.0, Phi=1.0, mu=6.0, mu0=0.2, Lambda=0.6, lambda_min_P=0.1, theta_L=1.0)
    with pytest.raises(DesignError, match="Lambda"):
        fixed_time_bound(a3=6.0, a4=5.0, Phi=1.0, mu=6.0, mu0=0.2, Lambda=[0.6, -1.0], lambda_min_P=0.1)


def test_fixed_time_bound_with_phi_3_a_lambda_matrix_and_no_sign_terms():
    """Phi = 3 (lambda_min(Phi Phi^T) = 9), Lambda = [[0.6, 0.2], [0.2, 0.6]] (eigenvalues 0.4
    and 0.8: lambda_max(Lambda^-1) = 2.5), a3 = 0.01, mu = 6, lambda_min(P) = 1, theta_L = 0.5:
    alpha = min(2^1.5 * 0.01 * 9, sqrt2 * 6 / 2.5^1.5) = min(0.254558, 2.146625) = 0.254558;
    a4 = 0, so beta = min(0, ...) = 0 and T_beta = T_max = inf (the V^(1/2) term is gone)."""
    bound = fixed_time_bound(
        a3=0.01, a4=0.0, Phi=3.0, mu=6.0, mu0=0.2, Lambda=[[0.6, 0.2], [0.2, 0.6]], lambda_min_P=1.0, theta_L=0.5
    )
    assert bound.alpha_controller == pytest.approx(2**1.5 * 0.09, rel=1e-12)
    assert bound.alpha_estimator == pytest.approx(math.sqrt(2) * 6 / 2.5**1.5, rel=1e-12)
    assert bound.beta_estimator == pytest.approx(math.sqrt(2) * 0.2 / math.sqrt(2.5), rel=1e-12)
    assert bound.alpha == pytest.approx(0.254558441, rel=1e-8) and bound.beta == 0.0
    assert bound.T_alpha == pytest.approx(2 / (0.254558441 * 0.5), rel=1e-8)
    assert math.isinf(bound.T_beta) and math.isinf(bound.T_max) and bound.dominant_term == "beta"
    assert (bound.Phi, bound.lambda_min_P, bound.theta_L) == (3.0, 1.0, 0.5)
    assert bound.note == (
        "the paper's T_max ~ 106.1 s cannot be derived from its printed constants "
        "(it depends on lambda_min(P) and theta_L, which the paper does not give)"
    )
    unexcited = fixed_time_bound(a3=6.0, a4=5.0, Phi=1.0, mu=6.0, mu0=0.2, Lambda=0.6, lambda_min_P=0.0)
    assert unexcited.note.startswith(
        "lambda_min(P) = 0: the regressor was not persistently exciting (Remark 4), so the bound is infinite; "
        "the paper's T_max"
    )


@pytest.mark.parametrize(
    "bad, message",
    [
        ({"Lambda": 0.0}, "Lambda must be positive definite, got [0.0]"),
        ({"a3": -1.0}, "a3 must be a finite number >= 0, got -1.0"),
        ({"a4": math.inf}, "a4 must be a finite number >= 0, got inf"),
        ({"mu": -0.5}, "mu must be a finite number >= 0, got -0.5"),
        ({"mu0": "0.2"}, "mu0 must be a finite number >= 0, got '0.2'"),
        ({"lambda_min_P": -1e-9}, "lambda_min_P must be a finite number >= 0, got -1e-09"),
        ({"Phi": math.nan}, "Phi must be a finite number, got nan"),
        ({"theta_L": 0.0}, "theta_L must lie in (0, 1), got 0.0"),
        ({"Lambda": [[1.0, 2.0], [2.0, 1.0]]}, "Lambda must be positive definite, got [[1.0, 2.0], [2.0, 1.0]]"),
        ({"Lambda": []}, "Lambda must be positive definite, got []"),
    ],
)
def test_fixed_time_bound_refuses_each_bad_argument_by_name(bad, message):
    good = dict(a3=6.0, a4=5.0, Phi=1.0, mu=6.0, mu0=0.2, Lambda=0.6, lambda_min_P=0.5, theta_L=0.5)
    with pytest.raises(DesignError) as caught:
        fixed_time_bound(**{**good, **bad})
    assert str(caught.value) == f"fixed_time_bound: {message}"
