"""``[requirements]`` of a scenario file: named STL formulas over the recorded signals.

::

    [requirements]
    settles = "always[2, 60] (abs(e_d) <= 0.02 and abs(e_theta) <= 0.02)"
    force = "always (abs(u_tilde) <= 30)"

Each key names a requirement (letters, digits and ``_``, not starting with a digit);
each value is a formula in rtamt's STL syntax (:mod:`cosim.requirements`), time bounds in
seconds. Checked on load, with the file, the key, the formula and what was expected:

* it parses (rtamt's message, with the position), with supported operators only;
* every signal is a column the run records: the plant's outputs, the reference, the
  errors, the inputs and blocks (``u``, ``xi_a``, ``u_tilde``, ``F_dist``, ...), the
  standard controller signals, and the hardware chain's columns when ``[hardware]``
  adds them (the closest names of a misspelt one);
* the units agree (``e_d <= e_theta`` compares m with rad and is refused); the
  robustness is in the unit of the formula's predicates;
* each time bound is >= 0, a whole number of steps of ``[simulation].step``, and a
  window judged from the first row ends within the run.

Every run judges each requirement (:func:`cosim.requirements.evaluate`) into summary.json.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from cosim.loop.columns import BASE_COLUMN_INFO, BASE_COLUMNS, STANDARD_CONTROLLER_COLUMNS
from cosim.loop.hardware import HARDWARE_COLUMN_INFO, Hardware
from cosim.scenario.checks import Checker, closest

if TYPE_CHECKING:
    from cosim.requirements import Formula


class _TimeSpan(Protocol):
    """What the checks read of ``[simulation]`` (:class:`cosim.scenario.model.SimulationSettings`)."""

    @property
    def start(self) -> float: ...

    @property
    def stop(self) -> float: ...

    @property
    def step(self) -> float: ...


_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Requirement:
    """One named requirement: its formula (as written), the unit of its robustness, its signals."""

    name: str
    formula: str
    unit: str
    signals: tuple[str, ...]

    @property
    def parsed(self) -> Formula:
        """The parsed formula (:func:`cosim.requirements.parse_formula`, cached per process)."""
        from cosim.requirements import parse_formula

        return parse_formula(self.formula)


def recorded_signals(hardware: Hardware) -> dict[str, str]:
    """Signal -> unit of the columns every run with ``hardware`` records (a requirement may name them)."""
    names = BASE_COLUMNS + STANDARD_CONTROLLER_COLUMNS + hardware.columns()
    units = {**BASE_COLUMN_INFO, **HARDWARE_COLUMN_INFO}
    return {name: units[name][0] for name in names if name != "time"}


def validate_requirements(
    ck: Checker, top: Mapping[str, Any], simulation: _TimeSpan, hardware: Hardware
) -> tuple[Requirement, ...]:
    """The ``[requirements]`` table as :class:`Requirement` records (see the module docstring)."""
    table = ck.table(("requirements",), top.get("requirements", {}))
    if not table:
        return ()
    from cosim.requirements import FormulaError, check_windows, formula_unit, parse_formula

    signals = recorded_signals(hardware)
    hardware_only = set(HARDWARE_COLUMN_INFO) - set(signals)
    duration = simulation.stop - simulation.start
    out = []
    for name, text in table.items():
        path = ("requirements", name)
        if not _NAME.match(name):
            ck.fail(path, "a requirement's name is letters, digits and _, not starting with a digit")
        if not isinstance(text, str) or not text.strip():
            ck.fail(path, 'expected an STL formula as a string, e.g. "always (abs(u_tilde) <= 30)"', value=text)
        try:
            formula = parse_formula(text)
        except FormulaError as exc:
            ck.fail(path, f"{exc}; expected an STL formula in rtamt's syntax", value=text)
            raise AssertionError from None  # unreachable: fail raises
        for signal in formula.signals:
            if signal in signals:
                continue
            if signal in hardware_only:
                why = "is recorded only when [hardware] adds it (" + (
                    "[hardware.sensors]" if signal.endswith("_meas") else "[hardware.actuator]"
                )
                ck.fail(path, f"signal {signal!r} {why}); this scenario's hardware records no such column", value=text)
            ck.fail(
                path,
                f"no recorded signal {signal!r}"
                + (closest(signal, signals) or "; the signals are " + ", ".join(signals)),
                value=text,
            )
        try:
            unit = formula_unit(formula, signals)
        except FormulaError as exc:
            ck.fail(path, str(exc), value=text)
            raise AssertionError from None  # unreachable: fail raises
        problems = check_windows(formula, simulation.step, duration)
        if problems:
            ck.fail(path, "; ".join(problems), value=text)
        out.append(Requirement(name=name, formula=text, unit=unit, signals=formula.signals))
    return tuple(out)
