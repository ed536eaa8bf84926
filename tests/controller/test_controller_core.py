"""The C core (``controller/csrc``) against the readable numpy reference (``controller/core_python.py``).

Every controller runs twice, ``core="c"`` and ``core="python"``, on the same inputs: u and
every recorded signal must agree to 1e-12 (absolute, relative where values exceed 1) at
every step of

(a) open-loop error sequences of closed-form or seeded shapes (decaying oscillation,
    staircase, multi-sine with a ramp, chirp, random walk, large errors, zero error);
(b) closed loops with the linear design model as the plant, ``x' = A x + B (u + d)``
    integrated exactly over each step (zero-order hold, ``scipy.linalg.expm``), tracking
    the paper's reference model, 20 000 steps, for the paper's law and the adaptive-bound
    variant with each sign function, estimator on/off, saturation on/off, and for the
    baselines; each core closes its own loop, so the error trajectories are compared too.

Time is ``t_k = T0 + k h`` from an integer k on both sides, with T0 != 0. The reference
model's C step is held to :class:`cosim.loop.blocks.ReferenceModel`'s trajectory. The
harness can fail: deliberately wrong C cores (one term changed each) are built and must
be caught.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import scipy.linalg

from controller import H_PAPER, ControllerConfigError, linear_model, native, native_build
from controller import core_layout as CL
from controller.baselines import SlidingModeController, SlidingModeParams, StateFeedbackController
from controller.design import E_PAPER
from controller.design_classical import ackermann_surface
from controller.params import SIGN_KINDS, EstimatorParams, ProposedParams, SignFunction
from controller.proposed import PROPOSED_SIGNAL_OFFSETS, ProposedController, pack_proposed
from cosim.loop.blocks import PAPER_REFERENCE_TERMS, ReferenceModel, Sinusoid, SinusoidSum

H_STEP = 1e-3
T0 = 0.25  # t_k = T0 + k h
N_LONG = 20_000
N_OPEN = 3_000
TOLERANCE = 1e-12
X0 = np.array([0.12, 0.34, 0.23, 0.19])  # the paper's e(0) (z_r(T0) = 0)
REFERENCE = SinusoidSum(PAPER_REFERENCE_TERMS)


@pytest.fixture(scope="module")
def plant() -> tuple[np.ndarray, np.ndarray]:
    """The paper scenario's design model (controller.design.linear_model, default parameters)."""
    return linear_model()


@pytest.fixture(scope="module")
def zoh(plant) -> tuple[np.ndarray, np.ndarray]:
    A, B = plant
    aug = scipy.linalg.expm(np.block([[A, B[:, None]], [np.zeros((1, 5))]]) * H_STEP)
    return aug[:4, :4], aug[:4, 4]


@pytest.fixture(scope="module")
def z_ref(plant) -> np.ndarray:
    A, B = plant
    return ReferenceModel(A, B, REFERENCE).trajectory(t0=T0, h=H_STEP, n_steps=N_LONG)


# --------------------------------------------------------------------------- the harness


@dataclass
class Record:
    """One run: u_k (n,), the signals (n, m) and the errors e_k (n, 4)."""

    u: np.ndarray
    sig: np.ndarray
    e: np.ndarray


def assert_agree(c: np.ndarray, py: np.ndarray, what: str) -> None:
    """|c - py| <= 1e-12 max(1, |c|, |py|) everywhere; else name the first step and column."""
    c, py = np.asarray(c, dtype=float), np.asarray(py, dtype=float)
    assert c.shape == py.shape, (what, c.shape, py.shape)
    scale = np.maximum(1.0, np.maximum(np.abs(c), np.abs(py)))
    bad = ~(np.abs(c - py) <= TOLERANCE * scale)  # NaN counts as a disagreement
    if np.any(bad):
        index = np.argwhere(bad)[0]
        raise AssertionError(
            f"{what}: C and Python differ first at {tuple(int(i) for i in index)}: "
            f"{c[tuple(index)]!r} vs {py[tuple(index)]!r} ({np.count_nonzero(bad)} entries differ)"
        )


def assert_runs_agree(c: Record, py: Record, names: tuple[str, ...]) -> None:
    assert_agree(c.e, py.e, "e")
    assert_agree(c.u, py.u, "u")
    for j, name in enumerate(names):
        assert_agree(c.sig[:, j], py.sig[:, j], name)


def open_loop(ctrl: Any, errors: np.ndarray) -> Record:
    """Step ``ctrl`` through the error sequence ``errors`` (n, 4) from t = T0."""
    n = len(errors)
    ctrl.reset(errors[0].copy(), T0)
    u, sig = np.empty(n), np.empty((n, len(ctrl.signal_names)))
    for k in range(n):
        t = T0 + k * H_STEP
        u[k] = ctrl.step(t, errors[k].copy(), REFERENCE(t))
        sig[k] = ctrl.signals()
    return Record(u, sig, errors)


def disturbance(t: float, e: np.ndarray) -> float:
    """Matched input disturbance: the paper's actuator bias 0.2 e_d + 0.4 + 0.9 sin(0.3 t) plus a faster term."""
    return 0.2 * e[0] + 0.4 + 0.9 * math.sin(0.3 * t) + 0.6 * math.sin(11.0 * t)


def closed_loop(ctrl: Any, zoh: tuple[np.ndarray, np.ndarray], z_ref: np.ndarray, n: int = N_LONG) -> Record:
    """``x_(k+1) = Ad x_k + Bd (u_k + d_k)`` (exact ZOH), ``e_k = x_k - z_r(t_k)``, from x = X0 at T0."""
    Ad, Bd = zoh
    x = X0.copy()
    u, sig, es = np.empty(n), np.empty((n, len(ctrl.signal_names))), np.empty((n, 4))
    ctrl.reset(x - z_ref[0], T0)
    for k in range(n):
        t = T0 + k * H_STEP
        e = x - z_ref[k]
        u[k] = ctrl.step(t, e, REFERENCE(t))
        sig[k], es[k] = ctrl.signals(), e
        x = Ad @ x + Bd * (u[k] + disturbance(t, e))
    return Record(u, sig, es)


def both(make: Callable[[str], Any], run: Callable[[Any], Record]) -> tuple[Record, Record, tuple[str, ...]]:
    """Run ``make("c")`` and ``make("python")`` through ``run``; assert they agree; return both records."""
    c_ctrl, py_ctrl = make("c"), make("python")
    assert c_ctrl.core == "c" and py_ctrl.core == "python"
    assert c_ctrl.signal_names == py_ctrl.signal_names
    c, py = run(c_ctrl), run(py_ctrl)
    assert_runs_agree(c, py, c_ctrl.signal_names)
    return c, py, c_ctrl.signal_names


def proposed(plant: tuple[np.ndarray, np.ndarray], **overrides: Any) -> Callable[[str], ProposedController]:
    A, B = plant
    params = ProposedParams(A=A, B=B, H=H_PAPER, E=E_PAPER, h=H_STEP, **overrides)
    return lambda core: ProposedController(params, core=core)  # type: ignore[arg-type]


def smc_surface(plant: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The SMC's surface row: Ackermann, sliding poles -2, -3, -4 (1/s)."""
    return ackermann_surface(*plant, poles=[-2.0, -3.0, -4.0])


def column(record: Record, names: tuple[str, ...], name: str) -> np.ndarray:
    return record.sig[:, names.index(name)]


# ---------------------------------------------------------------------- open-loop errors


def _shapes() -> dict[str, np.ndarray]:
    t = T0 + np.arange(N_OPEN, dtype=np.int64).astype(float) * H_STEP
    rng = np.random.default_rng(20250245)
    levels = rng.normal(scale=0.1, size=(N_OPEN // 300 + 1, 4))
    frequencies = np.array([1.3, 2.9, 5.1, 7.7])
    chirp_phase = 2.0 * np.pi * (0.5 * t + 2.0 * t**2)
    return {
        "decaying-oscillation": X0[None, :] * (np.exp(-0.2 * t) * np.cos(3.0 * t))[:, None],
        "staircase": levels[np.arange(N_OPEN) // 300],
        "multi-sine-and-ramp": 0.08 * np.sin(frequencies[None, :] * t[:, None]) + 0.02 * (t - T0)[:, None],
        "chirp": 0.2 * np.sin(chirp_phase)[:, None] * np.array([1.0, -0.5, 0.25, 2.0]),
        "random-walk": np.cumsum(rng.normal(scale=3e-3, size=(N_OPEN, 4)), axis=0),
        "large": 40.0 * np.sin(frequencies[None, :] * t[:, None] + 1.0),  # phi underflows, terms saturate
        "zero": np.zeros((N_OPEN, 4)),  # s = 0 throughout: sg(0)
    }


SHAPES = _shapes()


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize(
    "case",
    [
        {},
        {"adaptive_bound": True, "sign": SignFunction("sat", eps=0.05), "eps": 0.02, "u_max": 5.0},
        {"sign": SignFunction("sign"), "u_max": 3.0},
        {"error_filter": [0.0, 0.003, 0.01, 0.02], "u_max": 5.0},
    ],
    ids=["paper-smooth", "adaptive-sat-saturated", "paper-sign-saturated", "paper-error-filter-saturated"],
)
def test_proposed_open_loop_sequences_agree(plant, shape, case):
    both(proposed(plant, **case), lambda ctrl: open_loop(ctrl, SHAPES[shape]))


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("kind", SIGN_KINDS)
def test_smc_open_loop_sequences_agree(plant, shape, kind):
    A, B = plant
    params = SlidingModeParams(A=A, B=B, E=smc_surface(plant), h=H_STEP, sign=SignFunction(kind, eps=0.05))
    both(lambda core: SlidingModeController(params, core=core), lambda ctrl: open_loop(ctrl, SHAPES[shape]))  # type: ignore[arg-type]


@pytest.mark.parametrize("shape", SHAPES)
def test_linear_open_loop_sequences_agree(plant, shape):
    A, B = plant
    c, _, _ = both(
        lambda core: StateFeedbackController(A=A, B=B, H=H_PAPER, h=H_STEP, core=core),  # type: ignore[arg-type]
        lambda ctrl: open_loop(ctrl, SHAPES[shape]),
    )
    # and it is H e (to rounding: the terms of the large shape cancel to ~1e-14 of their size)
    scale = max(1.0, float(np.max(np.abs(SHAPES[shape]) @ np.abs(H_PAPER))))
    np.testing.assert_allclose(c.u, SHAPES[shape] @ H_PAPER, rtol=0, atol=1e-15 * scale)


def test_the_error_filter_is_a_first_order_lowpass_from_e0(plant):
    """With the estimator and the robust gains off, u_k = H y_k. For a constant error e
    after the reset at e0, y_k = y_(k-1) + (1 - k_e)(e - y_(k-1)) with y_(-1) = e0 gives
    y_k - e = k_e^(k+1) (e0 - e), k_e = exp(-h / tau_e) per component (k_e = 0: y_k = e)."""
    taus = np.array([0.0, 0.002, 0.005, 0.02])
    k_e = np.array([0.0, *np.exp(-H_STEP / taus[1:])])
    e0, e = np.array([0.1, -0.2, 0.3, 0.4]), np.array([0.01, 0.02, -0.03, 0.05])
    quiet = {"a1": 0.0, "a2": 0.0, "a3": 0.0, "a4": 0.0, "estimator": EstimatorParams(enabled=False)}
    for core in ("c", "python"):
        ctrl = proposed(plant, error_filter=taus, **quiet)(core)
        ctrl.reset(e0, T0)
        u = [ctrl.step(T0 + k * H_STEP, e.copy(), 0.0) for k in range(60)]
        expected = [float(H_PAPER @ (e + k_e ** (k + 1) * (e0 - e))) for k in range(60)]
        np.testing.assert_allclose(u, expected, rtol=1e-12, atol=1e-15)
    assert ctrl.report()["error_filter"] == taus.tolist()
    with pytest.raises(ControllerConfigError, match="error_filter must be 4 time constants >= 0"):
        proposed(plant, error_filter=[0.0, -0.01, 0.0, 0.0])("c")


# ------------------------------------------------------------------------- closed loops

CLOSED_LOOP_CASES: dict[str, dict[str, Any]] = {
    **{f"paper-{kind}": {"sign": SignFunction(kind, eps=0.05)} for kind in SIGN_KINDS},
    **{
        # eps = 0.002: a dead zone |Phi s| <= 0.004 that s crosses with every sign function
        f"adaptive-{kind}": {"adaptive_bound": True, "eps": 0.002, "eta": 2.0, "sign": SignFunction(kind, eps=0.05)}
        for kind in SIGN_KINDS
    },
    "paper-no-estimator": {"estimator": EstimatorParams(enabled=False)},
    "adaptive-no-estimator": {"adaptive_bound": True, "eps": 0.02, "estimator": EstimatorParams(enabled=False)},
    "paper-saturated": {"u_max": 2.0},
    "adaptive-saturated": {"adaptive_bound": True, "eps": 0.02, "eta": 2.0, "u_max": 2.0},
    "paper-saturated-no-estimator": {"u_max": 2.0, "estimator": EstimatorParams(enabled=False)},
    "paper-error-filter": {"error_filter": [0.0, 0.0, 0.01, 0.01]},
    "paper-no-fixed-time-terms": {
        "fixed_time_terms": False,
        "estimator_fixed_time_terms": False,
        "sign": SignFunction("tanh"),
    },
}


@pytest.mark.slow
@pytest.mark.parametrize("case", CLOSED_LOOP_CASES)
def test_proposed_closed_loop_agrees_over_20000_steps(plant, zoh, z_ref, case):
    options = CLOSED_LOOP_CASES[case]
    c, _, names = both(proposed(plant, **options), lambda ctrl: closed_loop(ctrl, zoh, z_ref))
    # the run exercised what the case claims
    s = column(c, names, "s")
    assert s[0] == 0.0 and np.any(s > 1e-3) and np.any(s < -1e-3)
    if options.get("estimator", EstimatorParams()).enabled:
        assert np.max(np.abs(column(c, names, "xi_hat"))) > 1e-3 and np.max(column(c, names, "gamma_norm")) > 0
        assert np.max(column(c, names, "lambda_min_P")) > 0
    else:
        assert not np.any(column(c, names, "u_d")) and not np.any(column(c, names, "w_hat_1"))
    if "u_max" in options:
        command = column(c, names, "u_n") + column(c, names, "u_d") + column(c, names, "u_s")
        saturated = np.abs(command) > options["u_max"]
        assert np.all(np.abs(c.u[saturated]) == options["u_max"]) and 0 < np.mean(saturated) < 1
    if options.get("adaptive_bound"):
        growth = np.diff(column(c, names, "eps_r_hat"))
        assert np.any(growth == 0.0) and np.any(growth > 0.0)  # the dead zone entered and left


@pytest.mark.parametrize("kind", SIGN_KINDS)
def test_smc_closed_loop_agrees_over_20000_steps(plant, zoh, z_ref, kind):
    A, B = plant
    params = SlidingModeParams(A=A, B=B, E=smc_surface(plant), h=H_STEP, sign=SignFunction(kind, eps=0.05))
    c, _, names = both(
        lambda core: SlidingModeController(params, core=core), lambda ctrl: closed_loop(ctrl, zoh, z_ref)
    )  # type: ignore[arg-type]
    sigma = column(c, names, "sigma")
    assert np.any(sigma > 0) and np.any(sigma < 0)


def test_linear_closed_loop_agrees_over_20000_steps(plant, zoh, z_ref):
    A, B = plant
    c, _, _ = both(
        lambda core: StateFeedbackController(A=A, B=B, H=H_PAPER, h=H_STEP, core=core),  # type: ignore[arg-type]
        lambda ctrl: closed_loop(ctrl, zoh, z_ref),
    )
    assert np.max(np.abs(c.u)) > 1.0


# --------------------------------------------------------------------- the reference model


def test_reference_model_step_follows_the_python_trajectory(plant):
    """cc_reference_step over 20 000 steps against the numpy trajectory of ReferenceModel (the
    augmented exact discretisation, in blocks), with phases, an offset and a zero frequency in r,
    from z0 != 0 at T0 != 0; and ReferenceModel.trajectory, which the loops use, is the C step
    taken once per point to the bit (what the exported controller FMU computes on a target)."""
    A, B = plant
    signal = SinusoidSum(
        terms=(
            *PAPER_REFERENCE_TERMS,
            Sinusoid(0.3, 7.0, 0.4, "sin"),
            Sinusoid(0.05, 0.0, 0.3, "cos"),
        ),
        offset=0.1,
    )
    z0 = np.array([0.01, -0.02, 0.03, 0.04])
    model = ReferenceModel(A, B, signal, z0=z0)
    expected = model.blocked_trajectory(t0=T0, h=H_STEP, n_steps=N_LONG)  # numpy, no C
    Phi, Gamma = model.augmented_step(H_STEP)  # the discretisation the Python model uses
    stepper = native.NativeReferenceModel(Phi, Gamma, [term.angular_frequency for term in signal.terms])
    got = stepper.trajectory(z0, t0=T0, h=H_STEP, n_steps=N_LONG)
    assert_agree(got, expected, "z_r")
    one_by_one = [z0]
    for k in range(N_LONG):
        one_by_one.append(stepper.step(one_by_one[-1], T0 + k * H_STEP))
    assert np.array_equal(model.trajectory(t0=T0, h=H_STEP, n_steps=N_LONG), np.array(one_by_one))
    assert np.max(np.abs(expected)) > 0.05  # a real trajectory
    # one step by hand: Phi z + Gamma w(t)
    t = T0 + 17 * H_STEP
    w = np.concatenate(
        [[math.sin(term.angular_frequency * t), math.cos(term.angular_frequency * t)] for term in signal.terms]
        + [[1.0]]
    )
    np.testing.assert_allclose(stepper.step(expected[17], t), Phi @ expected[17] + Gamma @ w, rtol=0, atol=1e-15)


def test_reference_model_refuses_what_it_cannot_hold():
    Phi, Gamma = np.eye(4), np.zeros((4, 3))
    with pytest.raises(ValueError, match="Gamma 4 x 5"):
        native.NativeReferenceModel(Phi, Gamma, [1.0, 2.0])
    with pytest.raises(ValueError, match="at most 8"):
        native.NativeReferenceModel(Phi, np.zeros((4, 19)), [1.0] * 9)


# ------------------------------------------------------------------ building blocks, interface


def test_sign_functions_and_min_eigenvalue_match_numpy():
    library = native.load()
    eps = 0.05
    corners = [sign * eps * f for sign in (-1.0, 1.0) for f in (0.999, 1.0, 1.001, 1.02)]  # sat's kinks
    for y in (-3.0, -0.7, -1e-3, -1e-300, 0.0, 1e-300, 2e-4, 0.4, 25.0, *corners):
        for kind in SIGN_KINDS:
            sg = SignFunction(kind, b=7.0, eps=eps)
            assert library.sign(y, sg.code, sg.b, sg.eps) == pytest.approx(float(sg(y)), rel=1e-15, abs=1e-16)
    assert library.sign(0.0, CL.SIGN_SIGN, 1.0, 1.0) == 0.0
    rng = np.random.default_rng(5)
    for trial in range(200):
        M = rng.normal(size=(4, 4))
        M = M @ M.T if trial % 2 else np.outer(M[0], M[0]) * 1e-3  # positive definite, rank one
        expected = np.linalg.eigvalsh(M)[0]
        assert library.sym4_min_eigenvalue(M) == pytest.approx(expected, abs=1e-12 * max(1.0, np.max(np.abs(M))))


def test_signal_order_follows_the_layout(plant):
    A, B = plant
    for adaptive in (False, True):
        ctrl = ProposedController(ProposedParams(A=A, B=B, H=H_PAPER, h=H_STEP, adaptive_bound=adaptive))
        offsets = [PROPOSED_SIGNAL_OFFSETS[name] for name in ctrl.signal_names]
        assert offsets == list(range(len(offsets)))
        assert ("eps_r_hat" in ctrl.signal_names) is adaptive


def test_core_is_checked_and_the_python_core_has_no_compiled_form(plant):
    from cosim.loop.blocks import Disturbance
    from cosim.loop.compiled import Fallback, compiled_form
    from cosim.plant import MASTER_OUTPUTS

    A, B = plant
    params = ProposedParams(A=A, B=B, H=H_PAPER, h=H_STEP)
    with pytest.raises(ControllerConfigError, match=r"core must be one of \['c', 'python'\], got 'numba'"):
        ProposedController(params, core="numba")  # type: ignore[arg-type]
    with pytest.raises(ControllerConfigError, match="core must be one of"):
        StateFeedbackController(A=A, B=B, H=H_PAPER, h=H_STEP, core="C")  # type: ignore[arg-type]

    class Plant:
        output_names = MASTER_OUTPUTS

        def native_step_interface(self) -> None:
            raise RuntimeError("reached the plant: the controller has a compiled form")

    for core in ("c", "python"):
        ctrl = ProposedController(params, core=core)  # type: ignore[arg-type]
        master = SimpleNamespace(
            plant=Plant(), controller=ctrl, controller_columns=ctrl.signal_names, disturbance=Disturbance()
        )
        if core == "python":
            assert ctrl.native_step() is None and isinstance(compiled_form(master, [], np.zeros(1)), Fallback)
        else:
            _, par, state, _sig = ctrl.native_step()  # type: ignore[misc]
            assert par.shape == (CL.PROPOSED_PAR_SIZE,) and state.shape == (CL.PROPOSED_STATE_SIZE,)
            with pytest.raises(RuntimeError, match="reached the plant"):
                compiled_form(master, [], np.zeros(1))


def test_python_core_state_and_report_match_the_c_core(plant):
    A, B = plant
    for adaptive in (False, True):
        ctrls = [
            ProposedController(ProposedParams(A=A, B=B, H=H_PAPER, h=H_STEP, adaptive_bound=adaptive), core=core)  # type: ignore[arg-type]
            for core in ("c", "python")
        ]
        for ctrl in ctrls:
            open_loop(ctrl, SHAPES["decaying-oscillation"][:500])
        c_state, py_state = (ctrl.estimator_state() for ctrl in ctrls)
        for name in c_state:
            assert_agree(np.atleast_1d(c_state[name]), np.atleast_1d(py_state[name]), name)
        assert ctrls[0].lambda_min_P_max == pytest.approx(ctrls[1].lambda_min_P_max, abs=1e-15)
        assert ctrls[0].report().keys() == ctrls[1].report().keys()


def _controllers(plant: tuple[np.ndarray, np.ndarray], core: str) -> list[Any]:
    A, B = plant
    smc = SlidingModeParams(A=A, B=B, E=smc_surface(plant), h=H_STEP, sign=SignFunction("sat", eps=0.05))
    return [
        proposed(plant)(core),
        proposed(plant, adaptive_bound=True, eps=0.002)(core),
        StateFeedbackController(A=A, B=B, H=H_PAPER, h=H_STEP, core=core),  # type: ignore[arg-type]
        SlidingModeController(smc, core=core),  # type: ignore[arg-type]
    ]


@pytest.mark.parametrize("core", ["c", "python"])
def test_a_copy_steps_independently_from_the_same_state(plant, core):
    """copy.copy, deepcopy and pickling give a controller in the same state that steps on
    its own; the exported FMU's read-before-step (its slave's _state_copy) relies on it."""
    import copy
    import pickle

    from cosim.export.controller_slave import _state_copy

    errors = SHAPES["chirp"]
    for ctrl in _controllers(plant, core):
        ctrl.reset(errors[0].copy(), T0)
        for k in range(200):
            ctrl.step(T0 + k * H_STEP, errors[k].copy(), 0.0)
        copies = [_state_copy(ctrl), copy.copy(ctrl), copy.deepcopy(ctrl), pickle.loads(pickle.dumps(ctrl))]
        for twin in copies:
            assert twin.core == core
            for k in range(200, 260):  # the twins run ahead ...
                twin.step(T0 + k * H_STEP, errors[k].copy(), 0.0)
        u = [ctrl.step(T0 + k * H_STEP, errors[k].copy(), 0.0) for k in range(200, 260)]  # ... the original did not
        fresh = type(ctrl).__copy__(ctrl)
        for twin in copies:
            assert np.array_equal(twin.signals(), ctrl.signals()), type(ctrl).__name__
        again = [fresh.step(T0 + k * H_STEP, errors[k].copy(), 0.0) for k in range(260, 300)]
        assert again == [ctrl.step(T0 + k * H_STEP, errors[k].copy(), 0.0) for k in range(260, 300)]
        assert len(set(u)) > 1


# -------------------------------------------------------------------- the harness can fail

MUTANTS = {
    # u_f filters the command instead of the applied force: visible only under saturation
    "u_f-takes-the-command": ("ccore_proposed.c", "cc_lowpass(uf, u, kf)", "cc_lowpass(uf, u_command, kf)"),
    # the sign of the mu0 term of eq. (31)
    "mu0-sign": ("ccore_proposed.c", "cc_sign(gi, kind, sgb, sgeps)", "cc_sign(-gi, kind, sgb, sgeps)"),
    # a smooth sign 2e-10 off: below any plot, above the tolerance
    "smooth-sign-slope": ("ccore_blocks.c", "tanh(0.5 * b * y)", "tanh(0.5000000001 * b * y)"),
    # the anti-windup term of the integral dropped
    "no-anti-windup": (
        "ccore_proposed.c",
        "double acc = Phi * (u - u_command);",
        "double acc = 0.0 * (u - u_command);",
    ),
    # the error filters start from 0 instead of e(0): a start transient (only with a filter on)
    "error-filter-starts-at-zero": (
        "ccore_proposed.c",
        "state[CC_PROPOSED_S_EIN + j] = e0[j];",
        "state[CC_PROPOSED_S_EIN + j] = 0.0 * e0[j];",
        {"error_filter": [0.0, 0.0, 0.0, 0.02]},
    ),
}


class _Stepper:
    """A NativeController of a given library behind the controller interface."""

    def __init__(self, core: native.NativeController, names: tuple[str, ...]) -> None:
        self.core, self.signal_names = core, names

    def reset(self, e0: np.ndarray, t0: float) -> None:
        self.core.reset(e0, t0)

    def step(self, t: float, e: np.ndarray, r: float) -> float:
        return self.core.step(e, r)

    def signals(self) -> np.ndarray:
        return self.core.sig.copy()


@pytest.mark.parametrize("mutant", MUTANTS)
def test_a_wrong_c_core_is_caught(plant, zoh, z_ref, tmp_path, mutant):
    source = tmp_path / "csrc"
    shutil.copytree(native_build.SOURCE_DIR, source)
    file, old, new, *extra = MUTANTS[mutant]
    text = (source / file).read_text()
    assert text.count(old) == 1
    (source / file).write_text(text.replace(old, new))
    library = native.open_library(native_build.build(source_dir=source, build_root=tmp_path / "builds"))
    make = proposed(plant, u_max=2.0, sign=SignFunction("smooth"), **(extra[0] if extra else {}))
    reference = make("python")
    params = reference.params
    wrong = _Stepper(
        native.NativeController("proposed", pack_proposed(params), n_signals=11, library=library),
        reference.signal_names,
    )
    right = make("c")
    assert_runs_agree(
        closed_loop(right, zoh, z_ref, n=2000), closed_loop(reference, zoh, z_ref, n=2000), right.signal_names
    )
    with pytest.raises(AssertionError, match="C and Python differ"):
        assert_runs_agree(
            closed_loop(wrong, zoh, z_ref, n=2000), closed_loop(reference, zoh, z_ref, n=2000), right.signal_names
        )


def test_the_comparison_catches_a_difference_just_above_the_tolerance():
    values = np.array([0.3, -2.0, 1e3, 0.0])
    assert_agree(values, values * (1 + 0.9e-12), "x")
    with pytest.raises(AssertionError, match="differ first at \\(2,\\)"):
        assert_agree(values, values + np.array([0.0, 0.0, 2e-9, 0.0]), "x")
    with pytest.raises(AssertionError, match="differ first at \\(3,\\)"):
        assert_agree(values, values + np.array([0.0, 0.0, 0.0, 1.1e-12]), "x")
    with pytest.raises(AssertionError):
        assert_agree(np.array([np.nan]), np.array([np.nan]), "x")
