"""``cosim sweep``: robustness campaigns on Dask, every run isolated, resumable, reproducible.

* :mod:`cosim.sweep.spec`: ``--param KEY=DIST``, the ``[sweep]`` table, the distributions;
* :mod:`cosim.sweep.sampling`: random / lhs / sobol / grid designs from (seed, i);
* :mod:`cosim.sweep.engine`: the Dask cluster and the per-worker isolated runner;
* :mod:`cosim.sweep.store`: ``DIR`` (sweep.json, samples.csv, runs/, journal, summary);
* :mod:`cosim.sweep.campaign`: check everything, then run what is missing;
* :mod:`cosim.sweep.report`: the robustness table, figures and Sobol indices.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cosim.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from cosim.sweep.campaign import PreparedSweep, SweepOutcome, prepare_sweep, run_sweep
    from cosim.sweep.sampling import Sample, make_samples
    from cosim.sweep.spec import Distribution, SweepSpec, build_spec, parse_distribution

# Each name is imported from its module on first use (PEP 562): building the CLI's
# parser reads cosim.sweep.engine's and cosim.sweep.spec's choices, and every command
# builds it, so it should not import the campaign's numerical stack.
_HOMES = {
    "PreparedSweep": "campaign",
    "SweepOutcome": "campaign",
    "prepare_sweep": "campaign",
    "run_sweep": "campaign",
    "Sample": "sampling",
    "make_samples": "sampling",
    "Distribution": "spec",
    "SweepSpec": "spec",
    "build_spec": "spec",
    "parse_distribution": "spec",
}


__getattr__ = lazy_exports(__name__, _HOMES)


__all__ = [
    "Distribution",
    "PreparedSweep",
    "Sample",
    "SweepOutcome",
    "SweepSpec",
    "build_spec",
    "make_samples",
    "parse_distribution",
    "prepare_sweep",
    "run_sweep",
]
