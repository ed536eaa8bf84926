"""fmpy's FMU classes, loading a binary without fmpy's per-load prototype inspection.

fmpy finds each FMI function's C prototype by inspecting its class's annotated
methods (``inspect.signature`` of about 35 methods): 9-10 ms per load, paid twice per
run (the plausibility check's linearisation, then the plant) and in every sweep
sample. The prototypes depend on the class alone, so :func:`fmpy_class` gives a
subclass that asks fmpy once per class and then sets the same prototypes on each
newly loaded library's functions. Each instance still loads (and, freed, unloads)
its library as fmpy does, so a vendor FMU's static state starts afresh each time.
"""

from __future__ import annotations

from typing import Any

__all__ = ["fmpy_class"]

_PROTOTYPES: dict[Any, list[tuple[str, Any, Any, Any]]] = {}
_FAST_CLASSES: dict[Any, Any] = {}


def fmpy_class(cls: Any) -> Any:
    """fmpy's FMU class ``cls`` (``FMU2Slave``, ``FMU3Model``, ...) with its function
    prototypes worked out once per class instead of once per loaded library (see the
    module docstring); otherwise the same class."""
    fast = _FAST_CLASSES.get(cls)
    if fast is not None:
        return fast

    def _loadFunctions(self: Any) -> None:
        prototypes = _PROTOTYPES.get(cls)
        if prototypes is None:
            cls._loadFunctions(self)  # fmpy's own, from the class's annotations
            _PROTOTYPES[cls] = [(n, f.argnames, f.argtypes, f.restype) for n, f in self._functions.items()]
            return
        for name, argnames, argtypes, restype in prototypes:
            function = getattr(self.dll, name)  # a missing function raises, as in fmpy
            function.argnames = argnames
            function.argtypes = argtypes
            function.restype = restype
            self._functions[name] = function

    # fmpy picks the functions' prefix ("fmi2", "fmi3") from the class's name: keep it
    fast = type(cls.__name__, (cls,), {"_loadFunctions": _loadFunctions, "__module__": __name__})
    _FAST_CLASSES[cls] = fast
    return fast
