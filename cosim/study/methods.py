"""The methods of the comparison study: the registry and the scenario each one runs.

:data:`COMPARISON_METHODS` lists every method in table order; :func:`select_methods`
picks some by id (``cosim compare --methods``); :func:`method_scenario` gives the
scenario with a method's ``[controller]`` table in place of the file's (a
:func:`dataclasses.replace` of the frozen :class:`cosim.scenario.Scenario`).

Choices where the spec is silent
--------------------------------
* A method's controller table *replaces* the scenario's ``[controller]`` table (the
  scenario's own controller choice is what ``cosim run`` uses; the study fixes the
  method), so ``--set controller.*`` is refused: change :data:`COMPARISON_METHODS`.
* The ablations and the adaptive-bound variant use the LMI-designed H (the project's
  recommended setting), so each differs from ``proposed-lmi-H`` in exactly one
  respect; the estimator and fixed-time-term ablations are repeated with H_paper,
  whose weak nominal loop leaves more work to those terms. State feedback is run with
  both H's, so that what the sliding-mode and estimator terms add to the same nominal
  gain can be read off directly.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from cosim.errors import ScenarioError
from cosim.scenario import ControllerSettings, FrozenMap, Scenario


@dataclass(frozen=True)
class ComparisonMethod:
    """One method of the study: a controller method of :mod:`controller` and its options.

    Attributes
    ----------
    id : str
        Name of the method in the study (run folder, table rows), e.g. ``"proposed-lmi-H"``.
    controller_method : str
        The method passed to :func:`controller.make_controller` (one of ``controller.METHODS``).
    options : Mapping[str, Any]
        The controller options (the ``[controller]`` table minus ``method``).
    description : str
        What the method is, for the tables.
    group : str
        ``"proposed"``, ``"baseline"`` or ``"ablation"``.
    """

    id: str
    controller_method: str
    options: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    group: str = "baseline"

    def __post_init__(self) -> None:
        if not self.id or any(c in self.id for c in "/\\ "):
            raise ValueError(
                f"ComparisonMethod.id = {self.id!r}: expected a non-empty name without '/', '\\' or spaces"
            )
        if self.group not in ("proposed", "baseline", "ablation"):
            raise ValueError(f"ComparisonMethod.group = {self.group!r}: expected 'proposed', 'baseline' or 'ablation'")
        object.__setattr__(self, "options", MappingProxyType(dict(self.options)))

    def controller_table(self) -> dict[str, Any]:
        """The ``[controller]`` table of a scenario running this method."""
        return {"method": self.controller_method, **copy.deepcopy(dict(self.options))}


#: Every method of the study, in table order.
COMPARISON_METHODS: tuple[ComparisonMethod, ...] = (
    ComparisonMethod(
        "proposed-paper-H",
        "proposed",
        {"H": "paper"},
        "proposed controller (eq. 17-37) with the paper's H_paper (reproduction)",
        "proposed",
    ),
    ComparisonMethod(
        "proposed-lmi-H",
        "proposed",
        {"H": "lmi"},
        "proposed controller with H from the LMI (eq. 44-45), smooth sign",
        "proposed",
    ),
    ComparisonMethod(
        "proposed-adaptive-bound",
        "proposed-adaptive-bound",
        {"H": "lmi"},
        "Corollary 1: eps_r estimated on line (eq. 46-48), LMI H",
        "proposed",
    ),
    ComparisonMethod(
        "proposed-lqr-H-30N",
        "proposed",
        {"H": "lqr", "lqr_Q": [10.0, 1.0, 1.0, 1.0], "u_max": 30.0},
        "proposed with the LQR H (Q = diag(10, 1, 1, 1), R = 1e-3), output saturated at 30 N with "
        "anti-windup (the hardware scenarios' actuator)",
        "proposed",
    ),
    ComparisonMethod(
        "state-feedback-paper-H",
        "state-feedback",
        {"H": "paper"},
        "u = H e alone with H_paper",
        "baseline",
    ),
    ComparisonMethod(
        "state-feedback-lmi-H",
        "state-feedback",
        {"H": "lmi"},
        "u = H e alone with the LMI H",
        "baseline",
    ),
    ComparisonMethod(
        "lqr",
        "lqr",
        {},
        "u = -K e, K from the Riccati equation (Q = I, R = 1e-3)",
        "baseline",
    ),
    ComparisonMethod(
        "smc",
        "smc",
        {},
        "conventional SMC: sigma = E e (Ackermann, poles -1, -2, -3), equivalent control + reaching law, no estimator",
        "baseline",
    ),
    ComparisonMethod(
        "ablation-no-estimator",
        "proposed",
        {"H": "lmi", "estimator": False},
        "proposed (LMI H) without u_d: no RBF estimator",
        "ablation",
    ),
    ComparisonMethod(
        "ablation-no-fixed-time-terms",
        "proposed",
        {"H": "lmi", "fixed_time_terms": False},
        "proposed (LMI H) without the a3/a4 fixed-time terms",
        "ablation",
    ),
    ComparisonMethod(
        "ablation-sign",
        "proposed",
        {"H": "lmi", "sign": "sign"},
        "proposed (LMI H) with the discontinuous sign instead of the smooth sign",
        "ablation",
    ),
    ComparisonMethod(
        "ablation-no-estimator-paper-H",
        "proposed",
        {"H": "paper", "estimator": False},
        "proposed (H_paper) without u_d: no RBF estimator",
        "ablation",
    ),
    ComparisonMethod(
        "ablation-no-fixed-time-terms-paper-H",
        "proposed",
        {"H": "paper", "fixed_time_terms": False},
        "proposed (H_paper) without the a3/a4 fixed-time terms",
        "ablation",
    ),
)

METHOD_IDS: tuple[str, ...] = tuple(m.id for m in COMPARISON_METHODS)


def select_methods(ids: Iterable[str] | None) -> tuple[ComparisonMethod, ...]:
    """The methods named by ``ids`` (in the order given), all of them for ``None``.

    Raises
    ------
    cosim.errors.ScenarioError
        An unknown or repeated id, naming the valid ones.
    """
    if ids is None:
        return COMPARISON_METHODS
    by_id = {m.id: m for m in COMPARISON_METHODS}
    chosen: list[ComparisonMethod] = []
    for name in ids:
        if name not in by_id:
            hint = " (a scenario file? put --methods after the scenario files)" if name.endswith(".toml") else ""
            raise ScenarioError(f"--methods {name!r}: unknown method{hint}; expected some of: {', '.join(METHOD_IDS)}")
        if by_id[name] in chosen:
            raise ScenarioError(f"--methods {name!r}: given twice")
        chosen.append(by_id[name])
    if not chosen:
        raise ScenarioError(f"--methods: no method given; expected some of: {', '.join(METHOD_IDS)}")
    return tuple(chosen)


def method_scenario(scenario: Scenario, method: ComparisonMethod) -> Scenario:
    """The scenario with ``method``'s ``[controller]`` table."""
    controller = ControllerSettings(
        method=method.controller_method, options=FrozenMap(copy.deepcopy(dict(method.options)))
    )
    return dataclasses.replace(scenario, controller=controller)
