"""Package names imported from their modules on first use (PEP 562).

Every ``cosim`` command builds the whole parser, which reads a few constants from
:mod:`cosim.report` and :mod:`cosim.sweep`; their ``__init__`` modules re-export the
public names of heavy modules, so those are bound lazily:
``__getattr__ = lazy_exports(__name__, {"name": "module", ...})``.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, homes: Mapping[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package``: ``name`` comes from ``package.homes[name]``
    when first asked for, and is then kept in the package's namespace."""

    def __getattr__(name: str) -> Any:
        home = homes.get(name)
        if home is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{home}"), name)
        setattr(sys.modules[package], name, value)
        return value

    return __getattr__
