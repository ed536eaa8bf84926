"""Command-line overrides of a scenario's raw tables: ``--set key.path=value`` and ``--unset key.path``.

``--set key.path=value``
    A dotted key path and a TOML value; a bare word that is not valid TOML is taken
    as a string (``--set controller.method=lqr``). Missing tables on the path are
    created. A TOML inline table as the value *replaces* the whole table:
    ``--set 'controller={method = "lqr", R = 0.01}'`` drops every other
    ``[controller]`` key, which is how to switch a method whose options differ.
    Array elements cannot be addressed one by one: set the whole array, e.g.
    ``--set 'reference.terms=[{amplitude = 0.3, angular_frequency = 1.0}]'``.
``--unset key.path``
    Removes a key or a whole table (it then takes its default), e.g.
    ``--unset controller.H --set controller.method=lqr``. The key must exist.

Every ``--unset`` is applied before every ``--set`` (so ``--unset controller --set
controller.method=lqr`` replaces the table too), then the result is validated like a
file (messages mark the values set here with ``(from --set)``). Relative paths set
this way are taken relative to the scenario file, like those in it.
"""

from __future__ import annotations

import copy
import difflib
import math
import numbers
import tomllib
from collections.abc import Iterable, Mapping
from typing import Any

from cosim.errors import ScenarioError


def format_value(value: Any) -> str:
    """A value as it would appear in TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(value, float):
        return {math.inf: "inf", -math.inf: "-inf"}.get(value, "nan" if math.isnan(value) else repr(value))
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{_key(k)} = {format_value(v)}" for k, v in value.items()) + "}"
    return repr(value)


def _plain(value: Any, where: str) -> Any:
    """``value`` as the Python types TOML has (bool, int, float, str, list, dict), numpy's
    scalars and arrays included; a ScenarioError naming ``where`` for anything else."""
    if isinstance(value, (bool, str)):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    tolist = getattr(value, "tolist", None)  # a numpy array or scalar (np.bool_ included)
    if callable(tolist) and not isinstance(value, (list, tuple)):
        return _plain(tolist(), where)
    if isinstance(value, (list, tuple)):
        return [_plain(item, where) for item in value]
    if isinstance(value, Mapping) and all(isinstance(k, str) for k in value):
        return {k: _plain(v, where) for k, v in value.items()}
    raise ScenarioError(
        f"{where} = {value!r}: a value of type {type(value).__name__} has no TOML form; "
        "expected a bool, int, float, str, or a list or dict of them"
    )


def override_texts(overrides: Mapping[str, Any] | Iterable[str], *, source: str | None = None) -> tuple[str, ...]:
    """``--set`` texts (``key.path=TOML value``) of overrides given as texts already, or
    as a mapping of dotted key paths to Python values (``{"simulation.stop": 10.0}``).

    A value is written as TOML (:func:`format_value`) and read back by
    :func:`parse_override`, so a mapping and the texts it gives set exactly the same
    values, and the texts are what metadata.json records (a run's provenance stays one
    form). A plain string value stays a string: ``{"controller.method": "lqr"}``.

    Raises
    ------
    cosim.errors.ScenarioError
        A key that is not a dotted path of non-empty parts, a ``None`` value (use
        ``unset``), or a value of a type TOML has no form for.
    """
    if isinstance(overrides, str):
        raise ScenarioError(
            f"overrides = {overrides!r}: expected a mapping {{key.path: value}} or a list of key.path=value texts"
        )
    if not isinstance(overrides, Mapping):
        return tuple(overrides)
    prefix = f"{source}: " if source else ""
    texts = []
    for key, value in overrides.items():
        if not isinstance(key, str):
            raise ScenarioError(f"{prefix}overrides key {key!r}: expected a dotted key path, e.g. 'simulation.stop'")
        path = _key_path(key, f"{prefix}overrides key")
        if "=" in key:
            raise ScenarioError(
                f"{prefix}overrides key {key!r}: a key path has no '='; expected e.g. 'simulation.stop'"
            )
        where = f"{prefix}overrides[{key!r}]"
        if value is None:
            raise ScenarioError(f"{where} = None: TOML has no null; to remove a key, pass unset=[{key!r}]")
        texts.append(".".join(path) + "=" + format_value(_plain(value, where)))
    return tuple(texts)


def _key(name: str) -> str:
    """A TOML key: bare when it can be, else quoted."""
    bare = name and all(c.isalnum() or c in "-_" for c in name) and name.isascii()
    return name if bare else format_value(name)


def _key_path(text: str, option: str) -> tuple[str, ...]:
    path = tuple(part.strip() for part in text.strip().split("."))
    if not path or any(not part for part in path):
        raise ScenarioError(f"{option} {text!r}: the key path has an empty part; expected e.g. simulation.stop")
    return path


def parse_override(text: str) -> tuple[tuple[str, ...], Any]:
    """Parse ``key.path=value`` (TOML value; a bare word that is not TOML is a string)."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected key.path=value, e.g. simulation.stop=10")
    key, _, raw = text.partition("=")
    if not key.strip() or any(not part.strip() for part in key.split(".")):
        raise ScenarioError(f"--set {text!r}: the key path {key!r} has an empty part; expected e.g. simulation.stop")
    path = _key_path(key, "--set")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"value = {raw}")["value"]
    except tomllib.TOMLDecodeError:
        if not raw:
            raise ScenarioError(f"--set {text!r}: no value after '='") from None
        value = raw
    return path, value


def apply_overrides(
    data: Mapping[str, Any],
    overrides: Iterable[str] = (),
    *,
    unset: Iterable[str] = (),
    source: str | None = None,
) -> tuple[dict, list[tuple[str, ...]]]:
    """Return a copy of ``data`` with the ``--unset`` paths removed, then the ``--set`` overrides applied.

    Returns
    -------
    (dict, list of key paths)
        The new tables, and the paths that ``--set`` gave a value (for ``(from --set)``).

    Raises
    ------
    cosim.errors.ScenarioError
        A malformed override, a path through a value that is not a table, an
        ``--unset`` of a key that is not there (with the closest matches).
    """
    prefix = f"{source}: " if source else ""
    tables: dict[str, Any] = copy.deepcopy(dict(data))
    for text in unset:
        path = _key_path(text, "--unset")
        node: Any = tables
        for i, part in enumerate(path):
            if not isinstance(node, dict) or part not in node:
                where = ".".join(path[:i]) or "the top level"
                keys = list(node) if isinstance(node, dict) else []
                close = difflib.get_close_matches(part, keys, n=3, cutoff=0.6)
                hint = (
                    f"; closest matches: {', '.join(close)}"
                    if close
                    else (f"; its keys: {', '.join(keys)}" if keys else "")
                )
                raise ScenarioError(f"{prefix}--unset {text!r}: {where} has no key {part!r}{hint}")
            if i == len(path) - 1:
                del node[part]
            else:
                node = node[part]
    paths = []
    for text in overrides:
        path, value = parse_override(text)
        node = tables
        for i, part in enumerate(path[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            elif not isinstance(child, dict):
                raise ScenarioError(
                    f"{prefix}--set {text!r}: {'.'.join(path[: i + 1])} is {format_value(child)}, not a table"
                )
            node = child
        node[path[-1]] = value
        paths.append(path)
    return tables, paths
