"""Build a controller from a method name and the flat options of a scenario's [controller] table.

::

    ctrl = make_controller("proposed", A=A, B=B, h=1e-3, options={"H": "lmi", "alpha_d": 1.0})

``options`` is the scenario's ``[controller]`` table minus ``method``. Every key is
checked: an unknown key, a value of the wrong type or out of range raises
:class:`ControllerConfigError` naming the key, the value, what was expected, and the
valid keys of the method. :func:`method_options` lists each method's keys with their
defaults and meaning (for documentation and messages).

The option specifications and their checks are in :mod:`controller.option_specs` (imported
here too); this module builds the controllers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from controller.base import Controller
from controller.baselines import SlidingModeController, SlidingModeParams, StateFeedbackController
from controller.design import E_PAPER, H_PAPER, as_system, default_E
from controller.design_classical import ackermann_surface, lqr_gain
from controller.errors import ControllerConfigError, DesignError
from controller.lmi_cache import cached_lmi_design
from controller.option_specs import (
    METHODS,
    OPTIONS,
    OptionSpec,
    describe_options,
    method_options,
    resolve_options,
)
from controller.params import (
    EstimatorParams,
    ProposedParams,
    RBFNetwork,
    SignFunction,
    validate_hurwitz,
    validate_surface,
)
from controller.proposed import ProposedController

# the option specifications live in controller.option_specs; imported from here as before
__all__ = [
    "METHODS",
    "OPTIONS",
    "OptionSpec",
    "describe_options",
    "make_controller",
    "method_options",
    "resolve_options",
]


def _fail(method: str, key: str, value: Any, exc: Exception) -> ControllerConfigError:
    return ControllerConfigError(
        f"controller option {key} = {value!r} for method {method!r} is unusable: {exc}; valid keys: "
        f"{', '.join(OPTIONS[method])}"
    )


def _resolve_H(
    method: str, opts: dict[str, Any], A: np.ndarray, B: np.ndarray, raw: Mapping[str, Any]
) -> tuple[np.ndarray, dict]:
    choice = opts["H"]
    if isinstance(choice, str) and choice == "paper":
        return H_PAPER.copy(), {"H_source": "paper"}
    if isinstance(choice, str) and choice == "lmi":
        try:
            # cached by a hash of (A, B, options): see controller.lmi_cache
            design = cached_lmi_design(
                A,
                B,
                alpha_d=opts["alpha_d"],
                q_min=opts["lmi_q_min"],
                margin=opts["lmi_margin"],
                h_max=opts["lmi_h_max"],
                weight_q=opts["lmi_weight_q"],
            )
        except DesignError as exc:
            raise _fail(method, "H", raw.get("H", "lmi"), exc) from exc
        return design.H, {"H_source": "lmi", "lmi": design.to_dict()}
    if isinstance(choice, str) and choice == "lmi-saturation":
        from controller.saturation_design import lmi_saturation_design

        if opts["u_max"] is None or opts["initial_errors"] is None:
            missing = "u_max" if opts["u_max"] is None else "initial_errors"
            raise ControllerConfigError(
                f"controller option H = 'lmi-saturation' for method {method!r} needs the option {missing} "
                f"(u_max in N, initial_errors a list of 4-vectors); valid keys: {', '.join(OPTIONS[method])}"
            )
        try:
            saturation = lmi_saturation_design(
                A,
                B,
                u_max=opts["u_max"],
                initial_errors=opts["initial_errors"],
                alpha_d=opts["alpha_d"],
                margin=opts["lmi_margin"],
            )
        except DesignError as exc:
            raise _fail(method, "H", raw.get("H", "lmi-saturation"), exc) from exc
        return saturation.H, {"H_source": "lmi-saturation", "lmi_saturation": saturation.to_dict()}
    if isinstance(choice, str) and choice == "lqr":
        try:
            H = lqr_gain(A, B, Q=opts["lqr_Q"], R=opts["lqr_R"])
        except DesignError as exc:
            raise _fail(method, "lqr_Q", raw.get("lqr_Q", opts["lqr_Q"].tolist()), exc) from exc
        return H, {"H_source": "lqr", "lqr_Q": opts["lqr_Q"].tolist(), "lqr_R": opts["lqr_R"]}
    return np.asarray(choice, dtype=float), {"H_source": "given"}


def make_controller(method: str, *, A: Any, B: Any, h: float, options: Mapping[str, Any]) -> Controller:
    """Return a ready-to-reset controller of ``method`` for the design model ``(A, B)``.

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    A : array_like, shape (4, 4)
        Design model's state matrix (1/s), e.g. :func:`controller.design.linear_model`
        or a linearised vendor FMU.
    B : array_like, shape (4,) or (4, 1)
        Design model's input column.
    h : float
        Communication step (s, > 0).
    options : Mapping[str, Any]
        The scenario's ``[controller]`` table minus ``method``; see :func:`method_options`.

    Raises
    ------
    ControllerConfigError
        Unknown method or key, a bad value (naming key, value, expectation and the
        valid keys), or a combination that cannot work (e.g. a non-Hurwitz H, E B <= 0,
        an infeasible LMI).
    """
    opts = resolve_options(method, options)
    A_arr, B_arr = _design_model(method, A, B, h)
    if method in ("proposed", "proposed-adaptive-bound"):
        return _proposed(method, opts, A_arr, B_arr, float(h), options)
    if method == "state-feedback":
        return _state_feedback(method, opts, A_arr, B_arr, float(h), options)
    if method == "lqr":
        return _lqr(method, opts, A_arr, B_arr, float(h), options)
    if method == "open-loop":
        from controller.open_loop import OpenLoopController

        return OpenLoopController(opts["u"], h=float(h))
    # method == "smc"
    return _smc(method, opts, A_arr, B_arr, float(h), options)


def _design_model(method: str, A: Any, B: Any, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The design model ``(A, B)`` as arrays, refused unless 4 states; ``h`` refused unless a step (s, > 0)."""
    try:
        A_arr, B_arr = as_system(A, B)
    except DesignError as exc:
        raise ControllerConfigError(f"make_controller({method!r}): design model: {exc}") from exc
    if A_arr.shape != (4, 4):
        raise ControllerConfigError(f"make_controller({method!r}): A must be 4x4, got shape {A_arr.shape}")
    if isinstance(h, bool) or not isinstance(h, (int, float)) or not (math.isfinite(h) and h > 0):
        raise ControllerConfigError(f"make_controller({method!r}): h must be a finite number > 0 (s), got {h!r}")
    return A_arr, B_arr


def _proposed(
    method: str, opts: dict[str, Any], A_arr: np.ndarray, B_arr: np.ndarray, h: float, options: Mapping[str, Any]
) -> ProposedController:
    """The proposed controller (or its adaptive-bound variant) of the resolved options ``opts``."""
    H, H_facts = _resolve_H(method, opts, A_arr, B_arr, options)
    E_choice = opts["E"]
    E = (
        E_PAPER.copy()
        if isinstance(E_choice, str) and E_choice == "paper"
        else (default_E(B_arr) if isinstance(E_choice, str) else E_choice)
    )
    # The two options checked against the design model, each named by its own check.
    try:
        validate_hurwitz("ProposedParams", A_arr, B_arr, np.asarray(H, dtype=float).reshape(4))
    except ControllerConfigError as exc:
        raise _fail(method, "H", options.get("H", opts["H"]), exc) from exc
    try:
        validate_surface("ProposedParams", np.asarray(E, dtype=float).reshape(4), B_arr)
    except ControllerConfigError as exc:
        raise _fail(method, "E", options.get("E", opts["E"]), exc) from exc
    variant = method == "proposed-adaptive-bound"
    # Each method passes the options it has; ProposedParams' own defaults stand for the rest.
    own = {
        name: opts[name] for name in ("a2", "estimator_fixed_time_terms", "zeta", "eta", "eps_r_hat0") if name in opts
    }
    proposed_params = ProposedParams(
        A=A_arr,
        B=B_arr,
        H=H,
        E=E,
        h=float(h),
        a1=opts["a1"],
        a3=opts["a3"],
        a4=opts["a4"],
        eps=opts["eps"],
        sign=SignFunction(kind=opts["sign"], b=opts["b"], eps=opts["sign_eps"]),
        rbf=RBFNetwork(centres=opts["centres"], widths=opts["sigma"]),
        estimator=EstimatorParams(
            tau=opts["tau"],
            rho=opts["rho"],
            Lambda=opts["Lambda"],
            # eq. (46)-(48): the adaptive-bound variant has no mu, mu0 terms in the estimator
            mu=0.0 if variant else opts["mu"],
            mu0=0.0 if variant else opts["mu0"],
            enabled=opts["estimator"],
        ),
        fixed_time_terms=opts["fixed_time_terms"],
        adaptive_bound=variant,
        theta_L=opts["theta_L"],
        u_max=opts["u_max"],
        error_filter=opts["error_filter"],
        **own,
    )
    return ProposedController(proposed_params, design_facts=H_facts)


def _state_feedback(
    method: str, opts: dict[str, Any], A_arr: np.ndarray, B_arr: np.ndarray, h: float, options: Mapping[str, Any]
) -> StateFeedbackController:
    """``u = H e`` with the H of the option ``H``."""
    H, H_facts = _resolve_H(method, opts, A_arr, B_arr, options)
    try:
        return StateFeedbackController(A=A_arr, B=B_arr, H=H, h=float(h), name="state-feedback", design=H_facts)
    except ControllerConfigError as exc:
        raise _fail(method, "H", options.get("H", opts["H"]), exc) from exc


def _lqr(
    method: str, opts: dict[str, Any], A_arr: np.ndarray, B_arr: np.ndarray, h: float, options: Mapping[str, Any]
) -> StateFeedbackController:
    """``u = H e`` with the LQR gain of the options ``Q`` and ``R``."""
    try:
        H = lqr_gain(A_arr, B_arr, Q=opts["Q"], R=opts["R"])
    except DesignError as exc:
        raise _fail(method, "Q", options.get("Q", opts["Q"].tolist()), exc) from exc
    facts = {"lqr_Q": opts["Q"].tolist(), "lqr_R": opts["R"]}
    return StateFeedbackController(A=A_arr, B=B_arr, H=H, h=float(h), name="lqr", design=facts)


def _smc(
    method: str, opts: dict[str, Any], A_arr: np.ndarray, B_arr: np.ndarray, h: float, options: Mapping[str, Any]
) -> SlidingModeController:
    """The classical sliding-mode controller on the surface of the option ``E``."""
    E_choice = opts["E"]
    try:
        if isinstance(E_choice, str) and E_choice == "ackermann":
            E = ackermann_surface(A_arr, B_arr, poles=opts["sliding_poles"])
        elif isinstance(E_choice, str) and E_choice == "paper":
            E = E_PAPER.copy()
        elif isinstance(E_choice, str):
            E = default_E(B_arr)
        else:
            E = E_choice
        smc_params = SlidingModeParams(
            A=A_arr,
            B=B_arr,
            E=E,
            h=float(h),
            reaching_rate=opts["reaching_rate"],
            switching_gain=opts["switching_gain"],
            sign=SignFunction(kind=opts["sign"], b=opts["b"], eps=opts["sign_eps"]),
        )
    except (ControllerConfigError, DesignError) as exc:
        key = "sliding_poles" if isinstance(E_choice, str) and E_choice == "ackermann" else "E"
        raise _fail(method, key, options.get(key, opts[key]), exc) from exc
    return SlidingModeController(smc_params)
