"""What the run's figures show, judged as a reader would: text a font can draw, a panel
zoomed into the transient, the fault as its own signal, units on every axis, no panel
that says nothing, and wide tables that fit the page."""

import math

import numpy as np
import pytest
from figure_text import axis_labels, combining_characters, figure_texts

from cosim.report.bars import BarRow, metrics_bar_figure
from cosim.report.plot import plot_columns
from cosim.report.run_figures import run_figures, transient_end

H = 0.001


def decaying_result(stop=60.0, *, effectiveness=1.0):
    """Errors ``a exp(-t)`` from the paper's e(0) = [0.12, 0.34, 0.23, 0.19]; u = 50 cos 3t;
    xi_a = 0.4 + 0.2 e_d; u_tilde = effectiveness * u + xi_a."""
    t = np.arange(0.0, stop + H / 2, H)
    decay = np.exp(-t)
    result = {"time": t}
    for name, a in (("e_d", 0.12), ("e_theta", 0.34), ("e_d_dot", 0.23), ("e_theta_dot", 0.19)):
        result[name] = a * decay
    for name in ("d", "theta", "d_dot", "theta_dot"):
        result[name + "_ref"] = 0.5 * np.sin(2.0 * t)
        result[name] = result[name + "_ref"] + result["e_" + name]
    result["u"] = 50.0 * np.cos(3.0 * t)
    result["xi_a"] = 0.4 + 0.2 * result["e_d"]
    result["u_tilde"] = effectiveness * result["u"] + result["xi_a"]
    result["s"] = 0.1 * decay
    for i in range(1, 5):
        result[f"w_hat_{i}"] = 0.1 * i * (1.0 - decay)
    return result


@pytest.fixture(scope="module")
def figures():
    drawn = run_figures(decaying_result(), tolerances=(0.02, 0.02))
    return {stem: figure for stem, _, figure in drawn}


def test_no_label_legend_or_title_of_any_figure_holds_a_combining_character(figures):
    """A combining dot over d is lost by fonts (fig2's velocity legend then read "d"): every
    text of every figure, decomposed (NFD), has no character of category Mn."""
    runs = [("a", {"time": np.arange(3.0), "e_d": np.zeros(3)}), ("b", {"time": np.arange(3.0), "e_d": np.ones(3)})]
    rows = [BarRow(m, "completed", {"rmse_e_d": v, "t_c": v}) for m, v in (("a", 1.0), ("b", 2.0))]
    every = [*figures.values(), plot_columns(runs, ["e_d"], units={"e_d": "m"}), metrics_bar_figure("s", rows)]
    for fig in every:
        texts = figure_texts(fig)
        assert texts
        bad = {text: combining_characters(text) for text in texts if combining_characters(text)}
        assert bad == {}, bad
        for label in axis_labels(fig):  # and every axis says its unit
            assert label.endswith(")") and "(" in label, label


@pytest.mark.parametrize("stem", ["fig1_tracking_errors", "fig2_trajectory"])
def test_figures_1_and_2_have_a_panel_zoomed_into_the_transient(figures, stem):
    """e_theta = 0.34 exp(-t) stays within 0.02 rad from t = ln 17 = 2.833 s (e_d = 0.12 exp(-t)
    within 0.02 m from ln 6 = 1.79 s): the transient panel shows 0 .. 1.2 ln 17 = 3.400 s of
    the 60 s run, and every line in it lies within that window."""
    end = 1.2 * math.log(17.0)
    fig = figures[stem]
    assert len(fig.axes) == 8  # four quantities, each over the whole run and over the transient
    zoomed = fig.axes[1::2]
    for ax in zoomed:
        low, high = ax.get_xlim()
        assert low == 0.0 and high == pytest.approx(end, abs=2 * H)
        for line in ax.get_lines():
            x = np.asarray(line.get_xdata(), dtype=float)
            if x.size > 2:  # the band and zero lines span the axes
                assert x.max() <= end + 2 * H and x.min() >= 0.0
    for ax in fig.axes[0::2]:
        assert ax.get_xlim()[1] >= 60.0  # the whole run is still there


def test_transient_end_falls_back_to_a_tenth_of_the_run():
    t = np.linspace(0.0, 20.0, 2001)
    assert transient_end(t, [np.ones_like(t)], [0.5]) == pytest.approx(2.0)  # never settles
    assert transient_end(t, [np.zeros_like(t)], [0.5]) == pytest.approx(2.0)  # settled from the start
    late = np.where(t < 15.0, 1.0, 0.0)
    assert transient_end(t, [late], [0.5]) == pytest.approx(2.0)  # settles after half of the run
    early = np.where(t < 4.0, 1.0, 0.0)
    assert transient_end(t, [early], [0.5]) == pytest.approx(1.2 * 4.0)


def test_fig5_shows_the_difference_u_tilde_minus_u_from_the_rows():
    """With 10 % effectiveness loss u_tilde - u = -0.1 u + xi_a differs from xi_a: the
    difference panel's line is u_tilde - u at each drawn time, not xi_a, not u_tilde."""
    result = decaying_result(stop=2.0, effectiveness=0.9)
    fig = {stem: f for stem, _, f in run_figures(result)}["fig5_control_input"]
    panels = {ax.get_ylabel(): ax for ax in fig.axes}
    assert set(panels) == {"u (N)", r"$\tilde{u} - u$ (N)", r"$\xi_a$ (N)"}
    (line,) = panels[r"$\tilde{u} - u$ (N)"].get_lines()[:1]
    x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    rows = np.searchsorted(result["time"], x)
    assert np.array_equal(result["time"][rows], x)
    expected = -0.1 * 50.0 * np.cos(3.0 * x) + 0.4 + 0.2 * 0.12 * np.exp(-x)
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-12)
    assert np.ptp(y) > 5.0  # the -0.1 u term: not the 0.4 N bias alone
    for ax in fig.axes:  # u and u_tilde are never drawn on one axis
        assert len([ln for ln in ax.get_lines() if np.ptp(np.asarray(ln.get_ydata(), dtype=float)) > 0]) == 1


def test_the_bar_chart_leaves_out_a_panel_with_one_value_for_every_method():
    """largest |e_theta| is the initial error 0.34 rad for every method: no panel, a note."""
    rows = [
        BarRow(m, "completed", {"rmse_e_d": rmse, "max_overshoot_e_theta": 0.34, "u_max": u})
        for m, rmse, u in (("a", 0.1, 20.0), ("b", 0.2, 30.0), ("c", 0.15, 25.0))
    ]
    fig = metrics_bar_figure("s", rows)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["RMSE of e_d (m)", "largest |u| (N)"]
    notes = "\n".join(figure_texts(fig))
    assert "largest |e_θ| (no panel): every method: the same value, 0.34 rad" in notes


def test_every_metric_row_with_a_caveat_has_a_note_on_the_run_page(tmp_path):
    """The run page's metrics table: a metric with a value and a caveat (largest |e_theta|:
    the initial error) has it in its note; T_max's note says it is a bound, with its
    ratio to t_c (7e10 s / 4 s = 1.75e10)."""
    import html
    import re

    from report_checks import mock_run

    from cosim.report import write_report
    from cosim.report.labels import METRIC_CAVEATS, metric_caveat

    mock_run(tmp_path / "run")
    text = write_report(tmp_path / "run").read_text(encoding="utf-8")
    notes = {
        name: html.unescape(note)
        for name, note in re.findall(r"<td><code>(\w+)</code></td>.*?<td>([^<]*)</td></tr>", text)
    }
    assert "initial error" in notes["max_overshoot_e_theta"]
    for name in METRIC_CAVEATS:
        assert notes[name], name  # a caveat, or why the metric is missing
    caveat = metric_caveat("T_max", {"T_max": 7e10, "t_c": 4.0})
    assert "upper bound" in caveat and "1.75e+10 times the measured t_c = 4 s" in caveat
