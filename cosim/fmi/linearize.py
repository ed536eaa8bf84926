"""The controller's design model from the plant FMU itself: linearise its ME derivatives.

:func:`linearize_fmu` evaluates the FMU's Model Exchange right-hand side at an
operating point and takes central finite differences, in the master's SI state
order ``z = [d, theta, d_dot, theta_dot]`` and input ``u``, so a vendor FMU with
other names and units gives the same ``(A, B)`` as our own once its mapping is
applied. The mapped outputs may be the FMU's continuous states themselves, or be
computed from them (outputs ``initial="calculated"`` of local states, in other
units, signs or order): then the output map is linearised too, ``C = dz/dx``, and
the model is carried over to the outputs, ``A = C A_x C^-1``, ``B = C B_x``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import FmuError, MappingError
from cosim.fmi.archive import inspect_fmu
from cosim.fmi.mapping import PlantMapping
from cosim.fmi.plant import FmuPlant
from cosim.plant import MASTER_OUTPUTS

__all__ = ["linearize_fmu"]


def _state_index(model_description: Any, variable_name: str) -> int | None:
    """Index of ``variable_name`` in the FMU's continuous-state vector, or None.

    The state vector is ordered as ``ModelStructure/Derivatives``; a derivative's
    ``derivative`` attribute names its state. A mapped variable also matches a state
    it aliases (same type and value reference, FMI 2 aliasing).
    """
    variables = {v.name: v for v in model_description.modelVariables}
    target = variables[variable_name]
    for index, derivative in enumerate(model_description.derivatives):
        state = derivative.variable.derivative
        if state is None:
            continue
        if state is target or (state.type == target.type and state.valueReference == target.valueReference):
            return index
    return None


def linearize_fmu(
    fmu_path: str | Path,
    mapping: PlantMapping | None = None,
    *,
    operating_point: Sequence[float] | None = None,
    input_point: float = 0.0,
    rel_step: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:
    """Linearise a plant FMU about an operating point by central finite differences.

    ``A[i, j] = (f_i(z + e_j dz_j, u) - f_i(z - e_j dz_j, u)) / (2 dz_j)`` and likewise
    ``B`` with ``du``, where ``f`` is the FMU's Model Exchange derivative function
    expressed in SI through the mapping: with the output map ``z = S x + o`` of the
    four mapped states (``S`` diagonal of the scales) and the input map
    ``u_fmu = (u - o_u) / s_u``, ``f(z, u) = S dx/dt(S^-1 (z - o), u_fmu)``. The
    disturbance inputs are held at 0 (SI). Steps are ``dz_j = rel_step * max(|z_j|, 1)``
    and ``du = rel_step * max(|u|, 1)`` in SI units; the truncation error of the
    central difference is O(rel_step^2) and the rounding error O(eps / rel_step), so
    the default 1e-6 gives about 1e-9 absolute error for O(1) entries. Time is the
    FMU's start time (the plant of plant.md is autonomous); the mapping's parameters are
    set before initialisation.

    Parameters
    ----------
    fmu_path : str or Path
        The plant FMU; it must have a Model Exchange interface with a binary for
        this platform.
    mapping : PlantMapping, optional
        Signal mapping (default: our CartPendulum FMU's identity mapping). The FMU must
        have four continuous states; its four mapped outputs are those states (or
        aliases of them), or are computed from them one to one (then the output map
        is linearised too, see the module docstring). The mapping's parameters (the
        initial state among them) are set before initialisation.
    operating_point : sequence of 4 float, optional, keyword-only
        ``[d (m), theta (rad), d_dot (m/s), theta_dot (rad/s)]``; default the origin.
    input_point : float, keyword-only
        Actuator force ``u`` (N) at the operating point; default 0.
    rel_step : float, keyword-only
        Relative finite-difference step, in (0, 1e-2).

    Returns
    -------
    A : numpy.ndarray, shape (4, 4)
        State matrix in SI (1/s, 1/s^2 blocks).
    B : numpy.ndarray, shape (4,)
        Input column in SI (per N).

    Raises
    ------
    cosim.errors.FmuError
        If the FMU has no Model Exchange interface (or no ME binary), or bad file.
    cosim.errors.MappingError
        If the mapping does not fit the FMU, the FMU has another number of continuous
        states than four, or the mapped outputs do not determine its states (their
        Jacobian is singular, or no state gives the operating point).
    ValueError
        On a bad operating point, input point or step.

    References
    ----------
    Paper eq. (1) (the nonlinear model) and eq. (2) (its linearisation); at the
    hanging position of plant.md's FMU the result equals the analytic
    ``A = [[0, I], [-J/D, -V/D]]``, ``B = [0; G/D]``.
    """
    mapping = PlantMapping.default() if mapping is None else mapping
    z0 = _checked_point(operating_point, input_point, rel_step)
    info = inspect_fmu(fmu_path)
    if not info.has_me or not info.me_binary:
        what = "no Model Exchange interface" if not info.has_me else "no Model Exchange binary for this platform"
        raise FmuError(
            f"cannot linearise {info.path.name}: it has {what}; give the design model as "
            "physical parameters or as matrices A, B instead"
        )
    # shared: the run that checks its mapping this way loads the same FMU next
    with FmuPlant(fmu_path, mapping, interface="me", instance_name="linearize", shared_extraction=True) as plant:
        md = plant.model_description
        order = _mapped_state_indices(md, mapping)
        n_states = len(md.derivatives)
        plant.initialize(0.0)
        n_inputs = len(plant.input_names)

        def set_input(u: float) -> None:
            inputs = np.zeros(n_inputs)
            inputs[0] = u  # "u" is always the first mapped input
            plant.set_inputs(inputs)

        if order is None:  # outputs computed from the states: through the output map
            return _through_output_map(plant, set_input, z0, float(input_point), rel_step, fmu_name=info.path.name)
        scale = np.array([mapping.outputs[k].scale for k in MASTER_OUTPUTS])
        offset = np.array([mapping.outputs[k].offset for k in MASTER_OUTPUTS])

        def f(z: np.ndarray, u: float) -> np.ndarray:
            set_input(u)
            x = np.empty(n_states)
            x[order] = (z - offset) / scale
            dx = plant.state_derivatives(x)
            return scale * dx[order]

        return _central_differences(f, z0, float(input_point), rel_step)


#: Newton iterations that move the FMU's state onto the operating point (output map path).
_NEWTON_ITERATIONS = 30
#: The output map's Jacobian C is taken as singular beyond this condition number.
_CONDITION_LIMIT = 1e10


def _through_output_map(
    plant: FmuPlant,
    set_input: Callable[[float], None],
    z0: np.ndarray,
    u0: float,
    rel_step: float,
    *,
    fmu_name: str,
) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` in the mapped outputs of an FMU whose outputs are computed from its states.

    With the output map ``z = g(x)`` (the FMU's outputs, mapped to SI) and ``x' = f(x, u)``
    (its derivatives): the state ``x*`` with ``g(x*) = z0`` is found by Newton's method
    from the FMU's own initial state; then ``C = dg/dx``, ``A_x = df/dx``, ``B_x = df/du``
    by central differences at ``x*`` (steps ``rel_step * max(|x_j|, nominal_j)``, the
    nominal values the FMU declares), and ``A = C A_x C^-1``, ``B = C B_x``.
    """
    integrator = plant.integrator
    assert integrator is not None  # a Model Exchange plant
    n = integrator.n
    if n != 4:
        raise MappingError(
            f"cannot linearise {fmu_name} through its output map: it has {n} continuous states, and its four "
            "mapped outputs determine the state only when there are exactly four"
        )
    nominal = np.maximum(integrator.abs_tolerances / integrator.rtol, 1e-300)
    set_input(u0)

    def jacobian(function: Callable[[np.ndarray], np.ndarray], x: np.ndarray) -> np.ndarray:
        columns = []
        for j, dx in enumerate(rel_step * np.maximum(np.abs(x), nominal)):
            step = np.zeros(n)
            step[j] = dx
            columns.append((function(x + step) - function(x - step)) / (2.0 * dx))
        return np.column_stack(columns)

    def invertible(C: np.ndarray) -> np.ndarray:
        if not np.all(np.isfinite(C)) or np.linalg.cond(C) > _CONDITION_LIMIT:
            raise MappingError(
                f"cannot linearise {fmu_name} through its output map: the four mapped outputs do not determine "
                f"its four continuous states (dz/dx is singular: {np.array2string(C, precision=4)})"
            )
        return C

    x = integrator.x.copy()  # the FMU's own initial state
    tolerance = 1e-10 * max(1.0, float(np.max(np.abs(z0))))
    for _ in range(_NEWTON_ITERATIONS):
        residual = plant.outputs_at(x) - z0
        if np.max(np.abs(residual)) <= tolerance:
            break
        x = x - np.linalg.solve(invertible(jacobian(plant.outputs_at, x)), residual)
    else:
        raise MappingError(
            f"cannot linearise {fmu_name} through its output map: no state gives the mapped outputs "
            f"{z0.tolist()} (Newton's method did not converge in {_NEWTON_ITERATIONS} iterations)"
        )
    C = invertible(jacobian(plant.outputs_at, x))
    A_x = jacobian(plant.state_derivatives, x)
    du = rel_step * max(abs(u0), 1.0)
    set_input(u0 + du)
    plus = plant.state_derivatives(x)
    set_input(u0 - du)
    minus = plant.state_derivatives(x)
    set_input(u0)
    B_x = (plus - minus) / (2.0 * du)
    return C @ A_x @ np.linalg.inv(C), C @ B_x


def _checked_point(operating_point: Sequence[float] | None, input_point: float, rel_step: float) -> np.ndarray:
    """The operating point as an array, after checking it, the input point and the step."""
    z0 = np.zeros(4) if operating_point is None else np.asarray(operating_point, dtype=float)
    if z0.shape != (4,) or not np.all(np.isfinite(z0)):
        raise ValueError(
            f"operating_point must be 4 finite numbers [d, theta, d_dot, theta_dot], got {operating_point!r}"
        )
    if not (isinstance(input_point, (int, float)) and math.isfinite(input_point)):
        raise ValueError(f"input_point must be a finite number (N), got {input_point!r}")
    if not (isinstance(rel_step, (int, float)) and 0.0 < rel_step < 1e-2):
        raise ValueError(f"rel_step must be in (0, 0.01), got {rel_step!r}")
    return z0


def _mapped_state_indices(model_description: Any, mapping: PlantMapping) -> np.ndarray | None:
    """The index in the FMU's state vector of each mapped output (master order) when the
    four mapped outputs are its four continuous states, one each (or aliases of them);
    None when they are not (outputs computed from the states: :func:`_through_output_map`)."""
    md = model_description
    indices = [_state_index(md, signal.variable) for signal in mapping.outputs.values()]
    if any(i is None for i in indices) or len(set(indices)) != 4 or len(md.derivatives) != 4:
        return None
    return np.array(indices)


def _central_differences(
    f: Callable[[np.ndarray, float], np.ndarray], z0: np.ndarray, u0: float, rel_step: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of ``z' = f(z, u)`` at ``(z0, u0)`` by central differences (steps in SI:
    ``rel_step * max(|value|, 1)``)."""
    A = np.empty((4, 4))
    for j in range(4):
        dz = rel_step * max(abs(z0[j]), 1.0)
        step = np.zeros(4)
        step[j] = dz
        A[:, j] = (f(z0 + step, u0) - f(z0 - step, u0)) / (2.0 * dz)
    du = rel_step * max(abs(u0), 1.0)
    B = (f(z0, u0 + du) - f(z0, u0 - du)) / (2.0 * du)
    return A, B
