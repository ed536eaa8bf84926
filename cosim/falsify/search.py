"""The optimisers of ``cosim falsify``: which points of the box to simulate next.

Both work in the unit cube ``[0, 1)^d`` of the searched keys (``--param KEY=uniform(a, b)``
maps a coordinate ``u`` to ``a + (b - a) u``), one generation of points at a time, and
both are deterministic given their seed and the values told to them, so a search that
is run again over its journal asks for the same points (the resume).

``random``
    Uniform random search, the baseline of ARCH-COMP's falsification category: point
    i of a trial is ``default_rng(SeedSequence(seed, spawn_key=(i,))).random(d)``, as
    the sweep's random design draws sample i; a generation is ``population`` points.
``cmaes``
    CMA-ES (``cma``, Hansen's pycma): the mean starts at the middle of the box, the step
    size at ``sigma0`` (in box units, default 0.3), the population at pycma's default
    ``4 + floor(3 ln d)`` unless ``--population`` says; the box is pycma's ``bounds =
    [0, 1]`` (its boundary transformation). It minimises the robustness. pycma does not
    support one dimension, so a box of one key is searched in two, the second coordinate
    read by no key. Its random
    numbers come from numpy's global generator, seeded from ``seed + 1`` (pycma takes 0
    as "no seed"): this module gives it its own state around every call, so nothing else
    in the process changes its points.

A failed evaluation (a crash, a hang, an error of the run) has no robustness; CMA-ES is
told the largest robustness of the trial so far plus 1 (0 + 1 before any), worse than
every evaluation that completed, so it moves away from there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

OPTIMISERS = ("random", "cmaes")
#: Points per generation of the random search unless ``--population`` says.
RANDOM_POPULATION = 8
#: CMA-ES's initial step size, as a share of the box's side.
DEFAULT_SIGMA0 = 0.3


class Optimiser(Protocol):
    """One trial's search: :meth:`ask` a generation, simulate it, :meth:`tell` its robustness."""

    population: int

    def ask(self) -> list[np.ndarray]:
        """The next generation's points in ``[0, 1]^d``."""

    def tell(self, points: Sequence[np.ndarray], values: Sequence[float | None]) -> None:
        """The robustness of each point (None: its evaluation failed)."""


class RandomSearch:
    """Uniform random points: point i from ``SeedSequence(seed, spawn_key=(i,))`` alone."""

    def __init__(self, dimensions: int, seed: int, population: int | None = None) -> None:
        self.dimensions = dimensions
        self.seed = seed
        self.population = population or RANDOM_POPULATION
        self._next = 0

    def ask(self) -> list[np.ndarray]:
        points = [
            np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(i,))).random(self.dimensions)
            for i in range(self._next, self._next + self.population)
        ]
        self._next += self.population
        return points

    def tell(self, points: Sequence[np.ndarray], values: Sequence[float | None]) -> None:
        pass  # the points do not depend on what was found


class CmaEs:
    """pycma's CMA-ES in the unit box, with a random state of its own (see the module docstring)."""

    def __init__(
        self, dimensions: int, seed: int, population: int | None = None, sigma0: float = DEFAULT_SIGMA0
    ) -> None:
        import cma

        options: dict[str, Any] = {"bounds": [0.0, 1.0], "seed": seed + 1, "verbose": -9, "verb_log": 0}
        if population:
            options["popsize"] = population
        self.dimensions = dimensions
        saved = np.random.get_state()
        try:
            # pycma does not support 1-D (its step-size limits fail after the first generation):
            # a 1-D box is searched in 2-D, and no key reads the second coordinate
            self._es = cma.CMAEvolutionStrategy([0.5] * max(dimensions, 2), sigma0, options)
            self._state = np.random.get_state()
        finally:
            np.random.set_state(saved)
        self.population = int(self._es.popsize)
        self._worst: float | None = None
        self._asked: list[Any] = []

    def _own_state(self, call: Any, *args: Any) -> Any:
        saved = np.random.get_state()
        np.random.set_state(self._state)
        try:
            return call(*args)
        finally:
            self._state = np.random.get_state()
            np.random.set_state(saved)

    def ask(self) -> list[np.ndarray]:
        self._asked = self._own_state(self._es.ask)  # told back as they are: pycma knows them by identity
        # within the bounds already (pycma's boundary transformation); clipped against rounding only
        return [np.clip(np.asarray(x, dtype=float)[: self.dimensions], 0.0, 1.0) for x in self._asked]

    def tell(self, points: Sequence[np.ndarray], values: Sequence[float | None]) -> None:
        finite = [v for v in values if v is not None and math.isfinite(v)]
        if finite:
            self._worst = max(finite + ([self._worst] if self._worst is not None else []))
        penalty = (self._worst if self._worst is not None else 0.0) + 1.0
        told = [float(v) if v is not None and math.isfinite(v) else penalty for v in values]
        self._own_state(self._es.tell, self._asked, told)


def default_population(name: str, dimensions: int) -> int:
    """The points per generation of optimiser ``name`` without ``--population``: 8 for random
    search, pycma's ``int(4 + 3 ln d)`` for CMA-ES (d >= 2: a 1-D box is searched in 2-D)."""
    return RANDOM_POPULATION if name == "random" else int(4 + 3 * math.log(max(dimensions, 2)))


def make_optimiser(name: str, dimensions: int, seed: int, *, population: int | None, sigma0: float) -> Optimiser:
    """The optimiser ``name`` (:data:`OPTIMISERS`) for one trial."""
    if name == "random":
        return RandomSearch(dimensions, seed, population)
    if name == "cmaes":
        return CmaEs(dimensions, seed, population, sigma0)
    raise ValueError(f"unknown optimiser {name!r}; expected one of {', '.join(OPTIMISERS)}")
