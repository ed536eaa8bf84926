"""The comparison study's figure and tables as a reader sees them: small multiples in
which no method hides another, and a note on every metric column with a caveat."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from figure_text import axis_labels, combining_characters, figure_texts

from cosim.metrics import METRIC_NAMES
from cosim.study.figures import REFERENCE_METHOD, small_multiples_figure
from cosim.study.methods import COMPARISON_METHODS
from cosim.study.records import RunRecord
from cosim.study.tables import markdown_tables


def records_and_data():
    """Every comparison method; method k's errors decay as exp(-(1 + k/5) t) over 20 s."""
    t = np.arange(0.0, 20.0005, 0.001)
    records, data = [], {}
    for k, method in enumerate(COMPARISON_METHODS):
        rate = 1.0 + 0.2 * k
        data[method.id] = pd.DataFrame(
            {"time": t, "e_d": 0.12 * np.exp(-rate * t), "e_theta": 0.34 * np.exp(-rate * t), "u": 0.0 * t}
        )
        records.append(RunRecord("s", method.id, "completed", None, {}, {}, "unused", 0.1))
    return records, data


def test_one_panel_pair_per_method_on_the_same_axes_with_the_reference_in_grey():
    records, data = records_and_data()
    fig = small_multiples_figure("s", records, data)
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert titles == [m.id for m in COMPARISON_METHODS]
    e_d = [ax for ax in fig.axes if ax.get_title()]  # the upper panel of each pair
    assert len(fig.axes) == 2 * len(records)
    # the same axes in every panel: one y range for e_d, one for e_theta, one time range
    assert len({ax.get_ylim() for ax in fig.axes}) == 2 and len({ax.get_ylim() for ax in e_d}) == 1
    (xlim,) = {ax.get_xlim() for ax in fig.axes}
    # the slowest method (rate 1/s) stays within 5 % of its start from ln 20 = 3.0 s: 1.2 ln 20 shown
    assert xlim[0] == 0.0 and abs(xlim[1] - 1.2 * math.log(20.0)) < 0.002
    reference = data[REFERENCE_METHOD]
    for ax, record in zip(e_d, records, strict=True):
        grey = [line for line in ax.get_lines() if line.get_gid() == "reference"]
        if record.method_id == REFERENCE_METHOD:
            assert grey == []
            continue
        (line,) = grey
        x = np.asarray(line.get_xdata())
        rows = np.searchsorted(reference["time"].to_numpy(), x)
        np.testing.assert_array_equal(np.asarray(line.get_ydata()), reference["e_d"].to_numpy()[rows])
    for label in axis_labels(fig):
        assert label.endswith(")"), label
    assert not any(combining_characters(text) for text in figure_texts(fig))


def test_the_t_max_column_has_a_note_with_its_ratio_to_t_c():
    """T_max = 7e10 s against t_c = 4 s: the note says it is a bound and gives the ratio 1.75e10."""
    summary = dict.fromkeys(METRIC_NAMES, 0.5) | {"T_max": 7e10, "t_c": 4.0, "ratio_T_max_t_c": 1.75e10}
    record = RunRecord("s", COMPARISON_METHODS[0].id, "completed", None, summary, {}, "unused", 0.1)
    text = markdown_tables([record], COMPARISON_METHODS)
    notes = [line for line in text.splitlines() if line.startswith("- ")]
    t_max = [line for line in notes if line.startswith("- T_max (s): ")]
    assert len(t_max) == 1 and "upper bound" in t_max[0] and "T_max / t_c = 1.75e+10" in t_max[0]
    assert any(line.startswith("- max abs(e_θ) (rad): ") and "initial error" in line for line in notes)
