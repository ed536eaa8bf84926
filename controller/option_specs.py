"""The option specifications of :mod:`controller.factory`: each method's keys, defaults,
meanings and parsers (:data:`OPTIONS`), and their checks.

:func:`resolve_options` validates a scenario's flat ``[controller]`` options (minus
``method``) and fills in the defaults; :func:`method_options` and
:func:`describe_options` list each method's keys with their defaults and meaning (for
documentation and messages). An unknown key, a value of the wrong type or out of range
raises :class:`ControllerConfigError` naming the key, the value, what was expected, and
the valid keys of the method.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.errors import ControllerConfigError, ControllerOptionError
from controller.params import PAPER_CENTRES, SIGN_KINDS

#: Method name -> one-line description.
METHODS: dict[str, str] = {
    "proposed": "the paper's RBF estimator + fixed-time integral sliding-mode control (eq. 17-37, Theorem 1)",
    "proposed-adaptive-bound": "the adaptive-bound variant: eps_r estimated on line (eq. 46-48, Corollary 1)",
    "state-feedback": "u = H e alone (H from the paper, the LMI, or given)",
    "lqr": "u = H e with H = -K from the continuous Riccati equation (scipy)",
    "smc": "conventional sliding-mode control: sigma = E e, equivalent control + switching, reaching phase",
    "open-loop": "u(t) from a signal (constant, step, sum of sinusoids, CSV table), ignoring the error",
}


class _Invalid(Exception):
    """Raised by an option parser with the 'expected ...' part of the message."""


@dataclass(frozen=True)
class OptionSpec:
    """One option key: its default, meaning and parser (value -> validated value)."""

    default: Any
    description: str
    parse: Callable[[Any], Any]


def _number(
    *, minimum: float | None = None, strict: bool = False, maximum: float | None = None
) -> Callable[[Any], float]:
    parts = ["a finite number"]
    if minimum is not None:
        parts.append(f"{'>' if strict else '>='} {minimum}")
    if maximum is not None:
        parts.append(f"< {maximum}")
    expected = " ".join(parts)

    def parse(value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise _Invalid(expected)
        if minimum is not None and (value <= minimum if strict else value < minimum):
            raise _Invalid(expected)
        if maximum is not None and value >= maximum:
            raise _Invalid(expected)
        return float(value)

    return parse


def _flag(value: Any) -> bool:
    if not isinstance(value, bool):
        raise _Invalid("true or false")
    return value


def _vector(n: int, *, positive: bool = False, allow_scalar: bool = False) -> Callable[[Any], np.ndarray]:
    expected = (
        f"a list of {n} finite numbers" + (" > 0" if positive else "") + (" (or one number)" if allow_scalar else "")
    )

    def parse(value: Any) -> np.ndarray:
        if allow_scalar and isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value] * n
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise _Invalid(expected)
        if any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in value):
            raise _Invalid(expected)
        array = np.array(value, dtype=float)
        if positive and np.any(array <= 0):
            raise _Invalid(expected)
        return array

    return parse


def _time_constants(value: Any) -> np.ndarray:
    expected = "one time constant >= 0 (s) or a list of 4, for [e_d, e_theta, e_d_dot, e_theta_dot]"
    try:
        array = _vector(4, allow_scalar=True)(value)
    except _Invalid:
        raise _Invalid(expected) from None
    if np.any(array < 0):
        raise _Invalid(expected)
    return array


def _choice_or_vector(choices: tuple[str, ...], n: int) -> Callable[[Any], Any]:
    vector = _vector(n)
    expected = " | ".join(repr(c) for c in choices) + f" | a list of {n} finite numbers"

    def parse(value: Any) -> Any:
        if isinstance(value, str):
            if value not in choices:
                raise _Invalid(expected)
            return value
        try:
            return vector(value)
        except _Invalid:
            raise _Invalid(expected) from None

    return parse


def _choice(choices: tuple[str, ...]) -> Callable[[Any], str]:
    def parse(value: Any) -> str:
        if not isinstance(value, str) or value not in choices:
            raise _Invalid("one of " + ", ".join(repr(c) for c in choices))
        return value

    return parse


def _centres(value: Any) -> Any:
    expected = "'paper' or a list of 4 lists of 4 finite numbers"
    if isinstance(value, str):
        if value != "paper":
            raise _Invalid(expected)
        return PAPER_CENTRES.copy()
    if not isinstance(value, (list, tuple)) or len(value) != 4:
        raise _Invalid(expected)
    try:
        return np.array([_vector(4)(row) for row in value])
    except _Invalid:
        raise _Invalid(expected) from None


def _matrix_or_diagonal(value: Any) -> np.ndarray:
    expected = "a list of 4 numbers >= 0 (the diagonal) or a 4x4 list of lists"
    if isinstance(value, (list, tuple)) and len(value) == 4 and all(isinstance(row, (list, tuple)) for row in value):
        try:
            return np.array([_vector(4)(row) for row in value])
        except _Invalid:
            raise _Invalid(expected) from None
    try:
        diagonal = _vector(4)(value)
    except _Invalid:
        raise _Invalid(expected) from None
    if np.any(diagonal < 0):
        raise _Invalid(expected)
    return np.diag(diagonal)


_LMI_OPTIONS: dict[str, OptionSpec] = {
    "alpha_d": OptionSpec(
        1.0, "LMI decay rate (1/s): every pole of A + B H has Re < -alpha_d (used when H = 'lmi')", _number(minimum=0.0)
    ),
    "lmi_q_min": OptionSpec(1.0, "LMI normalisation Q >= lmi_q_min I", _number(minimum=0.0, strict=True)),
    "lmi_margin": OptionSpec(1e-6, "strictness of the LMI (... <= -lmi_margin I)", _number(minimum=0.0)),
    "lmi_h_max": OptionSpec(
        None, "bound on ||K|| (so ||H|| <= lmi_h_max / lmi_q_min); omit for none", _number(minimum=0.0, strict=True)
    ),
    "lmi_weight_q": OptionSpec(
        1e-3, "weight of ||Q||_F^2 in the LMI objective ||K||^2 + w ||Q||_F^2", _number(minimum=0.0, strict=True)
    ),
}


def _initial_errors(value: Any) -> list[list[float]]:
    expected = "a list of one or more lists of 4 finite numbers [e_d, e_theta, e_d_dot, e_theta_dot]"
    if not isinstance(value, (list, tuple)) or not value:
        raise _Invalid(expected)
    try:
        return [_vector(4)(row).tolist() for row in value]
    except _Invalid:
        raise _Invalid(expected) from None


_H_OPTION = OptionSpec(
    "paper",
    "nominal gain of u_n = H e: 'paper' (H_PAPER), 'lmi' (eq. 44-45), 'lmi-saturation' (|H e| <= u_max on an "
    "invariant ellipsoid holding initial_errors; Boyd et al. 1994, 7.2.3), 'lqr' (Riccati, lqr_Q, lqr_R) or 4 numbers",
    _choice_or_vector(("paper", "lmi", "lmi-saturation", "lqr"), 4),
)

#: Options of the nominal designs 'lmi-saturation' and 'lqr' (alpha_d is the LMI's decay rate for both LMIs).
_NOMINAL_OPTIONS: dict[str, OptionSpec] = {
    "u_max": OptionSpec(
        None,
        "actuator limit (N): the bound of H = 'lmi-saturation'; for the proposed methods also "
        "the output saturation, with the sliding surface's integral protected against windup; omit for none",
        _number(minimum=0.0, strict=True),
    ),
    "initial_errors": OptionSpec(
        None,
        "initial errors the 'lmi-saturation' ellipsoid must hold: a list of 4-vectors "
        "(required for H = 'lmi-saturation')",
        _initial_errors,
    ),
    "lqr_Q": OptionSpec(
        [1.0, 1.0, 1.0, 1.0], "state weight of H = 'lqr': diagonal (4 numbers) or 4x4", _matrix_or_diagonal
    ),
    "lqr_R": OptionSpec(1e-3, "input weight of H = 'lqr' (1/N^2)", _number(minimum=0.0, strict=True)),
}

_SIGN_OPTIONS: dict[str, OptionSpec] = {
    "sign": OptionSpec(
        "smooth",
        "sign approximation (Remark 5): 'smooth' tanh(b y/2), 'sign', 'sat' sat(y/sign_eps), 'tanh' tanh(y/sign_eps)",
        _choice(SIGN_KINDS),
    ),
    "b": OptionSpec(10.0, "slope of the 'smooth' sign", _number(minimum=0.0, strict=True)),
    "sign_eps": OptionSpec(0.2, "width of the 'sat' and 'tanh' signs", _number(minimum=0.0, strict=True)),
}

_COMMON_PROPOSED: dict[str, OptionSpec] = {
    "H": _H_OPTION,
    **_LMI_OPTIONS,
    **_NOMINAL_OPTIONS,
    "E": OptionSpec(
        "paper",
        "sliding-surface row: 'paper' (E_PAPER), 'default' (B^T/(B^T B)) or 4 numbers; E B must be > 0",
        _choice_or_vector(("paper", "default"), 4),
    ),
    "a1": OptionSpec(0.25, "linear robust gain of eq. (37)", _number(minimum=0.0)),
    "a3": OptionSpec(6.0, "gain of the Phi s |s| term (V^(3/2) term)", _number(minimum=0.0)),
    "a4": OptionSpec(5.0, "gain of the sign term (V^(1/2) term)", _number(minimum=0.0)),
    "eps": OptionSpec(1e-4, "regularisation of the unit-vector term's denominator", _number(minimum=0.0, strict=True)),
    "tau": OptionSpec(0.002, "filter time constant (s)", _number(minimum=0.0, strict=True)),
    "rho": OptionSpec(1.2, "memory forgetting rate (1/s)", _number(minimum=0.0, strict=True)),
    "Lambda": OptionSpec(
        0.6, "adaptation gain (diagonal): one number or 4", _vector(4, positive=True, allow_scalar=True)
    ),
    "sigma": OptionSpec(0.15, "RBF widths sigma_i: one number or 4", _vector(4, positive=True, allow_scalar=True)),
    "centres": OptionSpec("paper", "RBF centres: 'paper' or 4 lists of 4 numbers", _centres),
    **_SIGN_OPTIONS,
    "estimator": OptionSpec(True, "false: no estimator (u_d = 0, the ablation 'without u_d')", _flag),
    "error_filter": OptionSpec(
        0.0,
        "time constants (s) of first-order low-pass filters on the error the law sees, one number or 4 for "
        "[e_d, e_theta, e_d_dot, e_theta_dot]; 0: none (e.g. [0, 0, 0.01, 0.01] against velocity noise)",
        _time_constants,
    ),
    "fixed_time_terms": OptionSpec(
        True, "false: drop the a3 and a4 terms of u_s (ablation 'without the fixed-time terms')", _flag
    ),
    "theta_L": OptionSpec(
        0.5, "Lemma 2's theta_L in (0, 1) for the reported T_max", _number(minimum=0.0, strict=True, maximum=1.0)
    ),
}

#: Method name -> option key -> spec. Keys absent from a scenario take the default.
OPTIONS: dict[str, dict[str, OptionSpec]] = {
    "proposed": {
        **_COMMON_PROPOSED,
        "a2": OptionSpec(1.7, "gain of the unit-vector term; must exceed the lumped bound eps_r", _number(minimum=0.0)),
        "mu": OptionSpec(6.0, "gain of the Gamma and ||Gamma|| Gamma terms of eq. (31)", _number(minimum=0.0)),
        "mu0": OptionSpec(0.2, "gain of the sg(Gamma) term of eq. (31)", _number(minimum=0.0)),
        "estimator_fixed_time_terms": OptionSpec(
            True, "false: drop mu ||Gamma|| Gamma and mu0 sg(Gamma) from eq. (31)", _flag
        ),
    },
    "proposed-adaptive-bound": {
        **_COMMON_PROPOSED,
        "zeta": OptionSpec(1.5, "zeta > 1 of eq. (46)-(48)", _number(minimum=1.0, strict=True)),
        "eta": OptionSpec(1.0, "adaptation rate of eps_r_hat (eq. 47)", _number(minimum=0.0, strict=True)),
        "eps_r_hat0": OptionSpec(0.0, "initial eps_r_hat", _number(minimum=0.0)),
    },
    "state-feedback": {"H": _H_OPTION, **_LMI_OPTIONS, **_NOMINAL_OPTIONS},
    "lqr": {
        "Q": OptionSpec(
            [1.0, 1.0, 1.0, 1.0], "state weight: its diagonal (4 numbers) or a 4x4 matrix", _matrix_or_diagonal
        ),
        "R": OptionSpec(1e-3, "input weight (1/N^2)", _number(minimum=0.0, strict=True)),
    },
    "smc": {
        "E": OptionSpec(
            "ackermann",
            "surface row: 'ackermann' (from sliding_poles), 'paper', 'default' or 4 numbers",
            _choice_or_vector(("ackermann", "paper", "default"), 4),
        ),
        "sliding_poles": OptionSpec(
            [-1.0, -2.0, -3.0], "poles of the sliding motion for E = 'ackermann' (3 real numbers < 0)", _vector(3)
        ),
        "reaching_rate": OptionSpec(
            2.0, "k_r of the reaching law sigma' = -k_r sigma - k_s sg(sigma) (1/s)", _number(minimum=0.0)
        ),
        "switching_gain": OptionSpec(
            2.0, "k_s of the reaching law; must exceed the matched disturbance", _number(minimum=0.0, strict=True)
        ),
        **_SIGN_OPTIONS,
    },
}


def _open_loop_input(value: Any) -> Any:
    from controller.open_loop import parse_input

    return parse_input(value)  # its ControllerConfigError names the key, the value and what was expected


OPTIONS["open-loop"] = {
    "u": OptionSpec(
        0.0,
        "input u(t) (N): a number, {step_time, before, after}, {terms = [...], offset} or "
        "{csv = 'u.csv', interpolation = 'zoh' | 'linear'} (controller/open_loop.py)",
        _open_loop_input,
    ),
}


def method_options(method: str) -> dict[str, dict[str, Any]]:
    """Return ``{key: {"default": ..., "description": ...}}`` for ``method``'s options."""
    specs = _specs(method)
    return {key: {"default": spec.default, "description": spec.description} for key, spec in specs.items()}


def _markdown_cell(text: str) -> str:
    """``text`` for a Markdown table cell: ``||x||`` becomes the norm ``‖x‖``, a lone ``|``
    (an absolute value) is escaped as ``\\|`` so it does not end the cell."""
    return text.replace("||", "‖").replace("|", "\\|")


def describe_options(method: str | None = None) -> str:
    """Return a Markdown table of the option keys (one method, or all), with defaults and meaning."""
    methods = list(METHODS) if method is None else [method]
    lines: list[str] = []
    for name in methods:
        lines += [
            f"### `{name}`: {METHODS[name] if name in METHODS else ''}",
            "",
            "| key | default | meaning |",
            "|---|---|---|",
        ]
        for key, spec in _specs(name).items():
            default = "(none)" if spec.default is None else repr(spec.default)
            lines.append(f"| `{key}` | `{default}` | {_markdown_cell(spec.description)} |")
        lines.append("")
    return "\n".join(lines)


def _specs(method: str) -> dict[str, OptionSpec]:
    if method not in OPTIONS:
        raise ControllerConfigError(f"unknown controller method {method!r}; expected one of: {', '.join(METHODS)}")
    return OPTIONS[method]


def resolve_options(method: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """Return every option of ``method`` validated, defaults filled in.

    Raises
    ------
    ControllerConfigError
        Unknown method or key, or a value that is not what the key expects.
    """
    specs = _specs(method)
    if not isinstance(options, Mapping):
        raise ControllerConfigError(f"controller options must be a table (mapping), got {type(options).__name__}")
    valid = ", ".join(specs)
    for key in options:
        if key not in specs:
            raise ControllerOptionError(
                f"unknown controller option {key!r} (= {options[key]!r}) for method {method!r}; valid keys: {valid}",
                method=method,
                key=key,
                value=options[key],
                expected=None,
                valid_keys=tuple(specs),
            )
    resolved: dict[str, Any] = {}
    for key, spec in specs.items():
        if key not in options:
            resolved[key] = spec.parse(spec.default) if spec.default is not None else None
            continue
        value = options[key]
        try:
            resolved[key] = spec.parse(value)
        except _Invalid as exc:
            raise ControllerOptionError(
                f"controller option {key} = {value!r} for method {method!r}: expected {exc}; valid keys: {valid}",
                method=method,
                key=key,
                value=value,
                expected=str(exc),
                valid_keys=tuple(specs),
            ) from None
    return resolved
