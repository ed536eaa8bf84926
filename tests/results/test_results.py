"""Result writers: exact CSV round trip through fmpy and pandas, atomic files, figures."""

import json
import os

import numpy as np
import pandas as pd
import pytest
from fmpy.util import read_csv

from cosim.loop.columns import BASE_COLUMNS, STANDARD_CONTROLLER_COLUMNS
from cosim.report.run_figures import write_figures
from cosim.results.columns import column_metadata
from cosim.results.folder import FIGURE_FILES
from cosim.results.writes import atomic_open, write_json, write_timeseries_csv

COLUMNS = BASE_COLUMNS + STANDARD_CONTROLLER_COLUMNS + ("lambda_min_P",)


def _result(n=500, seed=3):
    rng = np.random.default_rng(seed)
    dtype = np.dtype([(c, np.float64) for c in COLUMNS])
    res = np.zeros(n, dtype=dtype)
    res["time"] = 0.1 + np.arange(n) * 1e-3
    for c in COLUMNS[1:]:
        # awkward doubles: tiny, huge, negative, many digits
        res[c] = rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n)
    res["w_hat_3"] = np.nan
    res["u"][:3] = [1 / 3, -0.0, 5e-324]
    return res


def test_csv_exact_round_trip_fmpy_and_pandas(tmp_path):
    res = _result()
    path = write_timeseries_csv(res, tmp_path / "timeseries.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(COLUMNS) and len(lines) == len(res) + 1
    fm = read_csv(path)
    df = pd.read_csv(path)
    assert list(fm.dtype.names) == list(COLUMNS) == list(df.columns)
    for c in COLUMNS:
        expected = res[c]
        for got in (fm[c], df[c].to_numpy()):
            assert np.array_equal(got, expected, equal_nan=True), c
            # bitwise, so -0.0 and subnormals survive too
            assert np.array_equal(
                np.asarray(got).view(np.int64)[~np.isnan(expected)], expected.view(np.int64)[~np.isnan(expected)]
            )


def test_csv_requires_time_first(tmp_path):
    res = np.zeros(2, dtype=[("d", "f8"), ("time", "f8")])
    with pytest.raises(ValueError, match="time"):
        write_timeseries_csv(res, tmp_path / "x.csv")


def test_atomic_write_keeps_old_file_on_failure(tmp_path):
    target = tmp_path / "summary.json"
    write_json(target, {"a": 1})
    with pytest.raises(RuntimeError):
        with atomic_open(target) as handle:
            handle.write('{"half": ')
            raise RuntimeError("disk full")
    assert json.loads(target.read_text()) == {"a": 1}
    assert sorted(os.listdir(tmp_path)) == ["summary.json"]  # no temporary file left


def test_atomic_write_replaces_via_os_replace(tmp_path, monkeypatch):
    calls = []
    real_replace = os.replace

    def spy(src, dst):
        calls.append((os.path.dirname(src), os.path.basename(dst)))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", spy)
    write_timeseries_csv(_result(5), tmp_path / "timeseries.csv")
    write_json(tmp_path / "metadata.json", {"x": float("nan"), "y": np.float64(2.5), "z": [np.inf]})
    assert calls == [(str(tmp_path), "timeseries.csv"), (str(tmp_path), "metadata.json")]
    assert json.loads((tmp_path / "metadata.json").read_text()) == {"x": None, "y": 2.5, "z": [None]}


def test_column_metadata_covers_every_column():
    meta = column_metadata(COLUMNS)
    assert meta["u_tilde"]["unit"] == "N" and meta["tau_dist"]["unit"] == "N.m"
    assert meta["theta_dot"]["unit"] == "rad/s"
    assert all(meta[c]["description"] for c in COLUMNS)
    assert "lambda_min_P" in meta["lambda_min_P"]["description"]


def test_figures_written_as_png(tmp_path):
    res = _result(200)
    for c in COLUMNS[1:]:
        res[c] = np.sin(res["time"] * (1 + COLUMNS.index(c)))
    res["s"] = np.nan  # a controller without s: its figure is left out, not drawn empty
    paths = write_figures(res, tmp_path, label="test")
    assert [p.name for p in paths] == [f for f in FIGURE_FILES if not f.startswith("fig3")]
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10000
    assert not [n for n in os.listdir(tmp_path) if n.endswith(".tmp")]


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_atomic_write_gives_the_mode_a_plain_open_would(tmp_path, umask):
    previous = os.umask(umask)
    try:
        plain = tmp_path / "plain.txt"
        with open(plain, "w") as handle:
            handle.write("x")
        write_json(tmp_path / "summary.json", {"a": 1})
        with atomic_open(tmp_path / "fig.png", "wb") as handle:
            handle.write(b"x")
    finally:
        os.umask(previous)
    expected = 0o666 & ~umask
    assert plain.stat().st_mode & 0o777 == expected
    for name in ("summary.json", "fig.png"):
        assert (tmp_path / name).stat().st_mode & 0o777 == expected, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png", "plain.txt", "summary.json"]


# The unit of every controller signal, derived here from the laws (not read from the code):
# u = H e + u_d + u_s is a force; phi is dimensionless, so w_hat and phi^T w_hat are forces;
# s' = sigma' = E B (force) with E B dimensionless, so s and sigma are N.s; eps_r_hat
# replaces the force gain a2 (eq. 46); P and Gamma carry B's squared norm (eq. 25, 30).
EXPECTED_SIGNAL_UNITS = {
    "s": "N.s",
    "sigma": "N.s",
    "xi_hat": "N",
    "w_hat_1": "N",
    "w_hat_2": "N",
    "w_hat_3": "N",
    "w_hat_4": "N",
    "u_n": "N",
    "u_d": "N",
    "u_s": "N",
    "u_eq": "N",
    "u_sw": "N",
    "eps_r_hat": "N",
    "gamma_norm": "|B|^2.N.s",
    "lambda_min_P": "|B|^2.s",
}


@pytest.mark.parametrize("method", ["proposed", "proposed-adaptive-bound", "state-feedback", "lqr", "smc"])
def test_every_column_of_every_controller_has_a_unit_and_a_specific_description(method):
    from controller import METHODS, PAPER_PARAMETERS, linear_model, make_controller
    from cosim.loop.columns import result_columns

    assert method in METHODS
    A, B = linear_model(**PAPER_PARAMETERS)
    options = {"H": "paper"} if method in ("proposed", "proposed-adaptive-bound", "state-feedback") else {}
    ctrl = make_controller(method, A=A, B=B, h=1e-3, options=options)
    columns = result_columns(ctrl.signal_names)  # what a run records with this controller
    assert set(ctrl.signal_info) == set(ctrl.signal_names)
    meta = column_metadata(columns, signal_info=ctrl.signal_info)
    assert list(meta) == list(columns)
    generic = "declares no unit"
    for name in columns:
        unit, description = meta[name]["unit"], meta[name]["description"]
        assert unit and unit != "1", (name, unit)  # nothing recorded is dimensionless
        assert generic not in description and len(description) > 15, (name, description)
        if name in ctrl.signal_names:
            assert unit == EXPECTED_SIGNAL_UNITS[name], (method, name, unit)
        elif name in EXPECTED_SIGNAL_UNITS:  # a standard column this controller leaves NaN
            assert unit == EXPECTED_SIGNAL_UNITS[name] and "NaN" in description, (method, name)
    # the master's own columns cannot be redefined by a controller
    assert column_metadata(["u"], signal_info={"u": ("kN", "x")})["u"]["unit"] == "N"


def test_column_metadata_without_signal_info_and_bad_signal_info():
    meta = column_metadata(["time", "w_hat_1", "sigma"])
    assert meta["w_hat_1"]["unit"] == "N"
    assert meta["sigma"] == {
        "unit": "",
        "description": "controller signal 'sigma' (its controller declares no unit or description)",
    }
    with pytest.raises(TypeError, match=r"signal_info\['sigma'\] = 'N': expected a pair of strings"):
        column_metadata(["sigma"], signal_info={"sigma": "N"})
    with pytest.raises(TypeError, match="signal_info must map"):
        column_metadata(["sigma"], signal_info=[("sigma", "N", "x")])


def test_weight_estimate_legend_is_outside_the_curves():
    """Fig. 4 style: four weight estimates filling the axes; the legend box lies outside the axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from cosim.report.run_figures import one_axis_figure

    t = np.linspace(0.0, 8.0, 801)
    curves = [(0.26 * (i + 1) / 4 * np.tanh(t / 3) + 0.01 * np.sin(5 * t), f"ŵ_{i + 1}", {}) for i in range(4)]
    fig = one_axis_figure("RBF weight estimates", t, curves, ylabel="ŵ (N)")
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    ax = fig.axes[0]
    legend = ax.get_legend().get_window_extent(canvas.get_renderer())
    assert legend.x0 >= ax.bbox.x1 or legend.y0 >= ax.bbox.y1, (legend, ax.bbox)
    assert legend.x1 <= fig.bbox.x1 + 0.5 and legend.y1 <= fig.bbox.y1 + 0.5  # and still on the figure


def test_result_files_are_fsynced_except_inside_scratch_writes(tmp_path, monkeypatch):
    from cosim.results.writes import atomic_open, durable_writes, scratch_writes

    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real_fsync(fd)))
    with atomic_open(tmp_path / "a.txt") as handle:
        handle.write("durable")
    assert len(synced) == 1 and durable_writes()
    with scratch_writes():
        assert not durable_writes()
        with atomic_open(tmp_path / "b.txt") as handle:
            handle.write("scratch")
    assert len(synced) == 1 and durable_writes()  # the block ends: durable again
    assert (tmp_path / "b.txt").read_text() == "scratch"  # still written and replaced atomically
    assert not list(tmp_path.glob(".*.tmp"))
