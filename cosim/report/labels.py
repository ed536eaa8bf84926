"""Readable names and typeset units for figures and reports (no matplotlib here)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

#: Metric name -> readable title (figures, report tables).
METRIC_TITLES: dict[str, str] = {
    "rmse_e_d": "RMSE of e_d",
    "rmse_e_theta": "RMSE of e_θ",
    "rmse_ss_e_d": "steady-state RMSE of e_d",
    "rmse_ss_e_theta": "steady-state RMSE of e_θ",
    "max_overshoot_e_theta": "largest |e_θ|",
    "t_c": "convergence time t_c",
    "t_floor": "physical limit t_floor",
    "ratio_t_c_t_floor": "t_c / t_floor",
    "T_max": "fixed-time bound T_max",
    "ratio_T_max_t_c": "T_max / t_c",
    "u_max": "largest |u|",
    "u_effort": "control effort ∫u² dt",
    "chattering": "chattering (mean |Δu|/Δt)",
}

_SUPERSCRIPTS = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def typeset_unit(unit: str) -> str:
    """A unit as written in the result files (``"N2.s"``, ``"N.m"``, ``"m/s2"``) typeset
    for people: exponents as superscripts, ``.`` as the half-high dot (``"N²·s"``,
    ``"N·m"``, ``"m/s²"``); ``"1"`` (dimensionless) becomes ``""``."""
    if unit in ("", "1"):
        return ""
    typeset = re.sub(r"([A-Za-z])(-?\d+)", lambda m: m.group(1) + m.group(2).translate(_SUPERSCRIPTS), unit)
    return typeset.replace(".", "·")


def metric_title(name: str) -> str:
    """Readable title of a metric; an unknown name is returned as it is."""
    return METRIC_TITLES.get(name, name)


def with_unit(text: str, unit: str) -> str:
    """``"text (unit)"`` with the unit typeset, or ``text`` when dimensionless."""
    typeset = typeset_unit(unit)
    return f"{text} ({typeset})" if typeset else text


#: What a reader must know to read a metric right, where its value alone misleads
#: (shown beside it in every report and in the study's tables).
METRIC_CAVEATS: dict[str, str] = {
    "rmse_e_d": "over the whole run, the initial transient included (the steady-state RMSE leaves it out)",
    "rmse_e_theta": "over the whole run, the initial transient included (the steady-state RMSE leaves it out)",
    "max_overshoot_e_theta": (
        "the largest |e_θ| over the whole run, t = 0 included: for an error that only decays from its "
        "start it is the initial error |e_θ(0)|, the same for every controller, not an overshoot"
    ),
    "t_c": "sample-based (no interpolation between rows), with the tolerances stated with the metrics",
    "T_max": (
        "the fixed-time bound of Theorem 1 (paper eq. 38-43) for these gains: a guaranteed upper bound "
        "on the settling time from any initial state, not a prediction of it; it can exceed t_c by many "
        "orders of magnitude"
    ),
    "ratio_T_max_t_c": "how conservative the bound T_max is here; a large ratio is not a failure to converge",
    "u_max": "over the applied steps (the last row's u is never applied)",
    "chattering": "mean |Δu|/Δt over the applied steps: for a switching law it grows as the step h shrinks",
}


def metric_caveat(name: str, summary: Mapping[str, Any] | None = None) -> str:
    """The caveat of metric ``name`` (:data:`METRIC_CAVEATS`, ``""`` if none), with the
    run's own numbers where they make it concrete (``summary``: summary.json)."""
    caveat = METRIC_CAVEATS.get(name, "")
    summary = summary or {}
    t_max, t_c = summary.get("T_max"), summary.get("t_c")
    if name == "T_max" and isinstance(t_max, (int, float)) and isinstance(t_c, (int, float)) and t_c > 0:
        caveat += f" (here {t_max:.3g} s, {t_max / t_c:.3g} times the measured t_c = {t_c:.3g} s)"
    return caveat
