"""Closed loops on the linear error model, the plant integrated here with scipy.

Between communication points the plant ``e' = A e + B (u + bias)`` runs with u held,
exactly as the master holds it: by its exact solution over the step (the zero-order-hold
discretisation, ``expm`` of the augmented matrix: the analytic solution of a linear plant
with a constant input), or by ``solve_ivp`` (DOP853, rtol 1e-10) where the test's
reference is that discretisation itself (the state-feedback baseline). That baseline thus
also checks the two plants agree to 1e-8 after 8000 steps.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from controller import PAPER_PARAMETERS, ControllerConfigError, linear_model, lmi_gain, make_controller
from controller.design_classical import ackermann_surface

H_STEP = 1e-3
E0 = np.array([0.12, 0.34, 0.23, 0.19])  # the paper's e(0)


@pytest.fixture(scope="module")
def plant():
    return linear_model(**PAPER_PARAMETERS)


def simulate(ctrl, A, B, *, T, bias=0.0, e0=E0, h=H_STEP, plant="exact"):
    """Run ``ctrl`` on the linear error model for ``T`` s; return t, e (n, 4), u (n,), signals (n, m).

    ``plant="exact"``: each step is the plant's exact solution with u held,
    e_(k+1) = Ad e_k + Bd (u_k + bias), [Ad Bd] from ``expm([[A, B], [0, 0]] h)``;
    ``plant="solve_ivp"``: each step is integrated by DOP853 (rtol 1e-10), ~100x slower.
    """
    n = round(T / h)
    e = np.array(e0, dtype=float)
    ctrl.reset(e, 0.0)
    es, us, sig = np.empty((n, 4)), np.empty(n), np.empty((n, len(ctrl.signal_names)))
    aug = scipy.linalg.expm(np.block([[A, np.reshape(B, (4, 1))], [np.zeros((1, 5))]]) * h)
    Ad, Bd = aug[:4, :4], aug[:4, 4]

    def rhs(_t, x, u_total):
        return A @ x + B * u_total

    for k in range(n):
        t_k = k * h
        u = ctrl.step(t_k, e, 0.0)
        es[k], us[k], sig[k] = e, u, ctrl.signals()
        if plant == "exact":
            e = Ad @ e + Bd * (u + bias)
        else:
            sol = solve_ivp(rhs, (t_k, t_k + h), e, args=(u + bias,), method="DOP853", rtol=1e-10, atol=1e-12)
            e = sol.y[:, -1].copy()
    return np.arange(n) * h, es, us, sig


@pytest.mark.slow
def test_proposed_rejects_constant_matched_bias_and_learns_it(plant):
    """Bias 0.4 (e' = A e + B (u + 0.4)), r = 0: |e| < 1e-3 within 10 s, phi^T w_hat -> 0.4 within 3 %.

    The paper's H cannot do it (its slowest pole, -0.028 1/s, leaves |e(10 s)| ~ 0.33), so
    H comes from the LMI with decay rate alpha_d = 1 1/s; every other gain is the paper's.
    """
    A, B = plant
    H = lmi_gain(A, B, alpha_d=1.0)
    ctrl = make_controller("proposed", A=A, B=B, h=H_STEP, options={"H": H.tolist()})
    t, e, _u, sig = simulate(ctrl, A, B, T=40.0, bias=0.4)
    names = list(ctrl.signal_names)
    assert sig[0, names.index("s")] == 0.0
    norm = np.linalg.norm(e, axis=1)
    assert np.max(norm[t >= 10.0]) < 1e-3
    xi = sig[:, names.index("xi_hat")]
    late = t >= 36.0
    assert np.max(np.abs(xi[late] - 0.4)) < 0.03 * 0.4
    # xi_hat is phi(e)^T w_hat, recomputed here from the recorded e and w_hat
    w = sig[:, [names.index(f"w_hat_{i}") for i in range(1, 5)]]
    centres = ctrl.params.rbf.centres
    phi = np.exp(-np.sum((e[:, None, :] - centres[None]) ** 2, axis=2) / (2 * 0.15**2))
    assert np.allclose(np.sum(phi * w, axis=1), xi, atol=1e-12)
    # the report's T_max uses the largest lambda_min(P) of the run
    report = ctrl.report()
    lmin = sig[:, names.index("lambda_min_P")]
    assert report["fixed_time_bound"]["lambda_min_P"] == pytest.approx(np.max(lmin), rel=1e-12)
    assert report["fixed_time_bound"]["applicable"] is True


def test_surface_starts_at_zero_and_reduces_to_A_plus_BH(plant):
    """s(0) = 0; with a1..a4 = 0 and no estimator the loop is e' = (A + B H) e and s = 0.

    The sampled loop (u = H e_k held) and the left-rectangle integral of eq. (33) differ
    from the continuous identity by O(h): halving h must halve both the distance to
    expm((A + B H) t) e0 and max |s|.
    """
    A, B = plant
    H = lmi_gain(A, B, alpha_d=0.5)
    Acl = A + np.outer(B, H)
    options = {"H": H.tolist(), "a1": 0.0, "a2": 0.0, "a3": 0.0, "a4": 0.0, "estimator": False}
    T = 2.0
    deviations, s_max = [], []
    for h in (1e-3, 5e-4):
        ctrl = make_controller("proposed", A=A, B=B, h=h, options=options)
        t, e, u, sig = simulate(ctrl, A, B, T=T, h=h)
        s = sig[:, 0]
        assert s[0] == 0.0
        # s_k = E e_k - E e_0 - h sum_(j<k) E (A + B H) e_j, recomputed from the recorded errors
        E = ctrl.params.E
        integral = np.concatenate([[0.0], np.cumsum(h * (e @ (E @ Acl)))[:-1]])
        assert np.allclose(s, e @ E - E @ E0 - integral, atol=1e-12)
        assert np.allclose(u, e @ H, rtol=1e-12)
        exact = np.array([scipy.linalg.expm(Acl * tk) @ E0 for tk in t[::200]])
        deviations.append(np.max(np.abs(e[::200] - exact)))
        s_max.append(np.max(np.abs(s)))
    # first order in h: the ratio tends to 2 (a discrepancy not vanishing with h would give ~1)
    assert 1.6 < deviations[0] / deviations[1] < 2.4
    assert 1.6 < s_max[0] / s_max[1] < 2.4
    assert deviations[0] < 0.02 * np.linalg.norm(E0)
    # with the paper's robust gains and estimator, and a bias, s still starts at 0 and stays small
    ctrl_full = make_controller("proposed", A=A, B=B, h=H_STEP, options={"H": H.tolist()})
    _, _, _, sig_full = simulate(ctrl_full, A, B, T=1.0, bias=0.4)
    assert sig_full[0, 0] == 0.0
    assert np.max(np.abs(sig_full[:, 0])) < 0.01


@pytest.mark.parametrize(
    "method, options, integrator",
    [("state-feedback", {"H": "lmi", "alpha_d": 0.5}, "solve_ivp"), ("lqr", {}, "exact")],
)
def test_linear_baselines_stabilise_and_follow_expm(plant, method, options, integrator):
    """The sampled loop is Ad + Bd H. With the solve_ivp plant (state-feedback) that checks
    the controller and the exact plant of :func:`simulate` at once; with the exact plant
    (lqr) it checks u_k = H e_k at every step (any other u moves e after 8000 steps)."""
    A, B = plant
    ctrl = make_controller(method, A=A, B=B, h=H_STEP, options=options)
    t, e, u, _ = simulate(ctrl, A, B, T=8.0, plant=integrator)
    H = np.array(ctrl.report()["H"])
    Acl = A + np.outer(B, H)
    assert np.max(np.linalg.eigvals(Acl).real) < 0
    # the held input: e_(k+1) = Ad e_k + Bd u_k exactly, so the sampled loop is Ad + Bd H
    aug = scipy.linalg.expm(np.block([[A, B.reshape(4, 1)], [np.zeros((1, 5))]]) * H_STEP)
    Phi_cl = aug[:4, :4] + np.outer(aug[:4, 4], H)
    assert np.max(np.abs(np.linalg.eigvals(Phi_cl))) < 1.0
    predicted = np.linalg.matrix_power(Phi_cl, len(t) - 1) @ E0
    assert np.allclose(e[-1], predicted, atol=1e-8)
    assert np.linalg.norm(e[-1]) < 0.05 * np.linalg.norm(E0)
    assert u[0] == pytest.approx(H @ E0, rel=1e-12)


def test_conventional_smc_has_a_reaching_phase(plant):
    A, B = plant
    k_r, k_s, bias = 2.0, 2.0, 0.4
    ctrl = make_controller("smc", A=A, B=B, h=H_STEP, options={"reaching_rate": k_r, "switching_gain": k_s})
    t, e, _u, sig = simulate(ctrl, A, B, T=12.0, bias=bias)
    sigma = sig[:, 0]
    E = ackermann_surface(A, B, poles=[-1.0, -2.0, -3.0])
    assert sigma[0] == pytest.approx(E @ E0, rel=1e-12)
    assert abs(sigma[0]) > 1.0  # the paper's e(0) is far from this surface
    # on the linear model sigma' = -k_r sigma - k_s tanh(5 sigma) + (E B) bias, E B = 1
    ref = solve_ivp(
        lambda _t, x: -k_r * x - k_s * np.tanh(5.0 * x) + bias, (0, 12.0), [sigma[0]], t_eval=t, rtol=1e-10, atol=1e-12
    ).y[0]
    assert np.max(np.abs(sigma - ref)) < 0.01 * abs(sigma[0])
    reached = np.argmax(np.abs(sigma) < 0.1)
    assert 0.5 < t[reached] < 3.0  # a reaching phase of about a second
    # then it slides: the error settles to the boundary-layer equilibrium near 0
    assert np.linalg.norm(e[-1]) < 0.02 and np.linalg.norm(e[-1] - e[-500]) < 1e-3


def test_adaptive_bound_variant_converges_and_bounds_eps_r_hat(plant):
    A, B = plant
    H = lmi_gain(A, B, alpha_d=1.0)
    ctrl = make_controller("proposed-adaptive-bound", A=A, B=B, h=H_STEP, options={"H": H.tolist()})
    t, e, _u, sig = simulate(ctrl, A, B, T=12.0, bias=0.4)
    names = list(ctrl.signal_names)
    eps_r = sig[:, names.index("eps_r_hat")]
    assert eps_r[0] == 0.0 and np.all(np.diff(eps_r) >= 0)  # eq. (47) only ever increases it
    assert 0.0 < eps_r[-1] < 10.0
    assert np.max(np.linalg.norm(e[t >= 10.0], axis=1)) < 5e-3
    assert ctrl.report()["fixed_time_bound"]["applicable"] is False


def test_ablation_options_change_the_law_as_documented(plant):
    A, B = plant
    H = lmi_gain(A, B, alpha_d=1.0)
    off = make_controller("proposed", A=A, B=B, h=H_STEP, options={"H": H.tolist(), "estimator": False})
    _, e, u, sig = simulate(off, A, B, T=0.5, bias=0.4)
    names = list(off.signal_names)
    assert np.all(sig[:, names.index("u_d")] == 0.0) and np.all(sig[:, names.index("xi_hat")] == 0.0)
    assert math.isinf(off.fixed_time_bound().T_max)

    plain = make_controller(
        "proposed", A=A, B=B, h=H_STEP, options={"H": H.tolist(), "fixed_time_terms": False, "sign": "sat"}
    )
    _, e, u, sig = simulate(plain, A, B, T=0.5, bias=0.4)
    s = sig[:, names.index("s")]
    Phi = plain.params.Phi
    expected = -0.25 * Phi * s - 1.7 * Phi * s * np.abs(Phi * s) / ((Phi * s) ** 2 + 1e-4)
    assert np.allclose(sig[:, names.index("u_s")], expected, rtol=1e-12, atol=1e-15)
    assert np.allclose(
        u, sig[:, names.index("u_n")] + sig[:, names.index("u_d")] + sig[:, names.index("u_s")], atol=1e-12
    )
    assert np.allclose(sig[:, names.index("u_n")], e @ H, rtol=1e-12)

    with pytest.raises(ControllerConfigError, match="fixed_time_terms"):
        make_controller("proposed", A=A, B=B, h=H_STEP, options={"fixed_time_terms": "no"})
