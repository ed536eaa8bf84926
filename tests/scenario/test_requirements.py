"""[requirements] on load: names, signals (closest matches), units, time bounds; to_toml round trip."""

from __future__ import annotations

import pytest

from cosim.errors import ScenarioError
from cosim.scenario import load_scenario, validate_scenario

BASE = """
[simulation]
stop = 60.0
step = 0.001
[controller]
method = "lqr"
"""


def _load(tmp_path, requirements: str, extra: str = ""):
    path = tmp_path / "req.toml"
    path.write_text(BASE + extra + "\n[requirements]\n" + requirements)
    return path, load_scenario(path)


def _error(tmp_path, requirements: str, extra: str = "") -> str:
    with pytest.raises(ScenarioError) as info:
        _load(tmp_path, requirements, extra)
    message = str(info.value)
    assert message.startswith(f"{tmp_path / 'req.toml'}: [requirements]."), message
    return message


def test_the_issues_requirements_load_with_their_units_and_signals(tmp_path):
    _, scenario = _load(
        tmp_path,
        'settles = "always[2, 60] (abs(e_d) <= 0.02 and abs(e_theta) <= 0.02)"\n'
        'force = "always (abs(u_tilde) <= 30)"\n',
    )
    settles, force = scenario.requirements
    assert (settles.name, settles.unit, settles.signals) == ("settles", "m, rad", ("e_d", "e_theta"))
    assert (force.name, force.unit, force.signals) == ("force", "N", ("u_tilde",))


def test_requirements_round_trip_through_to_toml_and_to_dict(tmp_path):
    path, scenario = _load(tmp_path, 'force = "always (abs(u_tilde) <= 30)"\n')
    written = tmp_path / "again.toml"
    written.write_text(scenario.to_toml())
    again = load_scenario(written)
    assert again.requirements == scenario.requirements
    assert validate_scenario(scenario.to_dict(), source=path).requirements == scenario.requirements
    # a scenario without requirements has no such table (its sweep sample keys stay what they were)
    assert "requirements" not in load_scenario(_load(tmp_path, "")[0]).to_dict()


@pytest.mark.parametrize(
    ("requirement", "expected"),
    [
        (
            'x = "always (abs(e_dd) <= 0.02)"',
            ".x = \"always (abs(e_dd) <= 0.02)\": no recorded signal 'e_dd'; closest matches: e_d, e_d_dot",
        ),
        ('x = "e_d <= e_theta"', "'<=' between a quantity in m and one in rad: the units must agree"),
        (
            'x = "always[2, 61] (abs(e_d) <= 0.02)"',
            "window ends at 61 s, after the run's end at 60 s",
        ),
        ('x = "always[0.0005, 2] (e_d <= 0.02)"', "whole numbers of the step h = 0.001 s"),
        ('x = "always (e_d <= "', "does not parse: 1:15: Syntax ERROR, mismatched input '<EOF>'"),
        ('x = "always (d_meas <= 1)"', "recorded only when [hardware] adds it ([hardware.sensors])"),
        ("x = 3", "expected an STL formula as a string"),
        ('"1st" = "e_d <= 1"', "a requirement's name is letters, digits and _"),
    ],
)
def test_bad_requirements_are_refused_naming_file_key_formula_and_expectation(tmp_path, requirement, expected):
    assert expected in _error(tmp_path, requirement + "\n")


def test_hardware_columns_may_be_named_when_the_hardware_records_them(tmp_path):
    _, scenario = _load(
        tmp_path,
        'measured = "always (abs(theta_meas - theta) <= 0.01)"\n',
        extra="[hardware.sensors]\nnoise_sd = { theta = 1e-4 }\n",
    )
    assert scenario.requirements[0].unit == "rad"


def test_a_requirement_set_from_the_command_line_is_marked(tmp_path):
    path, _ = _load(tmp_path, "")
    with pytest.raises(ScenarioError, match=r"\(from --set\): no recorded signal 'ud'"):
        load_scenario(path, ['requirements.force="always (abs(ud) <= 30)"'])
