"""The factory and the parameter dataclasses: documented errors, defaults, interface."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import controller
from controller import (
    H_PAPER,
    METHODS,
    PAPER_PARAMETERS,
    ControllerConfigError,
    EstimatorParams,
    ProposedParams,
    RBFNetwork,
    SignFunction,
    linear_model,
    make_controller,
    method_options,
)
from controller.base import Controller

H_STEP = 1e-3


@pytest.fixture(scope="module")
def plant():
    return linear_model(**PAPER_PARAMETERS)


@pytest.mark.parametrize("method", list(METHODS))
def test_every_method_builds_with_defaults_and_honours_the_protocol(plant, method):
    A, B = plant
    ctrl = make_controller(method, A=A, B=B, h=H_STEP, options={})
    assert isinstance(ctrl, Controller)
    assert ctrl.name == method
    e0 = np.array([0.12, 0.34, 0.23, 0.19])
    ctrl.reset(e0, 0.0)
    u = ctrl.step(0.0, e0, 0.0)
    assert isinstance(u, float) and np.isfinite(u)
    assert len(ctrl.signals()) == len(ctrl.signal_names)
    json.dumps(ctrl.report())  # JSON-serialisable
    # a plain list is accepted and gives what the float64 array gives after the same reset
    ctrl.reset(e0, 0.0)
    u_list = ctrl.step(0.0, e0.tolist(), 0.0)
    assert u_list == u
    options = method_options(method)
    assert options and all({"default", "description"} <= set(spec) for spec in options.values())


def test_describe_options_lists_every_key_with_its_default():
    text = controller.describe_options()
    for method in METHODS:
        assert f"`{method}`" in text
        for key in method_options(method):
            assert f"| `{key}` |" in text
    assert "| `tau` | `0.002` |" in text and "| `lmi_h_max` | `(none)` |" in text
    # norms print as norms, absolute values are escaped, and every row has its 3 cells
    assert "| bound on ‖K‖ (so ‖H‖ <= lmi_h_max / lmi_q_min); omit for none |" in text
    assert "gain of the Phi s \\|s\\| term" in text
    assert "//" not in text and "||" not in text
    for line in text.splitlines():
        if line.startswith("| `"):
            assert len(line.replace("\\|", "").split("|")) == 5, line


def test_proposed_signal_names_and_report(plant):
    A, B = plant
    ctrl = make_controller("proposed", A=A, B=B, h=H_STEP, options={})
    for name in ("s", "xi_hat", "w_hat_1", "w_hat_2", "w_hat_3", "w_hat_4", "lambda_min_P"):
        assert name in ctrl.signal_names
    variant = make_controller("proposed-adaptive-bound", A=A, B=B, h=H_STEP, options={})
    assert "eps_r_hat" in variant.signal_names
    report = ctrl.report()
    assert report["H"] == H_PAPER.tolist()
    poles = np.array([complex(re, im) for re, im in report["poles_A_plus_BH"]])
    assert np.allclose(np.sort_complex(poles), np.sort_complex(np.linalg.eigvals(A + np.outer(B, H_PAPER))))
    for key in ("a1", "a2", "a3", "a4", "E", "Phi", "fixed_time_bound"):
        assert key in report
    assert report["fixed_time_bound"]["T_max"] == "inf"  # nothing run yet: lambda_min(P) = 0


def test_lmi_option_and_its_errors(plant):
    A, B = plant
    ctrl = make_controller("state-feedback", A=A, B=B, h=H_STEP, options={"H": "lmi", "alpha_d": 0.8})
    report = ctrl.report()
    assert report["H_source"] == "lmi"
    assert max(re for re, _ in report["poles_A_plus_BH"]) < -0.8
    with pytest.raises(ControllerConfigError, match=r"H = 'lmi'.*infeasible"):
        make_controller("proposed", A=A, B=B, h=H_STEP, options={"H": "lmi", "alpha_d": 20.0, "lmi_h_max": 1.0})


@pytest.mark.parametrize(
    "method, options, fragments",
    [
        ("proposed", {"foo": 1}, ["unknown controller option 'foo'", "= 1", "valid keys", "tau"]),
        ("proposed", {"tau": 0.0}, ["tau = 0.0", "> 0"]),
        ("proposed", {"tau": "fast"}, ["tau = 'fast'", "finite number"]),
        ("proposed", {"rho": -1.2}, ["rho = -1.2", "> 0"]),
        ("proposed", {"Lambda": [0.6, 0.6]}, ["Lambda = [0.6, 0.6]", "4 finite numbers > 0"]),
        ("proposed", {"Lambda": 0.0}, ["Lambda = 0.0", "> 0"]),
        ("proposed", {"b": -10}, ["b = -10", "> 0"]),
        ("proposed", {"sign": "signum"}, ["sign = 'signum'", "'smooth', 'sign', 'sat', 'tanh'"]),
        ("proposed", {"estimator": 1}, ["estimator = 1", "true or false"]),
        ("proposed", {"error_filter": -0.01}, ["error_filter = -0.01", "time constant >= 0 (s) or a list of 4"]),
        ("proposed", {"error_filter": [0.0, 0.01]}, ["error_filter = [0.0, 0.01]", "[e_d, e_theta, e_d_dot"]),
        ("proposed", {"H": [1.0, 2.0, 3.0, 4.0]}, ["H = [1.0, 2.0, 3.0, 4.0]", "does not stabilise", "poles"]),
        ("proposed", {"H": [1.0, 2.0]}, ["H = [1.0, 2.0]", "'paper' | 'lmi' | 'lmi-saturation' | 'lqr' | a list of 4"]),
        ("proposed", {"E": [-1.2, -0.7, -22.7, -1.0]}, ["E = [-1.2", "E B must be > 0"]),
        ("proposed", {"theta_L": 1.5}, ["theta_L = 1.5", "< 1.0"]),
        ("proposed", {"zeta": 1.5}, ["unknown controller option 'zeta'"]),
        ("proposed-adaptive-bound", {"zeta": 1.0}, ["zeta = 1.0", "> 1.0"]),
        ("proposed-adaptive-bound", {"mu": 6.0}, ["unknown controller option 'mu'"]),
        ("smc", {"E": "paper"}, ["E = 'paper'", "unstable sliding dynamics"]),
        ("smc", {"sliding_poles": [-1.0, -2.0]}, ["sliding_poles = [-1.0, -2.0]", "3 finite numbers"]),
        ("lqr", {"R": 0}, ["R = 0", "> 0"]),
        ("lqr", {"Q": [1, 1, 1]}, ["Q = [1, 1, 1]", "4 numbers"]),
        ("pid", {}, ["unknown controller method 'pid'", "proposed", "smc"]),
    ],
)
def test_bad_options_give_the_documented_error(plant, method, options, fragments):
    A, B = plant
    with pytest.raises(ControllerConfigError) as info:
        make_controller(method, A=A, B=B, h=H_STEP, options=options)
    assert isinstance(info.value, ValueError)
    for fragment in fragments:
        assert fragment in str(info.value), (fragment, str(info.value))


def test_bad_model_and_step(plant):
    A, B = plant
    with pytest.raises(ControllerConfigError, match="h must be"):
        make_controller("proposed", A=A, B=B, h=0.0, options={})
    with pytest.raises(ControllerConfigError, match="shape"):
        make_controller("lqr", A=A, B=B[:3], options={}, h=H_STEP)
    ctrl = make_controller("proposed", A=A, B=B, h=H_STEP, options={})
    with pytest.raises(ControllerConfigError, match="e0 must have shape"):
        ctrl.reset(np.zeros(3))
    with pytest.raises(ControllerConfigError, match="e0 must be finite"):
        ctrl.reset([0.0, np.nan, 0.0, 0.0])


def test_dataclasses_validate_and_are_frozen(plant):
    A, B = plant
    with pytest.raises(ControllerConfigError, match=r"EstimatorParams\.tau must be > 0, got 0"):
        EstimatorParams(tau=0)
    with pytest.raises(ControllerConfigError, match=r"EstimatorParams\.rho must be > 0, got -1"):
        EstimatorParams(rho=-1)
    with pytest.raises(ControllerConfigError, match=r"EstimatorParams\.Lambda must be > 0"):
        EstimatorParams(Lambda=[0.6, 0.6, 0.0, 0.6])
    with pytest.raises(ControllerConfigError, match=r"SignFunction\.b must be > 0, got 0"):
        SignFunction(b=0)
    with pytest.raises(ControllerConfigError, match=r"RBFNetwork\.widths must all be > 0"):
        RBFNetwork(widths=[0.15, -0.15, 0.15, 0.15])
    with pytest.raises(ControllerConfigError, match=r"RBFNetwork\.centres must have shape \(4, 4\)"):
        RBFNetwork(centres=np.zeros((3, 4)))
    with pytest.raises(ControllerConfigError, match=r"ProposedParams\.H = .* does not stabilise"):
        ProposedParams(A=A, B=B, H=-H_PAPER, h=H_STEP)
    with pytest.raises(ControllerConfigError, match=r"ProposedParams\.H must have shape \(4,\)"):
        ProposedParams(A=A, B=B, H=H_PAPER[:3], h=H_STEP)
    with pytest.raises(ControllerConfigError, match=r"ProposedParams\.h must be > 0"):
        ProposedParams(A=A, B=B, H=H_PAPER, h=-1e-3)
    params = ProposedParams(A=A, B=B, H=H_PAPER, h=H_STEP)
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.a1 = 1.0
    with pytest.raises(ValueError):
        params.H[0] = 0.0  # read-only array
    assert params.estimator.Lambda.tolist() == [0.6] * 4 and params.Phi == pytest.approx(1.0048, abs=5e-5)


def test_package_does_not_import_cosim_or_fmpy():
    import pathlib
    import re

    for path in pathlib.Path(controller.__file__).parent.glob("*.py"):
        text = path.read_text()
        assert not re.search(r"^\s*(from|import)\s+(cosim|fmpy)\b", text, re.MULTILINE), path
