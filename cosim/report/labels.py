"""Readable names and typeset units for figures and reports (no matplotlib here)."""

from __future__ import annotations

import re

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
