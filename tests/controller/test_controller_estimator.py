"""The estimator's pieces and the control law, each against an analytic or independent reference.

The filters and the RBF regressor are driven through the controller's C core itself
(its states read back with ``estimator_state``), the sign functions and the eigenvalue
solver through the library's exported building blocks, and the full step is compared
with a numpy transcription of controller.md written here. A transcription shares any
misreading of the spec with the code it checks, so three steps of the law are also
checked against values worked out by hand (both cores).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller import core_layout as L
from controller.design import E_PAPER, H_PAPER, PAPER_PARAMETERS, linear_model
from controller.native import load
from controller.params import EstimatorParams, ProposedParams, SignFunction
from controller.proposed import ProposedController

H_STEP = 1e-3
TAU = 0.002


@pytest.fixture(scope="module")
def plant():
    return linear_model(**PAPER_PARAMETERS)


def _controller(plant, **overrides):
    A, B = plant
    return ProposedController(ProposedParams(A=A, B=B, H=H_PAPER, h=H_STEP, **overrides))


def _filtered_errors(plant, errors: np.ndarray) -> np.ndarray:
    """e_f at t_0 .. t_(n-1) of the C core fed ``errors`` (n x 4): the filter of eq. (19)."""
    ctrl = _controller(plant)
    ctrl.reset(errors[0])
    out = np.empty_like(errors)
    for i, e in enumerate(errors):
        out[i] = ctrl.estimator_state()["e_f"]  # the filter's state at t_i, before the step from it
        ctrl.step(i * H_STEP, e)
    return out


def test_lowpass_step_response_is_exact(plant):
    t = np.arange(50) * H_STEP
    errors = np.zeros((50, 4))
    errors[:, 0] = 1.0
    values = _filtered_errors(plant, errors)[:, 0]
    assert np.allclose(values, 1.0 - np.exp(-t / TAU), rtol=0, atol=1e-14)


def test_lowpass_sine_response_matches_analytic(plant):
    omega, n = 10.0, 3000
    t = np.arange(n) * H_STEP
    u = np.sin(omega * t)
    errors = np.zeros((n, 4))
    errors[:, 0] = u
    filtered = _filtered_errors(plant, errors)[:, 0]
    # (a) the held sine is a staircase: superpose the analytic step responses of its jumps
    jumps = np.diff(np.concatenate([[0.0], u]))
    staircase = np.array([np.sum(jumps[:i] * (1 - np.exp(-(t[i] - t[:i]) / TAU))) for i in range(n)])
    assert np.allclose(filtered, staircase, atol=1e-12)

    # (b) the continuous sine, delayed by the hold's half step: tau x' + x = sin(omega (t - h/2))
    def continuous(tt):
        wt = omega * TAU
        phase = omega * (tt - H_STEP / 2)
        return (
            np.sin(phase)
            - wt * np.cos(phase)
            + np.exp(-tt / TAU) * (wt * np.cos(-omega * H_STEP / 2) - np.sin(-omega * H_STEP / 2))
        ) / (1 + wt**2)

    # The staircase minus the delayed sine is a zero-mean sawtooth of amplitude omega h / 2;
    # the filter passes about h / (2 pi tau) ~ 0.08 of it. A tenth of the sawtooth is the
    # tolerance (forward Euler, k = 1 - h/tau, would be off by ~omega h / 2 in phase).
    assert np.max(np.abs(filtered[10:] - continuous(t[10:]))) < 0.1 * omega * H_STEP / 2


def test_controller_filters_match_analytic_step_and_sine(plant):
    # e_f and phi_f inside the controller: constant e (a step at t = 0)
    ctrl = _controller(plant, a1=0.0, a2=0.0, a3=0.0, a4=0.0)
    e_c = np.array([0.03, -0.02, 0.01, 0.05])
    ctrl.reset(e_c)
    phi_c = np.exp(-np.sum((e_c - ctrl.params.rbf.centres) ** 2, axis=1) / (2 * 0.15**2))
    us = []
    for k in range(1, 30):
        us.append(ctrl.step((k - 1) * H_STEP, e_c))
        state = ctrl.estimator_state()
        gain = 1 - math.exp(-k * H_STEP / TAU)
        assert np.allclose(state["e_f"], e_c * gain, atol=1e-14)
        assert np.allclose(state["phi_f"], phi_c * gain, atol=1e-14)
    # u_f: u_k is held, so u_f is the superposition of the step responses to u's jumps
    u = np.array(us)
    t = np.arange(len(u)) * H_STEP
    t_end = len(u) * H_STEP
    jumps = np.diff(np.concatenate([[0.0], u]))
    assert ctrl.estimator_state()["u_f"] == pytest.approx(np.sum(jumps * (1 - np.exp(-(t_end - t) / TAU))), abs=1e-12)

    # e_f for a sine error of the pendulum angle
    ctrl.reset(np.zeros(4))
    omega = 10.0
    for k in range(2000):
        ctrl.step(k * H_STEP, np.array([0.0, 0.1 * math.sin(omega * k * H_STEP), 0.0, 0.0]))
    tt = 2000 * H_STEP - H_STEP / 2  # held input: half-step delay
    wt = omega * TAU
    expected = 0.1 * (math.sin(omega * tt) - wt * math.cos(omega * tt)) / (1 + wt**2)
    assert ctrl.estimator_state()["e_f"][1] == pytest.approx(expected, abs=0.1 * 0.1 * omega * H_STEP / 2)


def test_controller_phi_f_matches_analytic_sine_response(plant):
    """phi_f driven by a sine: the error is steered so that phi_1(e_k) = 0.5 + 0.2 sin(omega t_k)
    exactly (the Gaussian of eq. 17 inverted along a fixed direction from the centre c_1)."""
    ctrl = _controller(plant, a1=0.0, a2=0.0, a3=0.0, a4=0.0)
    centres, width = ctrl.params.rbf.centres, 0.15
    assert np.allclose(ctrl.params.rbf.widths, width)
    omega, offset, amplitude, n = 10.0, 0.5, 0.2, 2000
    t = np.arange(n) * H_STEP
    phi_1 = offset + amplitude * np.sin(omega * t)
    direction = np.array([0.6, -0.8, 0.0, 0.0])  # unit length
    radius = np.sqrt(-2.0 * width**2 * np.log(phi_1))
    errors = centres[0] + radius[:, None] * direction
    ctrl.reset(errors[0])
    phi_f = np.empty((n + 1, 4))
    phi_f[0] = ctrl.estimator_state()["phi_f"]
    for k in range(n):
        ctrl.step(t[k], errors[k])
        phi_f[k + 1] = ctrl.estimator_state()["phi_f"]
    t_after = np.arange(1, n + 1) * H_STEP
    # (a) every component: the held input is a staircase, the exact filter sums its step responses
    phi_all = np.exp(-np.sum((errors[:, None, :] - centres[None, :, :]) ** 2, axis=2) / (2 * width**2))
    assert np.allclose(phi_all[:, 0], phi_1, rtol=0, atol=1e-13)
    jumps = np.diff(np.vstack([np.zeros(4), phi_all]), axis=0)
    for k in (1, 2, 10, 500, n):
        staircase = np.sum(jumps[:k] * (1 - np.exp(-(k * H_STEP - t[:k]) / TAU))[:, None], axis=0)
        assert np.allclose(phi_f[k], staircase, rtol=0, atol=1e-12), k
    # (b) phi_f,1 against tau x' + x = offset + amplitude sin(omega (t - h/2)), x(0) = 0 (the
    # hold delays by half a step; the residual sawtooth is filtered as in the lowpass test)
    wt = omega * TAU
    phase = omega * (t_after - H_STEP / 2)
    phase0 = -omega * H_STEP / 2
    continuous = offset * (1 - np.exp(-t_after / TAU)) + amplitude * (
        np.sin(phase) - wt * np.cos(phase) + np.exp(-t_after / TAU) * (wt * np.cos(phase0) - np.sin(phase0))
    ) / (1 + wt**2)
    assert np.max(np.abs(phi_f[11:, 0] - continuous[10:])) < 0.1 * amplitude * omega * H_STEP / 2


def test_memory_decay_and_P_against_integral(plant):
    _A, B = plant
    ctrl = _controller(plant, a1=0.0, a2=0.0, a3=0.0, a4=0.0)
    e_c = np.array([0.05, 0.02, -0.01, 0.0])
    ctrl.reset(e_c)
    n = 1000
    for i in range(n):
        ctrl.step(i * H_STEP, e_c)
    phi_c = np.exp(-np.sum((e_c - ctrl.params.rbf.centres) ** 2, axis=1) / (2 * 0.15**2))
    # P(t) = ||B||^2 phi phi^T int_0^t exp(-rho (t - s)) (1 - exp(-s/tau))^2 ds, in closed form
    t, rho = n * H_STEP, 1.2
    a = 1 / TAU
    integral = (
        (1 - math.exp(-rho * t)) / rho
        - 2 * (math.exp(-a * t) - math.exp(-rho * t)) / (rho - a)
        + (math.exp(-2 * a * t) - math.exp(-rho * t)) / (rho - 2 * a)
    )
    expected = float(B @ B) * np.outer(phi_c, phi_c) * integral
    P = ctrl.estimator_state()["P"]
    assert np.allclose(P, expected, rtol=2e-3)
    assert np.allclose(P, P.T, atol=0)


def test_rbf_and_sign_functions_match_formulas(plant):
    centres = ProposedParams.__dataclass_fields__["rbf"].default_factory().centres

    def phi(e: np.ndarray) -> np.ndarray:
        # phi_f of the C core after 100 steps at a constant e (50 filter time constants):
        # phi(e) to rounding, as the core evaluates eq. (17)
        ctrl = _controller(plant)
        ctrl.reset(e)
        for i in range(100):
            ctrl.step(i * H_STEP, e)
        return ctrl.estimator_state()["phi_f"]

    # ||c_i||^2 = 0.1^2 + 0.1^2 + 0.05^2 + 0.05^2 = 0.025 for every centre
    assert np.allclose(phi(np.zeros(4)), math.exp(-0.025 / (2 * 0.0225)), rtol=1e-14)
    out = phi(np.array([0.1, 0.1, 0.05, 0.05]))  # the (+,+) centre
    assert out[3] == pytest.approx(1.0, abs=1e-15)
    assert out[0] == pytest.approx(math.exp(-(0.2**2 * 2 + 0.1**2 * 2) / 0.045), rel=1e-14)
    assert centres[0].tolist() == [-0.1, -0.1, -0.05, -0.05] and centres[1].tolist() == [-0.1, 0.1, -0.05, 0.05]

    sign = load().sign
    for y in (-0.7, -0.01, 0.0, 0.003, 0.4):
        b, eps = 10.0, 0.05
        assert sign(y, L.SIGN_SMOOTH, b, eps) == pytest.approx(
            (1 - math.exp(-b * y)) / (1 + math.exp(-b * y)), abs=1e-15
        )
        assert sign(y, L.SIGN_SIGN, b, eps) == (y > 0) - (y < 0)
        assert sign(y, L.SIGN_SAT, b, eps) == max(-1.0, min(1.0, y / eps))
        assert sign(y, L.SIGN_TANH, b, eps) == pytest.approx(
            (1 - math.exp(-2 * y / eps)) / (1 + math.exp(-2 * y / eps)), abs=1e-15
        )
        for kind in ("smooth", "sign", "sat", "tanh"):
            sg = SignFunction(kind=kind, b=b, eps=eps)
            assert float(sg(y)) == pytest.approx(sign(y, sg.code, b, eps), abs=1e-15)


def test_min_eigenvalue_matches_lapack():
    rng = np.random.default_rng(3)
    for trial in range(200):
        M = rng.normal(size=(4, 4))
        if trial % 3 == 0:
            v = rng.normal(size=4)
            M = np.outer(v, v) * 1e-3  # rank one, like P early in a run
        elif trial % 3 == 1:
            M = M @ M.T
        else:
            M = M + M.T
        got = load().sym4_min_eigenvalue(M)
        assert got == pytest.approx(np.linalg.eigvalsh(M)[0], abs=1e-12 * max(1.0, np.max(np.abs(M))))


def _reference_step(p: ProposedParams, st: dict, e: np.ndarray):
    """controller.md's discrete-time law, transcribed independently with numpy."""
    A, B, H, E = p.A, p.B, p.H, p.E
    Phi = float(E @ B)
    phi = np.exp(-np.sum((e - p.rbf.centres) ** 2, axis=1) / (2 * p.rbf.widths**2))
    s = float(E @ e) - st["Ee0"] - st["I"]
    sg = p.sign
    unit = Phi * s * abs(Phi * s) / ((Phi * s) ** 2 + p.eps)
    a3, a4 = (p.a3, p.a4) if p.fixed_time_terms else (0.0, 0.0)
    u_s = -p.a1 * Phi * s - p.a2 * unit - a3 * Phi * s * abs(s) - a4 * Phi * float(sg(Phi * s))
    u_d = -float(phi @ st["w"])
    u = float(H @ e) + u_d + u_s
    est = p.estimator
    gamma = st["P"] @ st["w"] - st["Q"]
    y_f = (e - st["e_f"]) / est.tau - A @ st["e_f"] - B * st["u_f"]
    mu_cubic, mu0 = (est.mu, est.mu0) if p.estimator_fixed_time_terms else (0.0, 0.0)
    w_dot = est.Lambda * (Phi * phi * s - est.mu * gamma - mu_cubic * np.linalg.norm(gamma) * gamma - mu0 * sg(gamma))
    kr = math.exp(-est.rho * p.h)
    new = {
        "w": st["w"] + p.h * w_dot,
        "P": kr * st["P"] + (1 - kr) / est.rho * np.outer(B @ B * st["phi_f"], st["phi_f"]),
        "Q": kr * st["Q"] + (1 - kr) / est.rho * st["phi_f"] * float(B @ y_f),
        "e_f": st["e_f"] + (1 - math.exp(-p.h / est.tau)) * (e - st["e_f"]),
        "u_f": st["u_f"] + (1 - math.exp(-p.h / est.tau)) * (u - st["u_f"]),
        "phi_f": st["phi_f"] + (1 - math.exp(-p.h / est.tau)) * (phi - st["phi_f"]),
        "I": st["I"] + p.h * float(E @ (A + np.outer(B, H)) @ e),
        "Ee0": st["Ee0"],
    }
    return (
        u,
        {
            "s": s,
            "u_s": u_s,
            "u_d": u_d,
            "gamma_norm": float(np.linalg.norm(gamma)),
            "lambda_min_P": float(np.linalg.eigvalsh(st["P"])[0]),
        },
        new,
    )


@pytest.mark.parametrize("core", ["c", "python"])
def test_three_steps_of_the_law_against_hand_computed_values(core):
    """Three steps of controller.md's law, by hand, on a model chosen for easy arithmetic.

    A = -I, B = [0, 0, 2, 0] (||B||^2 = 4), H = [0, 0, -1, 0] (A + B H = diag(-1, -1, -3, -1)),
    E = [0, 0, 1, 0], so Phi = E B = 2 and E (A + B H) e = -3 e_3; the default gains
    a1..a4 = 0.25, 1.7, 6, 5, eps = 1e-4, sg(y) = tanh(10 y / 2), Lambda = 0.6, mu = 6,
    mu0 = 0.2, rho = 1.2, tau = 0.002, h = 1e-3; k_f = exp(-h/tau) = exp(-0.5),
    k_r = exp(-rho h) = exp(-0.0012). Discretisation as controller.proposed states it.
    With Phi = 2 and ||B|| = 2 a misplaced Phi, |s| for |Phi s| or a lost ||B||^2 shows.

    u_s(s) = -0.25 (2 s) - 1.7 (2 s) |2 s| / ((2 s)^2 + 1e-4) - 6 (2 s) |s| - 5 * 2 tanh(5 (2 s)).

    Errors e_0 = 0 (also the reset's e(0)), e_1 = e_2 = v = [0, 0, 0.1, 0].

    RBF: ||0 - c_i||^2 = 0.025 for every centre, phi(0) = exp(-0.025/0.045) = exp(-5/9)
    each; ||v - c_i||^2 = 0.02 + (0.1 - s1 0.05)^2 + 0.0025 is 0.045 for s1 = -, 0.025
    for s1 = +: phi(v) = [e^-1, e^-1, e^-5/9, e^-5/9] (centres (-,-), (-,+), (+,-), (+,+)).

    Step 0: s = 0, every term 0, u_0 = 0. After it: I = 0, w = 0 (Gamma = 0, s = 0),
    e_f = u_f = 0, phi_f = (1 - k_f) phi(0), P = Q = 0 (phi_f was 0).

    Step 1: s = 0.1 - 0 - 0 = 0.1, u_n = H v = -0.1, u_d = 0 (w = 0),
    u_s(0.1) = -0.05 - 1.7 * 0.04/0.0401 - 0.12 - 10 tanh(1) = -9.4817021581...,
    u_1 = -0.1 + u_s(0.1). After it: I = h (-3 * 0.1) = -3e-4, w = h 0.6 * 2 phi(v) 0.1
    = 1.2e-4 phi(v) (Gamma = P w - Q = 0), e_f = (1 - k_f) v, u_f = (1 - k_f) u_1,
    phi_f = k_f (1 - k_f) phi(0) + (1 - k_f) phi(v),
    P = (1 - k_r)/rho * 4 (1 - k_f)^2 e^-10/9 J (J all ones),
    Q = (1 - k_r)/rho (1 - k_f) e^-5/9 (B^T y_f) 1 with y_f = v / tau, B^T y_f = 100.

    Step 2: s = 0.1 + 3e-4 = 0.1003, u_d = -phi(v) . w = -1.2e-4 (2 e^-2 + 2 e^-10/9),
    u_s(0.1003); Gamma = P w - Q = g 1 with
    g = (1 - k_r)/rho (1 - k_f) e^-5/9 (4 (1 - k_f) e^-5/9 sum(w) - 100), so
    ||Gamma|| = 2 |g|; lambda_min(P) = 0 (P has rank one).
    """
    e_ = math.e
    ctrl = ProposedController(
        ProposedParams(A=-np.eye(4), B=[0, 0, 2, 0], H=[0, 0, -1, 0], E=[0, 0, 1, 0], h=H_STEP), core=core
    )
    kf, kr = math.exp(-0.5), math.exp(-0.0012)
    phi0 = np.full(4, math.exp(-5 / 9))
    phi_v = np.array([1 / e_, 1 / e_, math.exp(-5 / 9), math.exp(-5 / 9)])
    v = np.array([0.0, 0.0, 0.1, 0.0])

    def u_s(s):
        y = 2 * s
        return -0.25 * y - 1.7 * y * abs(y) / (y * y + 1e-4) - 6 * y * abs(s) - 5 * 2 * math.tanh(5 * y)

    assert u_s(0.1) == pytest.approx(-0.05 - 1.7 * 0.04 / 0.0401 - 0.12 - 10 * math.tanh(1.0), rel=1e-15)
    assert u_s(0.1) == pytest.approx(-9.4817021581, rel=1e-10)
    ctrl.reset(np.zeros(4))
    assert ctrl.step(0.0, np.zeros(4)) == 0.0
    u1 = ctrl.step(H_STEP, v)
    sig = dict(zip(ctrl.signal_names, ctrl.signals(), strict=True))
    assert (sig["s"], sig["u_n"], sig["u_d"]) == pytest.approx((0.1, -0.1, 0.0), abs=1e-15)
    assert sig["u_s"] == pytest.approx(u_s(0.1), rel=1e-13)
    assert u1 == pytest.approx(-0.1 + u_s(0.1), rel=1e-13)

    w = 1.2e-4 * phi_v
    state = ctrl.estimator_state()
    np.testing.assert_allclose(state["w_hat"], w, rtol=1e-13, atol=0)
    np.testing.assert_allclose(state["e_f"], (1 - kf) * v, rtol=1e-13, atol=1e-18)
    assert state["u_f"] == pytest.approx((1 - kf) * u1, rel=1e-13)
    np.testing.assert_allclose(state["phi_f"], kf * (1 - kf) * phi0 + (1 - kf) * phi_v, rtol=1e-13)
    np.testing.assert_allclose(state["P"], (1 - kr) / 1.2 * 4 * (1 - kf) ** 2 * math.exp(-10 / 9), rtol=1e-12)
    np.testing.assert_allclose(state["Q"], (1 - kr) / 1.2 * (1 - kf) * math.exp(-5 / 9) * 100.0, rtol=1e-12)

    u2 = ctrl.step(2 * H_STEP, v)
    sig = dict(zip(ctrl.signal_names, ctrl.signals(), strict=True))
    u_d = -1.2e-4 * (2 * math.exp(-2) + 2 * math.exp(-10 / 9))
    assert sig["s"] == pytest.approx(0.1003, rel=1e-13)
    assert sig["u_d"] == pytest.approx(u_d, rel=1e-13) and sig["xi_hat"] == pytest.approx(-u_d, rel=1e-13)
    assert sig["u_s"] == pytest.approx(u_s(0.1003), rel=1e-13)
    assert u2 == pytest.approx(-0.1 + u_d + u_s(0.1003), rel=1e-13)
    g = (1 - kr) / 1.2 * (1 - kf) * math.exp(-5 / 9) * (4 * (1 - kf) * math.exp(-5 / 9) * w.sum() - 100.0)
    assert sig["gamma_norm"] == pytest.approx(2 * abs(g), rel=1e-12)
    assert sig["lambda_min_P"] == pytest.approx(0.0, abs=1e-18)
    assert [sig[f"w_hat_{i}"] for i in (1, 2, 3, 4)] == pytest.approx(w.tolist(), rel=1e-13)


@pytest.mark.parametrize(
    "sign, fixed_time_terms, estimator_fixed_time_terms",
    [("smooth", True, True), ("sat", True, True), ("sign", True, True), ("tanh", False, True), ("smooth", True, False)],
)
def test_kernel_matches_reference_transcription(plant, sign, fixed_time_terms, estimator_fixed_time_terms):
    A, B = plant
    p = ProposedParams(
        A=A,
        B=B,
        H=H_PAPER,
        E=E_PAPER,
        h=H_STEP,
        sign=SignFunction(kind=sign, eps=0.05),
        estimator=EstimatorParams(Lambda=[0.6, 0.5, 0.4, 0.3]),
        fixed_time_terms=fixed_time_terms,
        estimator_fixed_time_terms=estimator_fixed_time_terms,
    )
    ctrl = ProposedController(p)
    e = np.array([0.12, 0.34, 0.23, 0.19])
    ctrl.reset(e)
    st = {
        "w": np.zeros(4),
        "P": np.zeros((4, 4)),
        "Q": np.zeros(4),
        "e_f": np.zeros(4),
        "u_f": 0.0,
        "phi_f": np.zeros(4),
        "I": 0.0,
        "Ee0": float(E_PAPER @ e),
    }
    Ad = np.eye(4) + H_STEP * A  # any plant will do here: both see the same e_k
    for k in range(400):
        u_ref, sig_ref, st = _reference_step(p, st, e)
        u = ctrl.step(k * H_STEP, e)
        sig = dict(zip(ctrl.signal_names, ctrl.signals(), strict=True))
        assert u == pytest.approx(u_ref, rel=1e-11, abs=1e-12)
        for name, value in sig_ref.items():
            assert sig[name] == pytest.approx(value, rel=1e-9, abs=1e-12), (k, name)
        e = Ad @ e + H_STEP * B * (u + 0.4)
    state = ctrl.estimator_state()
    for name in ("w_hat", "P", "Q", "e_f", "phi_f"):
        ref = st["w" if name == "w_hat" else name]
        assert np.allclose(state[name], ref, rtol=1e-9, atol=1e-13), name
    assert state["u_f"] == pytest.approx(st["u_f"], rel=1e-10)


def _reference_variant_step(p: ProposedParams, st: dict, e: np.ndarray):
    """The adaptive-bound variant (controller.md eq. 46-48), transcribed independently with numpy.

    One forward-Euler step of eps_r_hat' and w_hat' with their t_k values (the
    estimator's filters and memory run as for the proposed law; eq. 48 has no Gamma terms).
    """
    A, B, H, E = p.A, p.B, p.H, p.E
    Phi = float(E @ B)
    phi = np.exp(-np.sum((e - p.rbf.centres) ** 2, axis=1) / (2 * p.rbf.widths**2))
    s = float(E @ e) - st["Ee0"] - st["I"]
    a3, a4 = (p.a3, p.a4) if p.fixed_time_terms else (0.0, 0.0)
    # eq. (46)
    u_s = (
        -p.a1 * Phi * s
        - st["eps_r"] * p.zeta * Phi * s * abs(s * Phi) / (abs(Phi * s) ** 2 + p.eps)
        - a3 * Phi * s * abs(s)
        - a4 * Phi * float(p.sign(s))
    )
    u_d = -float(phi @ st["w"])
    u = float(H @ e) + u_d + u_s
    est = p.estimator
    gamma = st["P"] @ st["w"] - st["Q"]
    y_f = (e - st["e_f"]) / est.tau - A @ st["e_f"] - B * st["u_f"]
    adapting = abs(s * Phi) > p.eps / (p.zeta - 1)  # outside the dead zone of eq. (47)-(48)
    eps_r_dot = p.eta * abs(s * Phi) if adapting else 0.0  # eq. (47)
    w_dot = est.Lambda * Phi * phi * s if adapting else np.zeros(4)  # eq. (48)
    kr = math.exp(-est.rho * p.h)
    kf = math.exp(-p.h / est.tau)
    new = {
        "w": st["w"] + p.h * w_dot,
        "eps_r": st["eps_r"] + p.h * eps_r_dot,
        "P": kr * st["P"] + (1 - kr) / est.rho * np.outer(B @ B * st["phi_f"], st["phi_f"]),
        "Q": kr * st["Q"] + (1 - kr) / est.rho * st["phi_f"] * float(B @ y_f),
        "e_f": kf * st["e_f"] + (1 - kf) * e,
        "u_f": kf * st["u_f"] + (1 - kf) * u,
        "phi_f": kf * st["phi_f"] + (1 - kf) * phi,
        "I": st["I"] + p.h * float(E @ (A + np.outer(B, H)) @ e),
        "Ee0": st["Ee0"],
    }
    sig = {
        "s": s,
        "u_s": u_s,
        "u_d": u_d,
        "xi_hat": -u_d,
        "eps_r_hat": st["eps_r"],
        "gamma_norm": float(np.linalg.norm(gamma)),
        "lambda_min_P": float(np.linalg.eigvalsh(st["P"])[0]),
    }
    return u, sig, adapting, new


@pytest.mark.parametrize("sign, eps_r_hat0", [("smooth", 0.0), ("sat", 0.3)])
def test_adaptive_bound_variant_matches_reference_transcription(plant, sign, eps_r_hat0):
    """Kernel against eq. (46)-(48) over 600 closed-loop steps that enter and leave the dead zone.

    eps = 0.02 and zeta = 1.5 make the dead zone |Phi s| <= 0.04 wide enough that a
    disturbance 0.4 + 6 sin(12 t) carries s through it both ways and changes its sign.
    """
    A, B = plant
    p = ProposedParams(
        A=A,
        B=B,
        H=H_PAPER,
        E=E_PAPER,
        h=H_STEP,
        eps=0.02,
        sign=SignFunction(kind=sign, eps=0.05),
        estimator=EstimatorParams(Lambda=[0.6, 0.5, 0.4, 0.3]),
        adaptive_bound=True,
        zeta=1.5,
        eta=2.0,
        eps_r_hat0=eps_r_hat0,
    )
    ctrl = ProposedController(p)
    e = np.array([0.12, 0.34, 0.23, 0.19])
    ctrl.reset(e)
    st = {
        "w": np.zeros(4),
        "eps_r": eps_r_hat0,
        "P": np.zeros((4, 4)),
        "Q": np.zeros(4),
        "e_f": np.zeros(4),
        "u_f": 0.0,
        "phi_f": np.zeros(4),
        "I": 0.0,
        "Ee0": float(E_PAPER @ e),
    }
    Ad = np.eye(4) + H_STEP * A
    adapting, s_values = [], []
    for k in range(600):
        u_ref, sig_ref, adapt, st = _reference_variant_step(p, st, e)
        adapting.append(adapt)
        s_values.append(sig_ref["s"])
        u = ctrl.step(k * H_STEP, e)
        sig = dict(zip(ctrl.signal_names, ctrl.signals(), strict=True))
        assert u == pytest.approx(u_ref, rel=1e-11, abs=1e-12), k
        for name, value in sig_ref.items():
            assert sig[name] == pytest.approx(value, rel=1e-9, abs=1e-12), (k, name)
        state = ctrl.estimator_state()
        assert state["eps_r_hat"] == pytest.approx(st["eps_r"], rel=1e-11, abs=1e-14), k
        assert np.allclose(state["w_hat"], st["w"], rtol=1e-9, atol=1e-13), k
        e = Ad @ e + H_STEP * B * (u + 0.4 + 6.0 * math.sin(12.0 * k * H_STEP))
    # the run exercised what it claims: dead zone entered and left, s of both signs outside it
    adapting, s_values = np.array(adapting), np.array(s_values)
    switches = np.count_nonzero(np.diff(adapting.astype(int)))
    assert switches >= 3 and 0.1 < adapting.mean() < 0.9, (switches, adapting.mean())
    assert np.any(adapting & (s_values > 0)) and np.any(adapting & (s_values < 0))
    assert st["eps_r"] > eps_r_hat0 + 1e-3  # eps_r_hat did adapt
    state = ctrl.estimator_state()
    for name in ("P", "Q", "e_f", "phi_f"):
        assert np.allclose(state[name], st[name], rtol=1e-9, atol=1e-13), name
    assert state["u_f"] == pytest.approx(st["u_f"], rel=1e-10)
