"""``cosim falsify``: search a box of scenario keys for the least robust run of a requirement.

* :mod:`cosim.falsify.search`: the optimisers (uniform random, CMA-ES), deterministic per seed;
* :mod:`cosim.falsify.campaign`: check the search before anything runs (the box, the
  requirement, the optimiser), and the folder's identity;
* :mod:`cosim.falsify.trials`: run its trials on the sweep's Dask engine and store (every
  evaluation an isolated, resumable sample), and write the counterexamples' scenario files;
* :mod:`cosim.falsify.page`: falsification.json/.md, the counterexamples' scenario
  files, the search figure and report.html.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cosim.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from cosim.falsify.campaign import PreparedFalsification, prepare_falsification
    from cosim.falsify.search import OPTIMISERS
    from cosim.falsify.trials import FalsificationOutcome, run_falsification

# imported on first use (PEP 562): the CLI's parser reads OPTIMISERS, and every command builds it
_HOMES = {
    "FalsificationOutcome": "trials",
    "PreparedFalsification": "campaign",
    "prepare_falsification": "campaign",
    "run_falsification": "trials",
    "OPTIMISERS": "search",
}

__getattr__ = lazy_exports(__name__, _HOMES)

__all__ = ["OPTIMISERS", "FalsificationOutcome", "PreparedFalsification", "prepare_falsification", "run_falsification"]
