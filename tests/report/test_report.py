"""cosim plot / diff / report: result folders found and re-plotted, differences, report.html,
thinned lines that look the same, typeset units, metric notes (issue 12)."""

import dataclasses
import json
import os
import re
import sys

import numpy as np
import pytest
from report_checks import MOCK_SCENARIO, mock_run, no_external_urls

from cosim.cli.parser import main
from cosim.errors import SimulationError
from cosim.metrics import MetricOptions, compute_metrics, metric_notes
from cosim.report import (
    decimate_minmax,
    find_run_folders,
    load_run_folder,
    write_report,
)
from cosim.report.labels import typeset_unit
from cosim.report.plot import figure_bytes
from cosim.report.run_figures import run_figures
from cosim.scenario import validate_scenario

# --------------------------------------------------------------------------- thinning


def test_decimation_keeps_spikes_ends_and_extent_per_pixel_column():
    t = np.linspace(0.0, 60.0, 60_001)
    y = np.sin(2.0 * t)
    y[31_234] = 5.0  # a one-sample spike
    y[40_000] = -3.0
    t_thin, y_thin = decimate_minmax(t, y, 800)
    assert t_thin.size <= 4 * 800 and t_thin.size < t.size / 15
    assert np.all(np.diff(t_thin) > 0)
    assert t_thin[0] == t[0] and t_thin[-1] == t[-1]
    assert 5.0 in y_thin and -3.0 in y_thin and t[31_234] in t_thin
    # within every pixel column the thinned line spans exactly what the samples span
    edges = np.linspace(t[0], t[-1], 801)
    for k in (0, 123, 416, 799):
        last = k == 799  # the last column holds the last sample too
        inside = (t >= edges[k]) & ((t < edges[k + 1]) | last)
        kept = (t_thin >= edges[k]) & ((t_thin < edges[k + 1]) | last)
        assert y_thin[kept].max() == y[inside].max() and y_thin[kept].min() == y[inside].min()
    # NaN gaps survive; short lines are left alone
    y[10_000:12_000] = np.nan
    assert np.isnan(decimate_minmax(t, y, 800)[1]).any()
    assert decimate_minmax(t[:100], y[:100], 800)[0].size == 100


@pytest.mark.parametrize("with_nan", [False, True])
def test_decimation_keeps_per_bin_first_last_and_first_extremes_as_a_plain_loop_does(with_nan):
    rng = np.random.default_rng(7)
    t = np.sort(rng.uniform(0.0, 5.0, 3000))
    y = np.round(rng.standard_normal(3000), 1)  # ties: the first occurrence of a bin's extreme is kept
    if with_nan:
        y[200:600] = np.nan
        y[1000] = np.nan
    n_bins = 97
    edges = np.linspace(t[0], t[-1], n_bins + 1)
    expected = set()
    for k in range(n_bins):
        inside = np.flatnonzero((t >= edges[k]) & ((t < edges[k + 1]) | (k == n_bins - 1)))
        if inside.size == 0:
            continue
        expected |= {inside[0], inside[-1]}
        finite = inside[~np.isnan(y[inside])]
        if finite.size:
            expected |= {finite[np.argmin(y[finite])], finite[np.argmax(y[finite])]}
    keep = np.array(sorted(expected))
    t_thin, y_thin = decimate_minmax(t, y, n_bins)
    assert np.array_equal(t_thin, t[keep]) and np.array_equal(y_thin, y[keep], equal_nan=True)


def test_thinned_line_looks_the_same_as_the_full_one():
    """Rendered at the figure's pixel grid, the thinned and the full line differ in almost no pixel."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from cosim.report.plot import pixel_columns, plot_line

    t = np.linspace(0.0, 60.0, 60_001)
    y = np.sin(2.0 * t) * np.exp(-t / 20) + 0.05 * np.sign(np.sin(37.0 * t))  # chattering on a decay

    def render(thin):
        fig = Figure(figsize=(8.0, 3.0), dpi=110)
        ax = fig.add_subplot()
        if thin:
            line = plot_line(ax, t, y, n_bins=pixel_columns(fig), lw=1.0, color="k")[0]
            assert line.get_xdata().size < t.size / 5
        else:
            ax.plot(t, y, lw=1.0, color="k")
        ax.set_xlim(0, 60)
        ax.set_ylim(-1.2, 1.2)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].mean(axis=2)

    full, thin = render(False), render(True)
    differing = np.abs(full - thin) > 64  # of 255: a visible change, not antialiasing noise
    ink = (full < 128) | (thin < 128)
    assert differing.sum() < 0.01 * ink.sum(), (differing.sum(), ink.sum())


def test_units_are_typeset():
    assert typeset_unit("N2.s") == "N²·s"
    assert typeset_unit("N.m") == "N·m"
    assert typeset_unit("m/s2") == "m/s²"
    assert typeset_unit("1") == "" and typeset_unit("rad/s") == "rad/s"


# --------------------------------------------------------------------------- metric notes


def test_metric_notes_say_why_a_metric_is_missing():
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    result = {"time": t, "e_d": 0.1 * np.ones_like(t), "e_theta": np.zeros_like(t), "u": np.ones_like(t)}
    options = MetricOptions(steady_start=20.0)
    metrics = compute_metrics(result, options=options)
    notes = metric_notes(result, metrics, options=options, report={"H": [1, 2, 3, 4]})
    assert metrics["rmse_ss_e_d"] is None and metrics["t_c"] is None
    assert notes["rmse_ss_e_d"] == "steady window starts at 20 s, after the end of the run (last row at 10 s)"
    assert "|e_d| = 0.1 m > 0.02 m" in notes["t_c"] and "t = 10 s" in notes["t_c"]
    assert "no fixed-time bound" in notes["T_max"]
    assert "T_max is missing" in notes["ratio_T_max_t_c"]
    assert set(notes) == {k for k, v in metrics.items() if v is None}
    not_applicable = metric_notes(
        result,
        metrics,
        options=options,
        report={"fixed_time_bound": {"applicable": False, "reason": "Corollary 1 only"}},
    )
    assert not_applicable["T_max"].endswith(": Corollary 1 only")


# --------------------------------------------------------------------------- plot and diff


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    mock_run(root / "study" / "case" / "a")
    mock_run(root / "study" / "case" / "b", H=[-1.0, 16.0, -4.0, 0.0])
    return root


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG"), (".pdf", b"%PDF"), (".svg", b"<?xml")])
def test_plot_writes_every_format(two_runs, tmp_path, suffix, magic, capsys):
    out = tmp_path / f"p{suffix}"
    assert main(["plot", str(two_runs / "study" / "case" / "a"), "e_d", "u", "-o", str(out), "--title", "T"]) == 0
    assert out.read_bytes().startswith(magic)
    assert "e_d, u of 1 run(s)" in capsys.readouterr().out


def test_plot_dpi_and_width_set_the_pixels(two_runs, tmp_path):
    import matplotlib.image

    out = tmp_path / "p.png"
    assert main(["plot", str(two_runs / "study"), "theta", "-o", str(out), "--dpi", "50", "--width", "6"]) == 0
    assert matplotlib.image.imread(out).shape[1] == 300  # 6 in x 50 dpi; the folder of two runs: two lines


def test_plot_and_diff_bad_input_exit_2(two_runs, tmp_path, capsys):
    run = str(two_runs / "study" / "case" / "a")
    assert main(["plot", str(tmp_path / "nope")]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert main(["plot", str(tmp_path)]) == 2
    assert "holds no run" in capsys.readouterr().err
    assert main(["plot", run, "e_thta"]) == 2
    err = capsys.readouterr().err
    assert "no column 'e_thta'" in err and "closest: e_theta" in err and "timeseries.csv" in err
    assert main(["plot", run, "-o", str(tmp_path / "x.jpg")]) == 2
    assert "unknown format 'jpg'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # argparse
        main(["plot", run, "--dpi", "0"])
    assert exc.value.code == 2 and "expected a number > 0" in capsys.readouterr().err
    assert main(["diff", run, "e_d"]) == 2
    assert "expected two or more" in capsys.readouterr().err
    assert main(["diff", run, str(tmp_path / "missing/dir")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_diff_prints_the_largest_difference_on_the_same_grid(two_runs, capsys):
    a, b = two_runs / "study" / "case" / "a", two_runs / "study" / "case" / "b"
    assert main(["diff", str(a), str(b), "u", "d"]) == 0
    out = capsys.readouterr().out
    ra, rb = load_run_folder(a), load_run_folder(b)
    for column in ("u", "d"):
        delta = np.abs(rb.data[column] - ra.data[column])
        k = int(np.argmax(delta))
        line = next(line for line in out.splitlines() if line.strip().startswith(column + " "))
        value = float(re.search(r"max \|Δ\| = (\S+)", line).group(1))
        assert value == pytest.approx(delta[k], rel=1e-5) and f"t = {ra.data['time'][k]:g} s" in line
    assert "same grid (301 rows)" in out
    # a folder of runs stands for every run in it
    assert main(["diff", str(two_runs / "study"), "u"]) == 0
    assert "b - a: same grid" in capsys.readouterr().out


def test_diff_on_different_grids_interpolates_onto_the_first(tmp_path, capsys):
    mock_run(tmp_path / "fine", simulation={"start": 0.0, "stop": 0.3, "step": 0.001})
    mock_run(tmp_path / "coarse", simulation={"start": 0.0, "stop": 0.2, "step": 0.002})
    fine, coarse = load_run_folder(tmp_path / "fine"), load_run_folder(tmp_path / "coarse")
    assert main(["diff", str(tmp_path / "fine"), str(tmp_path / "coarse"), "d_ref", "-o", str(tmp_path / "o.svg")]) == 0
    out = capsys.readouterr().out
    assert "different grids" in out and "201 points in [0, 0.2] s" in out
    rows = fine.data["time"] <= 0.2
    expected = np.max(
        np.abs(np.interp(fine.data["time"][rows], coarse.data["time"], coarse.data["d_ref"]) - fine.data["d_ref"][rows])
    )
    value = float(re.search(r"d_ref\s+max \|Δ\| = (\S+)", out).group(1))
    assert value == pytest.approx(expected, rel=1e-5, abs=1e-15)
    assert (tmp_path / "o.svg").read_bytes().startswith(b"<?xml")


def test_find_run_folders_is_generic(two_runs):
    assert [p.name for p in find_run_folders(two_runs)] == ["a", "b"]
    assert find_run_folders(two_runs / "study" / "case" / "a") == [two_runs / "study" / "case" / "a"]


def test_a_running_runs_staging_folder_is_not_a_result(two_runs, tmp_path):
    """A run in progress streams into DIR/.partial-<pid>-<id>/ (timeseries.csv, metadata.json
    marked running): plot, diff and report of the parent folder leave it out."""
    import shutil

    shutil.copytree(two_runs / "study" / "case" / "a", tmp_path / "a")
    shutil.copytree(two_runs / "study" / "case" / "b", tmp_path / "b" / ".partial-4242-0")
    assert find_run_folders(tmp_path) == [tmp_path / "a"]


def test_a_folder_of_runs_without_time_series_says_so(two_runs, tmp_path, capsys):
    """A lean sweep's samples (runs/<key>/: metadata.json, summary.json, no timeseries.csv)."""
    for key in ("k1", "k2"):
        (tmp_path / "runs" / key).mkdir(parents=True)
        for name in ("metadata.json", "summary.json"):
            (tmp_path / "runs" / key / name).write_bytes((two_runs / "study" / "case" / "a" / name).read_bytes())
    assert main(["plot", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "holds no run" in err and "2 folder(s) below it hold metadata.json but no timeseries.csv" in err
    assert "--timeseries failed or all" in err


def test_a_kept_earlier_result_and_a_staging_folder_are_not_runs_of_a_folder(two_runs, tmp_path):
    """``previous/`` (the complete result a failed rerun set aside) and ``.partial-*`` (a run that
    never ended) are not the study's runs; each is still a run when asked for by name."""
    import shutil

    root = tmp_path / "study"
    shutil.copytree(two_runs / "study", root)
    cell = root / "case" / "a"
    shutil.copytree(cell, cell / "previous")
    shutil.copytree(two_runs / "study" / "case" / "b", root / "case" / "b" / ".partial-123-18f1c2f5a5df9836")
    shutil.copytree(two_runs / "study" / "case" / "b", root / "previous" / "lqr")  # a scenario named "previous"
    assert find_run_folders(root) == [cell, root / "case" / "b", root / "previous" / "lqr"]
    assert find_run_folders(cell / "previous") == [cell / "previous"]


# --------------------------------------------------------------------------- report.html


def test_run_writes_a_deterministic_offline_report(tmp_path):
    result = mock_run(tmp_path / "r1", output={"figures": True}, signal_names=("gain_norm",))
    mock_run(tmp_path / "r2", output={"figures": True}, signal_names=("gain_norm",))
    first = (tmp_path / "r1" / "report.html").read_bytes()
    assert first == (tmp_path / "r2" / "report.html").read_bytes()  # same run, same bytes
    write_report(tmp_path / "r1")
    assert (tmp_path / "r1" / "report.html").read_bytes() == first
    text = first.decode("utf-8")
    assert no_external_urls(text)
    assert text.count('<img class="figure"') == 3  # figs 1, 2, 5: this controller has no s and no w_hat
    assert "no sliding variable s" in text and "no RBF weight estimates" in text
    assert "steady window starts at 20 s, after the end of the run (last row at 0.3 s)" in text
    assert "completed" in text and "numpy" in text and result.metadata["packages"]["numpy"] in text
    assert "T_max" in text and "N²·s" in text
    assert not re.search(r"20\d\d-\d\d-\d\dT", text)  # no dates


def test_a_run_draws_its_figures_once_and_its_report_is_that_of_a_fresh_drawing(tmp_path, monkeypatch):
    """The run's PNG files and report.html share one drawing of each figure (at the scenario's
    width and dpi); `cosim report` draws them afresh and writes the same bytes."""
    import cosim.run.files

    calls = []
    real_render_run_figures = cosim.run.files.render_run_figures

    def counting_render_run_figures(*args, **kwargs):
        calls.append(kwargs)
        return real_render_run_figures(*args, **kwargs)

    monkeypatch.setattr(cosim.run.files, "render_run_figures", counting_render_run_figures)
    mock_run(tmp_path / "r", output={"figures": True, "width": 6.5, "dpi": 80}, signal_names=("gain_norm",))
    assert [(c["width"], c["dpi"]) for c in calls] == [(6.5, 80)]
    first = (tmp_path / "r" / "report.html").read_bytes()
    png = (tmp_path / "r" / "fig1_tracking_errors.png").read_bytes()
    write_report(tmp_path / "r")  # no drawing to share: drawn here from the folder's rows and options
    assert (tmp_path / "r" / "report.html").read_bytes() == first
    metrics = validate_scenario(MOCK_SCENARIO).metrics
    tolerances = (metrics.tolerance_e_d, metrics.tolerance_e_theta)
    fig = run_figures(load_run_folder(tmp_path / "r").data, label="mock", tolerances=tolerances, width=6.5, dpi=80)[0][
        2
    ]
    assert figure_bytes(fig, "png", dpi=80) == png  # a fresh figure, the bytes of the shared one


@pytest.mark.skipif(not hasattr(os, "fork") or sys.platform == "darwin", reason="no figure helper here")
def test_a_run_writes_the_same_figures_on_two_cores_on_one_and_after_its_helper_failed(tmp_path, monkeypatch):
    """Figures drawn by a forked helper and this process, all in this process, or here after the
    helper died: the same PNG files and report.html, and the run's other results all there."""
    import cosim.report.render as render

    parent, real = os.getpid(), render.render_figure
    drawn_by = tmp_path / "drawn_by.txt"

    def recording(job, renders):
        with open(drawn_by, "a") as handle:
            handle.write(f"{os.getpid()}\n")
        if os.getpid() != parent and os.environ.get("TEST_HELPER_EXIT"):
            os._exit(3)
        return real(job, renders)

    monkeypatch.setattr(render, "render_figure", recording)
    output = {"figures": True, "width": 5.0, "dpi": 40}
    folders = {}
    for case, env in (("one", {"COSIM_FIGURE_PROCESSES": "1"}), ("two", {}), ("failed", {"TEST_HELPER_EXIT": "1"})):
        for name, value in env.items():
            monkeypatch.setenv(name, value)
        drawn_by.write_text("")
        mock_run(tmp_path / case / "r", output=output)
        folders[case] = tmp_path / case / "r"
        pids = set(drawn_by.read_text().split())
        assert len(pids) == (1 if case == "one" else 2), case  # "failed": the helper started, then exited
        for name in env:
            monkeypatch.delenv(name)
    names = sorted(p.name for p in folders["one"].iterdir())
    assert "report.html" in names and "fig1_tracking_errors.png" in names and "summary.json" in names
    for case in ("two", "failed"):
        assert sorted(p.name for p in folders[case].iterdir()) == names
        for name in [n for n in names if n.endswith((".png", ".html"))] + ["summary.json"]:
            assert (folders[case] / name).read_bytes() == (folders["one"] / name).read_bytes(), (case, name)
        assert json.loads((folders[case] / "metadata.json").read_text())["write_errors"] == []


def test_failed_run_report_says_when_and_why(tmp_path):
    with pytest.raises(SimulationError):
        mock_run(tmp_path, fail_at_step=50)
    text = (tmp_path / "report.html").read_text(encoding="utf-8")
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert 'class="status failed"' in text and "simulation" in text
    assert meta["failure"]["reason"][:40].replace("'", "&#x27;") in text.replace("&quot;", '"')
    assert "Figures not drawn" in text  # [output].figures = false


def test_a_crashed_run_is_shown_as_a_failure(two_runs):
    from cosim.report.run_page import run_report_html

    run = load_run_folder(two_runs / "study" / "case" / "a")
    failure = {"stage": "simulation", "time": 0.99, "error_type": "FmuCrashed", "reason": "SIGSEGV in doStep"}
    for status in ("crashed", "timed out"):
        page = run_report_html(
            dataclasses.replace(run, metadata={**run.metadata, "status": status, "failure": failure})
        )
        assert f'<span class="status failed">{status}</span>' in page
        assert "Failed during <b>simulation</b> at t = 0.99 s: FmuCrashed: SIGSEGV in doStep" in page


def test_report_of_a_folder_of_runs(two_runs, capsys):
    assert main(["report", str(two_runs / "study")]) == 0
    text = (two_runs / "study" / "report.html").read_text(encoding="utf-8")
    assert no_external_urls(text)
    assert 'href="case/a/report.html"' in text and 'href="case/b/report.html"' in text
    assert 'id="overlay-0"' in text and 'id="metrics-0"' in text
    assert "steady window starts at 20 s" in text


def test_output_formats_dpi_and_width_from_the_scenario(tmp_path):
    import matplotlib.image

    mock_run(
        tmp_path, output={"figures": True, "formats": ["png", "svg", "pdf"], "dpi": 40, "width": 5, "report": False}
    )
    names = {p.name for p in tmp_path.iterdir()}
    assert {"fig1_tracking_errors.svg", "fig1_tracking_errors.pdf", "fig5_control_input.png"} <= names
    assert "report.html" not in names
    assert matplotlib.image.imread(tmp_path / "fig1_tracking_errors.png").shape[1] == 200
    with pytest.raises(Exception, match=r'\[output\]\.formats\[0\] = "jpg": expected one of "png", "pdf", "svg"'):
        validate_scenario({**MOCK_SCENARIO, "output": {"formats": ["jpg"]}})


def test_fig5_shows_the_bias_in_its_own_panel_and_figures_without_signals_are_left_out():
    """At ±50 N of u, the 0.4 N bias is invisible in the force panel: its own panel's scale
    resolves it. A controller without s and w_hat gets no fig. 3 and 4, a reason instead."""
    from cosim.report.run_figures import run_figures

    t = np.linspace(0.0, 10.0, 10_001)
    xi_a = 0.4 + 0.05 * np.sin(t)
    u = 50.0 * np.cos(3.0 * t)
    zeros, nans = np.zeros_like(t), np.full_like(t, np.nan)
    names = ["e_d", "e_theta", "e_d_dot", "e_theta_dot", "d", "theta", "d_dot", "theta_dot"]
    result = {"time": t, **{n: zeros for n in names}, **{n + "_ref": zeros for n in names[4:]}}
    result.update(s=nans, u=u, u_tilde=u + xi_a, xi_a=xi_a, **{f"w_hat_{i}": nans for i in range(1, 5)})
    figures = {stem: figure for stem, _, figure in run_figures(result)}
    assert "no sliding variable" in figures["fig3_sliding_variable"]
    assert "no RBF weight estimates" in figures["fig4_weight_estimates"]
    force, _difference, bias = figures["fig5_control_input"].axes
    assert force.get_ylim()[1] - force.get_ylim()[0] > 100.0
    low, high = bias.get_ylim()
    assert low <= 0.35 and high >= 0.45 and high - low < 1.0  # 0.4 N and its ±0.05 N swing readable
    drawn = [line for line in bias.get_lines() if line.get_label().startswith(r"$\xi_a$")]
    assert len(drawn) == 1 and set(drawn[0].get_ydata()) <= set(xi_a)
