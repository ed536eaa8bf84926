"""What a sweep varies: ``--param KEY=DIST``, the ``[sweep]`` table, and the distributions.

Distributions (``DIST``)
------------------------
``uniform(a, b)``
    Continuous, ``a < b``: ``a + (b - a) u``.
``normal(mean, sd)``
    Continuous, ``sd > 0``: ``mean + sd Phi^-1(u)``.
``choice(v1, v2, ...)`` or ``[v1, v2, ...]``
    One of the values (TOML values: integers stay integers, so integer FMU parameters
    accept them), each with probability 1/k: ``v[floor(k u)]``. For ``--design grid``
    every parameter must be one of these, and the design is the product of the lists.
``seed()``
    An integer random-stream seed in ``[0, 2**32)`` drawn from the sample's own
    ``SeedSequence(seed, spawn_key=(i,))``, for keys such as ``disturbance.seed``: each
    sample gets its own stream, determined by (seed, i) alone. Not a design dimension
    (no Sobol index).

Every design draws a point ``u`` in ``[0, 1)^d`` (one coordinate per parameter that is
not ``seed()``) and maps it through these inverse CDFs.

The ``[sweep]`` table
---------------------
A scenario file may hold the campaign itself; the command line wins::

    [sweep]
    samples = 256          # --samples
    design = "random"      # --design
    seed = 2025            # --seed
    [sweep.parameters]     # --param KEY=DIST, in this order
    "plant.parameters.Mc" = "uniform(14.432, 21.648)"
    "disturbance.seed" = "seed()"
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from cosim.errors import ScenarioError
from cosim.scenario.spec import keys_of

DESIGNS = ("random", "lhs", "sobol", "grid")
_CALL = re.compile(r"^\s*([A-Za-z_]+)\s*\((.*)\)\s*$", re.DOTALL)


@dataclass(frozen=True)
class Distribution:
    """One parameter's distribution; ``text`` is its canonical spelling (recorded in sweep.json)."""

    kind: str  # "uniform", "normal", "choice", "seed"
    args: tuple = ()

    @property
    def text(self) -> str:
        from cosim.scenario import format_value

        return f"{self.kind}(" + ", ".join(format_value(a) for a in self.args) + ")"

    @property
    def is_design_dimension(self) -> bool:
        return self.kind != "seed"

    def value(self, u: float) -> Any:
        """The value at ``u`` in [0, 1) (the inverse CDF)."""
        if self.kind == "uniform":
            a, b = self.args
            return float(a + (b - a) * u)
        if self.kind == "normal":
            from scipy.stats import norm

            mean, sd = self.args
            return float(mean + sd * norm.ppf(min(max(u, 1e-300), 1.0 - 1e-16)))
        if self.kind == "choice":
            return self.args[min(math.floor(u * len(self.args)), len(self.args) - 1)]
        raise AssertionError(self.kind)


def parse_distribution(text: Any, *, key: str) -> Distribution:
    """Parse ``uniform(a,b)``, ``normal(m,sd)``, ``choice(...)``, ``[...]`` or ``seed()``.

    Raises
    ------
    cosim.errors.ScenarioError
        Naming the key, the text and the forms that are accepted.
    """
    expected = "expected uniform(a,b), normal(mean,sd), choice(v1,v2,...), [v1,v2,...] or seed()"
    where = f"--param {key}={text}"
    kind: str | None
    if isinstance(text, list):
        values = text
        kind = "choice"
    else:
        if not isinstance(text, str):
            raise ScenarioError(f"{where}: {expected}")
        stripped = text.strip()
        inner: str | None
        if stripped.startswith("["):
            kind, inner = "choice", stripped[1:-1] if stripped.endswith("]") else None
        else:
            match = _CALL.match(stripped)
            kind, inner = (match.group(1), match.group(2)) if match else (None, None)
        if inner is None or kind not in ("uniform", "normal", "choice", "seed"):
            raise ScenarioError(f"{where}: does not parse; {expected}")
        try:
            values = tomllib.loads(f"v = [{inner}]")["v"] if inner.strip() else []
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{where}: the arguments do not parse as TOML values ({exc}); {expected}") from None
    if kind == "seed":
        if values:
            raise ScenarioError(f"{where}: seed() takes no arguments")
        return Distribution("seed")
    if kind == "choice":
        if not values:
            raise ScenarioError(f"{where}: a choice needs at least one value")
        if any(isinstance(v, (list, dict)) for v in values):
            raise ScenarioError(f"{where}: the values of a choice must be numbers, booleans or strings")
        return Distribution("choice", tuple(values))
    numbers = [v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if len(values) != 2 or len(numbers) != 2 or not all(math.isfinite(v) for v in numbers):
        raise ScenarioError(f"{where}: {kind} takes two finite numbers; {expected}")
    a, b = (float(v) for v in values)
    if kind == "uniform" and not a < b:
        raise ScenarioError(f"{where}: uniform(a, b) needs a < b, got a = {a!r}, b = {b!r}")
    if kind == "normal" and not b > 0:
        raise ScenarioError(f"{where}: normal(mean, sd) needs sd > 0, got sd = {b!r}")
    return Distribution(kind, (a, b))


@dataclass(frozen=True)
class SweepSpec:
    """A campaign: the parameters (in order), the design, the seed and the number of samples.

    ``samples`` counts runs for ``random`` and ``lhs``; for ``sobol`` it is the number
    of base points N of Saltelli's scheme, giving N (D + 2) runs (D design
    dimensions); for ``grid`` it is ignored (the product of the lists).
    """

    parameters: tuple[tuple[str, Distribution], ...]
    design: str = "random"
    seed: int = 0
    samples: int = 64

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(k for k, _ in self.parameters)

    @property
    def dimensions(self) -> tuple[str, ...]:
        return tuple(k for k, d in self.parameters if d.is_design_dimension)

    def identity(self) -> dict[str, Any]:
        """What must match for a DIR to be resumed (the sample count only where it changes the samples)."""
        identity: dict[str, Any] = {
            "parameters": [[k, d.text] for k, d in self.parameters],
            "design": self.design,
            "seed": self.seed,
        }
        if self.design == "lhs":  # a Latin hypercube of 2N is not an extension of one of N
            identity["samples"] = self.samples
        return identity


def split_param(text: str) -> tuple[str, str]:
    """``KEY=DIST`` -> (key, dist text)."""
    key, sep, dist = text.partition("=")
    if not sep or not key.strip() or any(not p.strip() for p in key.split(".")):
        raise ScenarioError(f"--param {text!r}: expected KEY=DIST, e.g. plant.parameters.Mp=uniform(3.2,4.9)")
    return key.strip(), dist.strip()


def build_spec(
    table: Mapping[str, Any] | None,
    *,
    params: list[str],
    samples: int | None,
    design: str | None,
    seed: int | None,
    source: str,
) -> SweepSpec:
    """The campaign from the file's ``[sweep]`` table and the command line (which wins, key by key)."""
    table = dict(table or {})
    unknown = set(table) - set(keys_of("sweep"))
    if unknown:
        raise ScenarioError(
            f"{source}: [sweep] has unknown keys {sorted(unknown)}; expected " + ", ".join(keys_of("sweep"))
        )
    pairs: dict[str, Any] = {}
    file_params = table.get("parameters", {})
    if not isinstance(file_params, Mapping):
        raise ScenarioError(f'{source}: [sweep].parameters must be a table of KEY = "DIST"')
    pairs.update(file_params)
    for text in params:
        key, dist = split_param(text)
        pairs[key] = dist
    if not pairs:
        raise ScenarioError(f"{source}: nothing to sweep: give --param KEY=DIST or a [sweep.parameters] table")
    parameters = tuple((key, parse_distribution(dist, key=key)) for key, dist in pairs.items())
    design = design or table.get("design", "random")
    if design not in DESIGNS:
        raise ScenarioError(f"{source}: [sweep].design = {design!r}: expected one of {', '.join(DESIGNS)}")
    seed = seed if seed is not None else table.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{source}: [sweep].seed = {seed!r}: expected an integer >= 0")
    samples = samples if samples is not None else table.get("samples", 64)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ScenarioError(f"{source}: [sweep].samples = {samples!r}: expected an integer >= 1")
    if design == "grid":
        bad = [k for k, d in parameters if d.kind not in ("choice", "seed")]
        if bad:
            raise ScenarioError(f"--design grid: every parameter must be a list or choice(...); not {', '.join(bad)}")
    if design == "sobol" and not any(d.is_design_dimension for _, d in parameters):
        raise ScenarioError("--design sobol: no parameter to analyse (seed() is not a design dimension)")
    return SweepSpec(parameters=parameters, design=design, seed=seed, samples=samples)
