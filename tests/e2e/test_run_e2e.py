"""End to end: `cosim run` on our FMU with the real controller; metrics recomputed from the CSV.

The second computation of every metric here uses only pandas/numpy on timeseries.csv,
never cosim.metrics.
"""

import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy.util import read_csv

from cosim.cli.parser import main
from cosim.results.folder import FIGURE_FILES

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _independent_metrics(csv_path, *, tol_d=0.02, tol_theta=0.02, steady_start=20.0):
    df = pd.read_csv(csv_path)
    t, e_d, e_th, u = (df[c].to_numpy() for c in ("time", "e_d", "e_theta", "u"))
    h = t[1] - t[0]
    t_c = None
    for k in range(len(t) - 1, -1, -1):  # walk back from the end while inside
        if abs(e_d[k]) > tol_d or abs(e_th[k]) > tol_theta:
            t_c = t[k + 1] - t[0] if k + 1 < len(t) else None
            break
    else:
        t_c = 0.0
    ss = t >= steady_start
    applied = u[:-1]  # the final row's u is not applied
    return {
        "rmse_e_d": float(np.sqrt((e_d**2).mean())),
        "rmse_e_theta": float(np.sqrt((e_th**2).mean())),
        "rmse_ss_e_d": float(np.sqrt((e_d[ss] ** 2).mean())),
        "rmse_ss_e_theta": float(np.sqrt((e_th[ss] ** 2).mean())),
        "max_overshoot_e_theta": float(np.abs(e_th).max()),
        "t_c": t_c,
        "u_max": float(np.abs(applied).max()),
        "u_effort": float((applied**2).sum() * h),
        "chattering": float(np.abs(np.diff(applied)).mean() / h),
    }


def _check_against_csv(out, **kw):
    summary = json.loads((out / "summary.json").read_text())
    independent = _independent_metrics(out / "timeseries.csv", **kw)
    for name, value in independent.items():
        if value is None:
            assert summary[name] is None, name
        else:
            assert summary[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name
    return summary


def test_cosim_run_short_paper_s1_files(tmp_path, fmu2_path, capsys):
    out = tmp_path / "res"
    code = main(
        [
            "run",
            str(ROOT / "scenarios/paper-s1.toml"),
            "-o",
            str(out),
            "-q",
            "--set",
            "simulation.stop=8",
            "--set",
            "metrics.steady_start=4",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "rmse_ss_e_theta" in printed and "t_c" in printed
    for name in ("timeseries.csv", "metadata.json", "summary.json", *FIGURE_FILES):
        assert (out / name).is_file(), name
    traj = read_csv(out / "timeseries.csv")
    assert len(traj) == 8001 and traj.dtype.names[0] == "time"
    # the FMU started at the paper's initial state
    assert [traj[c][0] for c in ("d", "theta", "d_dot", "theta_dot")] == [0.12, 0.34, 0.23, 0.19]
    assert np.all(np.isfinite(traj["w_hat_1"])) and np.all(np.isfinite(traj["s"]))
    meta = json.loads((out / "metadata.json").read_text())
    fmu = Path(meta["fmu"]["path"])
    assert meta["fmu"]["sha256"] == hashlib.sha256(fmu.read_bytes()).hexdigest()
    assert meta["fmu"]["fmi_version"] == "2.0" and meta["fmu"]["model_name"] == "CartPendulum"
    assert meta["status"] == "completed" and meta["scenario"]["simulation"]["stop"] == 8.0
    # every column of the CSV has a unit and a description in the metadata
    assert list(meta["columns"]) == list(traj.dtype.names)
    for name, info in meta["columns"].items():
        assert info["unit"], name
        assert info["description"] and name not in ("", info["description"]), name
    assert meta["columns"]["u_d"]["unit"] == "N" and meta["columns"]["w_hat_1"]["unit"] == "N"
    _check_against_csv(out, steady_start=4.0)


def _run_full(tmp_path, name):
    """The shipped scenario as it is, but for its figures (test_cosim_run_short_paper_s1_files
    checks them; drawing them was a third of each run)."""
    out = tmp_path / name
    args = ["run", str(ROOT / f"scenarios/{name}.toml"), "-o", str(out), "-q", "--set", "output.figures=false"]
    assert main(args) == 0
    return out


def test_paper_s1_lmi_acceptance(tmp_path, fmu2_path):
    out = _run_full(tmp_path, "paper-s1")
    summary = _check_against_csv(out)
    assert summary["t_c"] is not None and summary["t_c"] <= 10.0
    assert summary["rmse_ss_e_theta"] <= 0.01


def test_paper_s2_lmi_acceptance(tmp_path, fmu2_path):
    out = _run_full(tmp_path, "paper-s2")
    summary = _check_against_csv(out)
    assert summary["t_c"] is not None and summary["t_c"] <= 10.0
    assert summary["rmse_ss_e_theta"] <= 2e-3
    assert json.loads((out / "metadata.json").read_text())["seeds"] == {"disturbance": 20250245}


def test_paper_s1_paper_gains_settles_between_30_and_60_s(tmp_path, fmu2_path):
    out = _run_full(tmp_path, "paper-s1-paper-gains")
    _check_against_csv(out)
    t_c = _independent_metrics(out / "timeseries.csv", tol_d=0.01, tol_theta=0.01)["t_c"]
    assert t_c is not None and 30.0 <= t_c <= 60.0


def test_cosim_run_failing_midway_keeps_rows_exit_code_3(tmp_path, fmu2_path, capsys):
    """A destabilising actuator fault (u_tilde = u + 1e5 e_d) makes the FMU's doStep fail."""
    out = tmp_path / "fail"
    code = main(
        [
            "run",
            str(ROOT / "scenarios/paper-s1.toml"),
            "-o",
            str(out),
            "-q",
            "--set",
            "simulation.stop=6",
            "--set",
            "actuator_fault.error_gains=[1e5, 0, 0, 0]",
        ]
    )
    assert code == 3
    err = capsys.readouterr().err
    assert "doStep" in err and "what was recorded is in" in err
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "failed" and meta["failure"]["error_type"] == "SimulationError"
    t_fail = meta["failure"]["time"]
    assert 0.0 < t_fail < 6.0 and f"t = {t_fail}" in meta["failure"]["reason"]
    df = pd.read_csv(out / "timeseries.csv")
    assert len(df) == meta["rows"] and df["time"].iloc[-1] == t_fail
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"
