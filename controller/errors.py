"""Errors the controller package raises on bad input (it must not import :mod:`cosim`).

Both are :class:`ValueError` subclasses, so a caller that knows nothing of this
package still catches them; every message names the offending field or key, its
value, and what was expected.
"""


class ControllerConfigError(ValueError):
    """A controller option or parameter has an unknown key or an invalid value."""


class DesignError(ValueError):
    """A gain design problem (LMI, Riccati, sliding surface) has no usable answer."""


class ControllerOptionError(ControllerConfigError):
    """One option of a method is unknown or has an invalid value.

    Attributes
    ----------
    method : str
    key : str
        The option key.
    value : object
        The value given.
    expected : str or None
        What the key expects (e.g. ``"a finite number > 0"``); None for an unknown key.
    valid_keys : tuple of str
        The method's option keys.
    """

    def __init__(
        self, message: str, *, method: str, key: str, value: object, expected: str | None, valid_keys: tuple[str, ...]
    ) -> None:
        super().__init__(message)
        self.method = method
        self.key = key
        self.value = value
        self.expected = expected
        self.valid_keys = valid_keys
