"""The sweep's figures as a reader sees them on its page: no failure map when nothing
failed, units on every parameter axis, text of at least 10 px at the page's width, and
no panel of a metric that has one value for every sample."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from figure_text import axis_labels, combining_characters, figure_texts
from matplotlib.text import Text

from cosim.sweep import build_spec
from cosim.sweep.report import PAGE_WIDTH_PX, parameter_units, sweep_figures

KEYS = ("plant.parameters.Mc", "metrics.tolerance_e_d")


def campaign(statuses=None):
    """30 samples of Mc ~ U(14, 22) kg and tolerance_e_d ~ U(0.01, 0.03) m; metrics linear in
    Mc, and max |e_theta| the initial error 0.34 rad in every sample."""
    spec = build_spec(
        None,
        params=[f"{KEYS[0]}=uniform(14, 22)", f"{KEYS[1]}=uniform(0.01, 0.03)"],
        samples=30,
        seed=3,
        design="random",
        source="test",
    )
    rng = np.random.default_rng(0)
    mc, tol = rng.uniform(14.0, 22.0, 30), rng.uniform(0.01, 0.03, 30)
    frame = pd.DataFrame(
        {
            "index": np.arange(30),
            "key": [f"{i:05d}" for i in range(30)],
            "status": statuses or ["completed"] * 30,
            KEYS[0]: mc,
            KEYS[1]: tol,
            "t_c": mc / 4.0,
            "rmse_ss_e_d": 1e-3 * mc,
            "rmse_ss_e_theta": 2e-3 * mc,
            "max_overshoot_e_theta": np.full(30, 0.34),
            "u_max": 2.0 * mc,
        }
    )
    return frame, spec


def test_no_failure_map_when_nothing_failed():
    frame, spec = campaign()
    assert [f.stem for f in sweep_figures(frame, spec)] == [
        "ecdf",
        "metric_vs_plant_parameters_Mc",
        "metric_vs_metrics_tolerance_e_d",
    ]
    frame, spec = campaign(["failed"] + ["completed"] * 29)
    assert "failures" in [f.stem for f in sweep_figures(frame, spec)]


def test_every_parameter_axis_has_its_unit(fmu2_path):
    """Mc in kg as the CartPendulum FMU declares it; tolerance_e_d in m as the scenario takes it."""
    units = parameter_units(KEYS, fmu_path=str(fmu2_path))
    assert units == {KEYS[0]: "kg", KEYS[1]: "m"}
    assert parameter_units(KEYS, fmu_path=None)[KEYS[0]] == "unit unknown"
    frame, spec = campaign(["failed"] + ["completed"] * 29)
    drawn = {f.stem: f.figure for f in sweep_figures(frame, spec, units=units)}
    assert [ax.get_xlabel() for ax in drawn["metric_vs_plant_parameters_Mc"].axes if ax.get_xlabel()] == ["Mc (kg)"] * 3
    failures = drawn["failures"].axes[0]
    assert (failures.get_xlabel(), failures.get_ylabel()) == ("Mc (kg)", "tolerance_e_d (m)")
    for stem, fig in drawn.items():
        for label in axis_labels(fig):
            assert label.endswith(")") and "(" in label, (stem, label)
        assert not any(combining_characters(text) for text in figure_texts(fig)), stem


def test_text_is_at_least_10_px_at_the_pages_width():
    """report.html shows a figure at its natural size (1 in = 96 px) up to the text column's
    PAGE_WIDTH_PX: a w-inch figure at min(1, 1120 / (96 w)) of it, a text of s pt at
    s * 96/72 px times that."""
    frame, spec = campaign(["failed"] + ["completed"] * 29)
    for item in sweep_figures(frame, spec):
        fig = item.figure
        fig.canvas.draw()
        scale = min(1.0, PAGE_WIDTH_PX / (96.0 * fig.get_size_inches()[0]))
        sizes = [t.get_fontsize() for t in fig.findobj(Text) if t.get_visible() and t.get_text()]
        assert min(sizes) * 96.0 / 72.0 * scale >= 10.0, (item.stem, min(sizes), scale)


def test_a_metric_with_one_value_in_every_sample_gets_no_panel():
    frame, spec = campaign()
    item = next(f for f in sweep_figures(frame, spec) if f.stem == "metric_vs_plant_parameters_Mc")
    ylabels = [ax.get_ylabel() for ax in item.figure.axes]
    assert len(ylabels) == 4 and not any("e_θ|" in label for label in ylabels)
    assert "no panel of max_overshoot_e_theta: 0.34 in every completed sample" in item.caption


@pytest.mark.parametrize("key, unit", [("plant.initial_state.theta", "rad"), ("design.parameters.Ir", "kg.m2")])
def test_units_of_other_scenario_keys(key, unit):
    assert parameter_units([key]) == {key: unit}
