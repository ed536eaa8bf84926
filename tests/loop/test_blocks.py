"""Signal blocks vs independent references: solve_ivp, hand formulas, per-step draws."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from vendor_plant.reference import A_PAPER, B_PAPER

from cosim.loop.blocks import (
    PAPER_REFERENCE_TERMS,
    ActuatorFault,
    Disturbance,
    ReferenceModel,
    Sinusoid,
    SinusoidSum,
)


def paper_fault(scenario: int) -> ActuatorFault:
    """The paper's fault (eq. 10-11): scenario 1 ``0.2 e_d + 0.4``, scenario 2 adds ``0.9 sin(0.3 t)``."""
    extra = (Sinusoid(0.9, 0.3, 0.0, "sin"),) if scenario == 2 else ()
    return ActuatorFault(bias=0.4, error_gains=(0.2, 0.0, 0.0, 0.0), sinusoids=extra)


def _ivp_reference(A, B, r, t_eval, z0=None):
    z0 = np.zeros(A.shape[0]) if z0 is None else z0
    sol = solve_ivp(
        lambda t, x: A @ x + B * r(t),
        (t_eval[0], t_eval[-1]),
        z0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        t_eval=t_eval,
    )
    assert sol.success
    return sol.y.T


def test_paper_reference_signal_matches_formula():
    r = SinusoidSum(terms=PAPER_REFERENCE_TERMS)
    for t in (0.0, 0.37, 12.5, 59.999):
        assert r(t) == pytest.approx(0.5 * math.sin(2 * t) + 0.12 * math.cos(1.5 * t), abs=1e-15)
    times = np.linspace(0, 60, 1001)
    np.testing.assert_allclose(r.values(times), 0.5 * np.sin(2 * times) + 0.12 * np.cos(1.5 * times), atol=1e-15)


def test_reference_model_matches_continuous_ode_paper():
    h, n = 1e-3, 20000  # 20 s at 1 kHz
    model = ReferenceModel(A_PAPER, B_PAPER, SinusoidSum(terms=PAPER_REFERENCE_TERMS))
    z = model.trajectory(t0=0.0, h=h, n_steps=n)
    t_eval = np.arange(n + 1) * h
    ref = _ivp_reference(A_PAPER, B_PAPER, SinusoidSum(terms=PAPER_REFERENCE_TERMS), t_eval)
    assert z.shape == (n + 1, 4)
    assert np.max(np.abs(z - ref)) <= 1e-6
    # exact integration: far inside the tolerance (the ZOH test below shows 1e-6 can fail)
    assert np.max(np.abs(z[:, 2] - ref[:, 2])) < 1e-9


def test_a_trajectory_is_computed_once_per_model_and_grid_and_is_read_only():
    # a sweep's child reuses it sample after sample; anything that differs recomputes
    signal = SinusoidSum(terms=PAPER_REFERENCE_TERMS)
    first = ReferenceModel(A_PAPER, B_PAPER, signal).trajectory(t0=0.0, h=1e-3, n_steps=500)
    again = ReferenceModel(A_PAPER.copy(), B_PAPER.copy(), SinusoidSum(terms=PAPER_REFERENCE_TERMS)).trajectory(
        t0=0.0, h=1e-3, n_steps=500
    )
    assert again is first and not first.flags.writeable
    moved = ReferenceModel(A_PAPER, B_PAPER, signal, z0=[0.0, 1e-12, 0.0, 0.0]).trajectory(t0=0.0, h=1e-3, n_steps=500)
    longer = ReferenceModel(A_PAPER, B_PAPER, signal).trajectory(t0=0.0, h=1e-3, n_steps=501)
    assert moved is not first and moved[0, 1] == 1e-12
    np.testing.assert_array_equal(longer[:501], first)


def test_reference_model_phase_offset_constant_and_nonzero_start():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([0.0, 1.0])
    signal = SinusoidSum(terms=(Sinusoid(0.7, 3.1, 0.4, "sin"), Sinusoid(-0.2, 0.9, -1.1, "cos")), offset=0.25)
    z0 = np.array([0.1, -0.3])
    t0, h, n = 1.3, 0.01, 800
    z = ReferenceModel(A, B, signal, z0=z0).trajectory(t0=t0, h=h, n_steps=n)
    t_eval = t0 + np.arange(n + 1) * h

    def r(t):
        return 0.25 + 0.7 * math.sin(3.1 * t + 0.4) - 0.2 * math.cos(0.9 * t - 1.1)

    ref = _ivp_reference(A, B, r, t_eval, z0)
    assert np.max(np.abs(z - ref)) <= 1e-9


def test_zoh_of_r_would_fail_the_tolerance():
    """The 1e-6 test above can fail: a ZOH of r at 1 ms misses it by far."""
    import scipy.linalg

    h, n = 1e-3, 5000
    M = np.zeros((5, 5))
    M[:4, :4] = A_PAPER
    M[:4, 4] = B_PAPER
    Md = scipy.linalg.expm(M * h)
    r = SinusoidSum(terms=PAPER_REFERENCE_TERMS)
    z = np.zeros(4)
    zs = [z]
    for k in range(n):
        z = Md[:4, :4] @ z + Md[:4, 4] * r(k * h)
        zs.append(z)
    ref = _ivp_reference(A_PAPER, B_PAPER, r, np.arange(n + 1) * h)
    assert np.max(np.abs(np.array(zs) - ref)) > 1e-6


def test_sinusoid_validation():
    with pytest.raises(ValueError, match="angular_frequency"):
        Sinusoid(1.0, -1.0)
    with pytest.raises(ValueError, match="function"):
        Sinusoid(1.0, 1.0, 0.0, "tan")
    with pytest.raises(ValueError, match="amplitude"):
        Sinusoid(float("nan"), 1.0)


M0 = ((22.1, 0.812), (0.812, 0.3024))


def test_disturbance_paper_hand_formula():
    gen = Disturbance(kind="paper", mass_matrix=M0).generator()
    for t, d, theta in ((0.0, 0.12, 0.34), (1.234, -0.4, 0.05), (33.3, 0.9, -0.2)):
        dd1 = 0.45 * math.sin(0.6 * d * t)
        dd2 = 0.15 * math.cos(0.8 * theta * t)
        F, tau = gen(t, d, theta)
        assert F == pytest.approx(-(22.1 * dd1 + 0.812 * dd2), rel=1e-14, abs=1e-15)
        assert tau == pytest.approx(-(0.812 * dd1 + 0.3024 * dd2), rel=1e-14, abs=1e-15)


def test_cart_friction_is_coulomb_smoothed_by_tanh_and_adds_to_the_paper_force():
    """F_dist = -F_c tanh(d_dot / v_s): at d_dot = v_s, -F_c tanh(1) = -0.761594 F_c; far above
    it, -F_c; at rest, 0. Added to the paper's -M0 delta_D; the torque is the paper's alone."""
    friction = Disturbance(friction=10.0, friction_velocity=0.002).generator()
    assert friction(1.0, 0.3, 0.1, 0.002) == (pytest.approx(-7.615941559557649, rel=1e-14), 0.0)
    assert friction(1.0, 0.3, 0.1, -1.0) == (pytest.approx(10.0, rel=1e-14), 0.0)
    assert friction(1.0, 0.3, 0.1, 0.0) == (0.0, 0.0)
    assert Disturbance(friction=10.0).active and not Disturbance().active
    both = Disturbance(kind="paper", mass_matrix=M0, friction=4.0).generator()
    paper = Disturbance(kind="paper", mass_matrix=M0).generator()
    t, d, theta, d_dot = 1.234, -0.4, 0.05, 0.01
    F, tau = both(t, d, theta, d_dot)
    F_paper, tau_paper = paper(t, d, theta)
    assert F == pytest.approx(F_paper - 4.0 * math.tanh(10.0), rel=1e-14) and tau == tau_paper


def test_disturbance_none_is_zero():
    gen = Disturbance().generator()
    assert gen(3.0, 1.0, 1.0) == (0.0, 0.0)


def test_disturbance_random_matches_per_step_draws_across_chunks():
    seed = 1234
    gen = Disturbance(kind="paper-random", mass_matrix=M0, seed=seed).generator()
    rng = np.random.default_rng(seed)
    h = 1e-3
    for k in range(10000):  # crosses the 4096-draw chunk boundaries
        t = k * h
        d, theta = 0.3 * math.sin(t), 0.2 * math.cos(t)
        rand = rng.uniform(-1.0, 1.0)
        dd1 = 0.8 * rand * 0.45 * math.sin(0.6 * d * t)
        dd2 = 0.8 * rand * 0.15 * math.cos(0.8 * theta * t)
        F, tau = gen(t, d, theta)
        assert F == pytest.approx(-(22.1 * dd1 + 0.812 * dd2), rel=1e-12, abs=1e-15)
        assert tau == pytest.approx(-(0.812 * dd1 + 0.3024 * dd2), rel=1e-12, abs=1e-15)


def test_disturbance_draws_in_blocks_equal_per_step_draws_of_the_same_stream():
    # the compiled loop takes rand_k in blocks, the Python loop one per step: same values
    seed = 99
    gen = Disturbance(kind="paper-random", mass_matrix=M0, seed=seed).generator()
    reference = np.random.default_rng(seed).uniform(-1.0, 1.0, 20000)
    taken = [gen.draws(n) for n in (1, 4095, 1, 5000, 4096, 3, 6804)]  # across the 4096-draw chunks
    assert np.array_equal(np.concatenate(taken), reference)
    assert Disturbance(kind="paper-random", mass_matrix=M0, seed=seed).generator().draws(0).size == 0


def test_disturbance_random_seed_reproducible_and_distinct():
    a = Disturbance(kind="paper-random", mass_matrix=M0, seed=7).generator()
    b = Disturbance(kind="paper-random", mass_matrix=M0, seed=7).generator()
    c = Disturbance(kind="paper-random", mass_matrix=M0, seed=8).generator()
    va = [a(0.5, 0.1, 0.1) for _ in range(50)]
    assert va == [b(0.5, 0.1, 0.1) for _ in range(50)]
    assert va != [c(0.5, 0.1, 0.1) for _ in range(50)]


def test_fault_paper_scenarios_hand_formula():
    e = [0.12, 0.34, 0.23, 0.19]
    cases = ((0.0, 3.0), (2.5, -7.0), (41.0, 0.2))
    times = np.array([t for t, _ in cases])
    for scenario in (1, 2):
        spec = paper_fault(scenario)
        direct, on_grid = spec.evaluator(), spec.evaluator(times)  # the master uses on_grid.at
        for k, (t, u) in enumerate(cases):
            hand = 0.2 * 0.12 + 0.4 + (0.9 * math.sin(0.3 * t) if scenario == 2 else 0.0)
            assert direct(t, e, u) == pytest.approx(hand, abs=1e-15)
            assert on_grid.at(k, e, u) == pytest.approx(hand, abs=1e-15)


def test_fault_general_form():
    fault = ActuatorFault(
        effectiveness=0.7,
        bias=-0.5,
        error_gains=(1.0, 2.0, 3.0, 4.0),
        sinusoids=(Sinusoid(0.3, 2.0, 0.5, "cos"),),
    )
    e = [0.1, -0.2, 0.3, -0.4]
    t, u = 1.7, 10.0
    u_tilde = 0.7 * u - 0.5 + (0.1 - 0.4 + 0.9 - 1.6) + 0.3 * math.cos(2.0 * t + 0.5)
    assert u + fault.evaluator()(t, e, u) == pytest.approx(u_tilde, abs=1e-14)
    assert u + fault.evaluator(np.array([0.0, t])).at(1, e, u) == pytest.approx(u_tilde, abs=1e-14)


def test_fault_precomputed_grid_equals_direct_evaluation():
    spec = ActuatorFault(effectiveness=1.1, bias=0.4, error_gains=(0.2, 0, 0.1, 0), sinusoids=(Sinusoid(0.9, 0.3),))
    times = 0.5 + np.arange(1000) * 0.01
    grid, direct = spec.evaluator(times), spec.evaluator()
    e = [0.3, -0.1, 0.2, 0.05]
    for k in (0, 1, 517, 999):
        assert grid.at(k, e, 2.0) == pytest.approx(direct(times[k], e, 2.0), abs=1e-15)
        hand = 0.1 * 2.0 + 0.4 + 0.2 * 0.3 + 0.1 * 0.2 + 0.9 * math.sin(0.3 * times[k])
        assert grid.at(k, e, 2.0) == pytest.approx(hand, abs=1e-14)


def test_healthy_fault_is_zero():
    assert ActuatorFault().evaluator()(5.0, [1.0, 2.0, 3.0, 4.0], 9.0) == 0.0
