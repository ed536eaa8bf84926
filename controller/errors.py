"""Errors the controller package raises on bad input (it must not import :mod:`cosim`).

Both are :class:`ValueError` subclasses, so a caller that knows nothing of this
package still catches them; every message names the offending field or key, its
value, and what was expected.
"""


class ControllerConfigError(ValueError):
    """A controller option or parameter has an unknown key or an invalid value."""


class DesignError(ValueError):
    """A gain design problem (LMI, Riccati, sliding surface) has no usable answer."""
