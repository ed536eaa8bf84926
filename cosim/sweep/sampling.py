"""The samples of a sweep: sample i's values from (seed, i) alone.

Designs, and what a longer campaign keeps
-----------------------------------------
``random``
    ``u_i`` = ``default_rng(SeedSequence(seed, spawn_key=(i,))).random(d)``: sample i
    depends on (seed, i) only, so ``--samples 2N`` keeps the first N samples exactly.
``sobol``
    Saltelli's scheme for first-order and total indices (``calc_second_order=False``
    in SALib's terms): a scrambled Sobol sequence in 2 d dimensions
    (``scipy.stats.qmc.Sobol``, its scrambling seeded by ``SeedSequence(seed)``)
    gives base point j = (A_j, B_j); its group of d + 2 runs is A_j, AB_j^1 ...
    AB_j^d (A_j with coordinate k from B_j), B_j, in SALib's order. The sequence is
    generated point by point, so ``--samples 2N`` (2N base points) keeps the first N
    groups exactly. Use a power of two for N (the sequence's balance properties).
``lhs``
    ``scipy.stats.qmc.LatinHypercube`` of N points seeded by ``SeedSequence(seed)``.
    Prefix property: none. The strata depend on N, so a hypercube of 2N does not
    extend one of N: the sample count is part of the campaign's identity (a DIR is
    not resumed with another N).
``grid``
    The product of the parameters' lists, the first parameter varying slowest.

``seed()`` parameters come from the sample's own streams, apart from its design point:
the j-th ``seed()`` key of sample i is the first 32-bit word of
``SeedSequence(seed, spawn_key=(i, 1, j))``, so every sample (and every such key of it)
gets its own random-stream seed, determined by (seed, i, j) alone.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.sweep.spec import SweepSpec

_SEED_STREAM = 1  # spawn_key (i, 1, j): the j-th seed() key of sample i; (i,) is its design point


@dataclass(frozen=True)
class Sample:
    """Sample ``index``: its values by key (in the spec's order) and its design point ``u``."""

    index: int
    values: dict[str, Any]
    u: tuple[float, ...]


def _stream_seed(seed: int, index: int, j: int) -> int:
    sequence = np.random.SeedSequence(seed, spawn_key=(index, _SEED_STREAM, j))
    return int(sequence.generate_state(1, dtype=np.uint32)[0])


def _random_point(seed: int, index: int, d: int) -> np.ndarray:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,))).random(d)


def sobol_base(seed: int, n_base: int, d: int) -> np.ndarray:
    """The first ``n_base`` points of the scrambled 2 d-dimensional Sobol sequence (rows: A_j | B_j)."""
    from scipy.stats import qmc

    engine = qmc.Sobol(d=2 * d, scramble=True, seed=np.random.default_rng(np.random.SeedSequence(seed)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "balance properties ... power of 2": said in the docstring
        return engine.random(n_base)


def design_points(spec: SweepSpec) -> np.ndarray:
    """The design points ``u`` (rows, one per run) of ``spec``, in [0, 1)^d."""
    d = len(spec.dimensions)
    if spec.design == "random":
        return np.array([_random_point(spec.seed, i, d) for i in range(spec.samples)]).reshape(spec.samples, d)
    if spec.design == "lhs":
        from scipy.stats import qmc

        engine = qmc.LatinHypercube(d=d, seed=np.random.default_rng(np.random.SeedSequence(spec.seed)))
        return engine.random(spec.samples)
    if spec.design == "sobol":
        base = sobol_base(spec.seed, spec.samples, d)
        rows = []
        for point in base:
            a, b = point[:d], point[d:]
            rows.append(a)
            for k in range(d):
                ab = a.copy()
                ab[k] = b[k]
                rows.append(ab)
            rows.append(b)
        return np.array(rows).reshape(-1, d)
    if spec.design == "grid":
        sizes = [len(dist.args) for key, dist in spec.parameters if dist.is_design_dimension]
        # the middle of each cell maps back to exactly that choice
        return np.array(
            [
                [(j + 0.5) / n for j, n in zip(idx, sizes, strict=True)]
                for idx in itertools.product(*(range(n) for n in sizes))
            ]
        ).reshape(-1, d)
    raise AssertionError(spec.design)


def make_samples(spec: SweepSpec) -> list[Sample]:
    """Every sample of ``spec``: values by key (design dimensions from ``u``, ``seed()`` keys from (seed, i))."""
    points = design_points(spec)
    samples = []
    for i, u in enumerate(points):
        values: dict[str, Any] = {}
        coords = iter(u)
        j = 0
        for key, dist in spec.parameters:
            if dist.is_design_dimension:
                values[key] = dist.value(float(next(coords)))
            else:
                values[key] = _stream_seed(spec.seed, i, j)
                j += 1
        samples.append(Sample(index=i, values=values, u=tuple(float(x) for x in u)))
    return samples
