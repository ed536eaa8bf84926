"""The paper's controller, knowing nothing of FMI: design functions and stateful controllers.

Entry points:

* :func:`make_controller` (method name + a scenario's flat options -> a
  :class:`Controller`), :data:`METHODS`, :func:`method_options`;
* :mod:`controller.design`: linear model and the paper's gains; :mod:`controller.design_lmi`
  (LMI H), :mod:`controller.design_classical` (LQR, Ackermann surface, sliding poles),
  :mod:`controller.design_fixed_time` (T_max);
* :mod:`controller.saturation_design`: the input-constrained LMI (abs(H e) <= u_max);
* :class:`ProposedController` (eq. 17-37, 46-48) and the baselines in
  :mod:`controller.baselines`;
* :class:`ControllerConfigError` (bad options) and :class:`DesignError` (no usable gain).
"""

from controller.base import Controller
from controller.baselines import SlidingModeController, SlidingModeParams, StateFeedbackController
from controller.design import (
    E_PAPER,
    H_PAPER,
    PAPER_PARAMETERS,
    PLANT_PARAMETERS,
    default_E,
    linear_model,
    nominal_mass_matrix,
)
from controller.design_classical import lqr_gain
from controller.design_fixed_time import fixed_time_bound
from controller.design_lmi import lmi_design, lmi_gain
from controller.errors import ControllerConfigError, ControllerOptionError, DesignError
from controller.factory import METHODS, OPTIONS, describe_options, make_controller, method_options, resolve_options
from controller.params import EstimatorParams, ProposedParams, RBFNetwork, SignFunction
from controller.proposed import ProposedController
from controller.saturation_design import SaturationLmiDesign, lmi_saturation_design, max_decay_rate_under_saturation

__all__ = [
    "E_PAPER",
    "H_PAPER",
    "METHODS",
    "OPTIONS",
    "PAPER_PARAMETERS",
    "PLANT_PARAMETERS",
    "Controller",
    "ControllerConfigError",
    "ControllerOptionError",
    "DesignError",
    "EstimatorParams",
    "ProposedController",
    "ProposedParams",
    "RBFNetwork",
    "SaturationLmiDesign",
    "SignFunction",
    "SlidingModeController",
    "SlidingModeParams",
    "StateFeedbackController",
    "default_E",
    "describe_options",
    "fixed_time_bound",
    "linear_model",
    "lmi_design",
    "lmi_gain",
    "lmi_saturation_design",
    "lqr_gain",
    "make_controller",
    "max_decay_rate_under_saturation",
    "method_options",
    "nominal_mass_matrix",
    "resolve_options",
]
