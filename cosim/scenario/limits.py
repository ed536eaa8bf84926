"""What a scenario may ask for: its size, its nesting, its arrays, its sinusoids, checked on load.

A scenario is bad input when it asks for more than a run can give: it is refused on load
(:class:`~cosim.errors.ScenarioError`, exit code 2, nothing run) with the key that asks
for it, never left to fail midway (a MemoryError after minutes, a RecursionError's
traceback). The limits:

- :data:`MAX_SCENARIO_BYTES`: the size of a scenario file;
- :data:`MAX_NESTING`: levels of tables and arrays inside one another (the deepest a
  shipped scenario goes is 5: ``[plant.mapping.inputs.u] variable``);
- :data:`MAX_ARRAY_LENGTH`: items of any one array;
- :data:`MAX_SINUSOID_TERMS`: terms of a sum of sinusoids (``[reference] terms``,
  ``[actuator_fault] sinusoids``, the open-loop input's ``terms``): the reference model
  integrates its terms as a linear system of 2 states each (one matrix exponential of
  that size, and 2 columns per term at every row: 100 terms take ~1.5 s at 60 001 rows);
- the memory of the run, its blocks included (:func:`cosim.loop.sizing.check_run_fits`
  with the reference model's and the sinusoid sums' per-row arrays).

:func:`check_structure` walks the raw tables (a file's, or after ``--set``) without
recursion; :func:`deepest_line` finds, in a text the TOML parser could not nest as deep,
the line that goes past the limit.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from cosim.errors import ScenarioError

#: Bytes of a scenario file (a shipped one is under 4 KiB).
MAX_SCENARIO_BYTES = 1 << 20
#: Levels of tables and arrays inside one another.
MAX_NESTING = 32
#: Items of one array (a sweep's list of values included).
MAX_ARRAY_LENGTH = 10_000
#: Terms of one sum of sinusoids.
MAX_SINUSOID_TERMS = 100


def _key_text(path: list[str | int]) -> str:
    """A raw key path for a message: ``reference.terms[3].amplitude``, the middle of a long one elided."""
    parts = [f"[{p}]" if isinstance(p, int) else (("." if i else "") + str(p)) for i, p in enumerate(path)]
    if len(parts) > 12:
        parts = [*parts[:6], f"... ({len(parts) - 10} levels) ...", *parts[-4:]]
    return "".join(parts) or "(top level)"


def check_structure(data: Mapping[str, Any], *, source: str | None, overridden: Iterable[tuple[str, ...]] = ()) -> None:
    """Refuse tables nested deeper than :data:`MAX_NESTING` or an array longer than :data:`MAX_ARRAY_LENGTH`.

    Iterative (an explicit stack), so any depth is walked without a RecursionError.

    Raises
    ------
    cosim.errors.ScenarioError
        Naming the source, the key path (its middle elided when long), the size and the limit.
    """
    prefix = f"{source}: " if source else ""
    set_paths = [tuple(p) for p in overridden if p]

    def key(path: list[str | int]) -> str:
        keys = tuple(p for p in path if isinstance(p, str))
        from_set = any(keys[: len(o)] == o for o in set_paths)
        return _key_text(path) + (" (from --set)" if from_set else "")

    stack: list[tuple[Any, list[str | int]]] = [(data, [])]
    while stack:
        node, path = stack.pop()
        if isinstance(node, Mapping):
            children: list[tuple[str | int, Any]] = list(node.items())
        elif isinstance(node, (list, tuple)):
            if len(node) > MAX_ARRAY_LENGTH:
                raise ScenarioError(
                    f"{prefix}{key(path)}: an array of {len(node):,} items; "
                    f"a scenario's arrays hold at most {MAX_ARRAY_LENGTH:,}"
                )
            children = list(enumerate(node))
        else:
            continue
        if len(path) >= MAX_NESTING and children:
            raise ScenarioError(
                f"{prefix}{key(path)}: tables and arrays nested more than {MAX_NESTING} levels deep; "
                f"a scenario nests at most {MAX_NESTING}"
            )
        stack.extend((child, [*path, key]) for key, child in children)


def largest_line(text: str) -> tuple[int, str, int]:
    """``(line number, key, characters)`` of the longest line of a TOML text, the key as
    ``[table].key`` (the nearest header above it and the key the line sets, or the nearest
    key above when the line continues a value): where an oversized file spends its bytes."""
    lines = text.splitlines()
    index = max(range(len(lines)), key=lambda i: len(lines[i])) if lines else 0
    table, key = "", ""
    for line in lines[: index + 1]:
        body = line.strip()
        if body.startswith("[") and "=" not in body.split("]", 1)[0]:
            table, key = body.strip("[] "), ""
        elif "=" in body and not body.startswith("#"):
            key = body.split("=", 1)[0].strip()
    where = (f"[{table}]." if table else "") + key if key else (f"[{table}]" if table else "")
    return index + 1, where, len(lines[index]) if lines else 0


def deepest_line(text: str, limit: int = MAX_NESTING) -> tuple[int, str] | None:
    """``(line number, key)`` of the first line of a TOML text whose arrays or inline tables
    nest deeper than ``limit``, or None. A scan of brackets outside strings and comments
    (table headers skipped), for the message when the TOML parser itself gave up."""
    depth, line_number, key = 0, 1, ""
    i, n = 0, len(text)
    line_start = True
    while i < n:
        c = text[i]
        if c == "\n":
            line_number += 1
            line_start = True
            i += 1
            continue
        if line_start and depth == 0:
            end = text.find("\n", i)
            stripped = text[i : n if end < 0 else end]
            body = stripped.lstrip()
            if body.startswith("["):  # a [table] or [[array]] header
                i += len(stripped)
                continue
            key = body.split("=", 1)[0].strip() if "=" in body else key
        line_start = False
        if c == "#":
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        if c in "\"'":
            quote = text[i : i + 3] if text[i : i + 3] in ('"""', "'''") else c
            j = i + len(quote)
            while j < n and not text.startswith(quote, j):
                if quote[0] == '"' and text[j] == "\\":
                    j += 1
                if text[j] == "\n":
                    line_number += 1
                j += 1
            i = j + len(quote)
            continue
        if c in "[{":
            depth += 1
            if depth > limit:
                return line_number, key
        elif c in "]}":
            depth = max(0, depth - 1)
        i += 1
    return None
