"""``coupling = "jacobi"``: both loops apply the controller's u one exchange late, alike.

The reference for the schedule is a replay: a fresh controller stepped over the run's own
recorded errors e_k gives u_k; a jacobi run must have applied u_(k-1) over [t_k, t_k + h)
(u_0 over the first step) with the signals behind it. The compiled loop must give the
Python loop's rows to 1e-12, over more than one kernel block.
"""

from __future__ import annotations

import numpy as np
import pytest

from controller import make_controller
from controller.design import linear_model, nominal_mass_matrix
from cosim.fmi import FmuPlant, PlantMapping
from cosim.loop.blocks import ActuatorFault, Disturbance, ReferenceModel, Sinusoid, SinusoidSum
from cosim.loop.master import Master
from cosim.loop.observers import Recorder

H = 1e-3
N_STEPS = 5000  # more than one compiled block (4096 rows)
Z0 = {"d": 0.12, "theta": 0.34, "d_dot": 0.23, "theta_dot": 0.19}
SIGNALS = ["s", "xi_hat", "w_hat_1", "w_hat_2", "w_hat_3", "w_hat_4", "u_n", "u_d", "u_s", "gamma_norm"]


def _controller():
    A, B = linear_model()
    return make_controller("proposed", A=A, B=B, h=H, options={"H": "paper"})


def _run(fmu, loop, coupling, *, n_steps=N_STEPS):
    A, B = linear_model()
    reference = ReferenceModel(A, B, SinusoidSum(terms=(Sinusoid(0.5, 2.0, 0.0, "sin"), Sinusoid(0.12, 1.5))))
    disturbance = Disturbance(
        kind="paper-random", mass_matrix=nominal_mass_matrix(Mc=18.04, Mp=4.06, lg=0.2, Ir=0.14), seed=11
    )
    fault = ActuatorFault(effectiveness=0.9, bias=0.4, error_gains=(0.2, 0.01, 0.0, 0.0))
    mapping = PlantMapping(
        inputs=PlantMapping.default().inputs, outputs=PlantMapping.default().outputs, parameters=dict(Z0)
    )
    recorder = Recorder()
    with FmuPlant(fmu, mapping, interface="cs") as plant:
        master = Master(
            plant,
            _controller(),
            reference,
            t0=0.0,
            h=H,
            n_steps=n_steps,
            disturbance=disturbance,
            fault=fault,
            coupling=coupling,
            loop=loop,
        )
        master.run([recorder])
    return master.loop_used, recorder.result()


def test_jacobi_compiled_equals_python(fmu2_path):
    used_py, py = _run(fmu2_path, "python", "jacobi")
    used_c, c = _run(fmu2_path, "compiled", "jacobi")
    assert (used_py, used_c) == ("python", "compiled")
    assert py.dtype.names == c.dtype.names and len(py) == len(c) == N_STEPS + 1
    for name in py.dtype.names:
        np.testing.assert_allclose(c[name], py[name], rtol=0.0, atol=1e-12, err_msg=name)
    assert np.ptp(c["u_tilde"]) > 1.0


@pytest.mark.parametrize("loop", ["python", "compiled"])
def test_jacobi_applies_the_u_of_the_exchange_before(fmu2_path, loop):
    _, rows = _run(fmu2_path, loop, "jacobi", n_steps=2000)
    e = np.column_stack([rows[n] for n in ("e_d", "e_theta", "e_d_dot", "e_theta_dot")])
    replay = _controller()
    replay.reset(e[0], 0.0)
    fresh_u, fresh_signals = [], []
    for k in range(len(rows)):
        fresh_u.append(replay.step(k * H, e[k], 0.0))
        fresh_signals.append(replay.signals()[: len(SIGNALS)])
    fresh_u, fresh_signals = np.array(fresh_u), np.array(fresh_signals)
    held_u = np.concatenate([fresh_u[:1], fresh_u[:-1]])  # u_0, u_0, u_1, ..., u_(n-1)
    held_signals = np.concatenate([fresh_signals[:1], fresh_signals[:-1]])
    np.testing.assert_allclose(rows["u"], held_u, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(np.column_stack([rows[n] for n in SIGNALS]), held_signals, rtol=0.0, atol=1e-12)
    # the fault acts on the u the plant receives: u_tilde = 0.9 u + 0.4 + 0.2 e_d + 0.01 e_theta
    expected_tilde = 0.9 * rows["u"] + 0.4 + 0.2 * rows["e_d"] + 0.01 * rows["e_theta"]
    np.testing.assert_allclose(rows["u_tilde"], expected_tilde, rtol=0.0, atol=1e-9)


def test_the_coupling_matters_and_gauss_seidel_is_the_default(fmu2_path):
    _, jacobi = _run(fmu2_path, "compiled", "jacobi", n_steps=1000)
    _, gauss = _run(fmu2_path, "compiled", "gauss-seidel", n_steps=1000)
    assert np.max(np.abs(jacobi["u"] - gauss["u"])) > 1e-3
    A, B = linear_model()
    with FmuPlant(fmu2_path, PlantMapping.default()) as plant:
        master = Master(plant, _controller(), ReferenceModel(A, B, SinusoidSum()), t0=0.0, h=H, n_steps=10)
    assert master.coupling == "gauss-seidel"


def test_an_unknown_coupling_is_refused(fmu2_path):
    A, B = linear_model()
    with FmuPlant(fmu2_path, PlantMapping.default()) as plant:
        with pytest.raises(ValueError, match=r"coupling = 'gs': expected one of 'gauss-seidel', 'jacobi'"):
            Master(plant, _controller(), ReferenceModel(A, B, SinusoidSum()), t0=0.0, h=H, n_steps=10, coupling="gs")
