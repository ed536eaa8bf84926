"""``cosim sweep``: robustness campaigns on Dask, every run isolated, resumable, reproducible.

* :mod:`cosim.sweep.spec`: ``--param KEY=DIST``, the ``[sweep]`` table, the distributions;
* :mod:`cosim.sweep.sampling`: random / lhs / sobol / grid designs from (seed, i);
* :mod:`cosim.sweep.engine`: the Dask cluster and the per-worker isolated runner;
* :mod:`cosim.sweep.store`: ``DIR`` (sweep.json, samples.csv, runs/, journal, summary);
* :mod:`cosim.sweep.campaign`: check everything, then run what is missing;
* :mod:`cosim.sweep.report`: the robustness table, figures and Sobol indices.
"""

from cosim.sweep.campaign import PreparedSweep, SweepOutcome, prepare_sweep, run_sweep
from cosim.sweep.sampling import Sample, make_samples
from cosim.sweep.spec import Distribution, SweepSpec, build_spec, parse_distribution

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
