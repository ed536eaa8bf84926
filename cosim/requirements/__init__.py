"""Requirements in signal temporal logic: parsed by rtamt, judged on a run's recorded rows.

A requirement is an STL formula over the recorded signals (the columns of
timeseries.csv), e.g. ``always[2, 60] (abs(e_d) <= 0.02 and abs(e_theta) <= 0.02)``.

* :mod:`cosim.requirements.formula`: :func:`parse_formula` reads a formula with rtamt's
  STL parser (its grammar, its operators, its precedence) into a small tree of tuples,
  with its signals and its time windows; :func:`check_windows` checks the windows
  against a run's step and length;
* :mod:`cosim.requirements.units`: :func:`formula_unit`, the unit of a formula's
  robustness from its signals' units (refusing a comparison of metres with radians);
* :mod:`cosim.requirements.robustness`: :func:`evaluate` gives a formula's robustness and
  its verdict on a run's rows, in rtamt's discrete-time offline semantics (described there).

The scenario's ``[requirements]`` table is checked by :mod:`cosim.scenario.requirements`
and judged by every run into summary.json (:mod:`cosim.run.files`).
"""

from __future__ import annotations

from cosim.requirements.formula import Formula, FormulaError, Window, check_windows, parse_formula, signal_names
from cosim.requirements.robustness import VERDICTS, Judgement, evaluate, robustness_signal
from cosim.requirements.units import formula_unit

__all__ = [
    "VERDICTS",
    "Formula",
    "FormulaError",
    "Judgement",
    "Window",
    "check_windows",
    "evaluate",
    "formula_unit",
    "parse_formula",
    "robustness_signal",
    "signal_names",
]
