"""`cosim run` with the design model from the FMU (linearize) or from given matrices, end to end.

The references are plant.md's analytic linearisation, computed here by
tests/fixtures/vendor_plant/reference.py from its formulas (never by the code under test).
"""

import json
from pathlib import Path

import numpy as np
import pandas as pd
from vendor_plant.reference import Physics, analytic_linearisation

from cosim.cli.parser import main

ROOT = Path(__file__).resolve().parents[2]
PAPER_S1 = str(ROOT / "scenarios" / "paper-s1.toml")
SHORT = ["-q", "--set", "simulation.stop=2", "--set", "output.figures=false"]


def _toml_array(values) -> str:
    return "[" + ", ".join(_toml_array(v) if np.ndim(v) else repr(float(v)) for v in values) + "]"


def _run(out: Path, *overrides: str) -> dict:
    args = ["run", PAPER_S1, "-o", str(out), *SHORT]
    for item in overrides:
        args += ["--set", item]
    assert main(args) == 0
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "completed" and meta["rows"] == 2001
    df = pd.read_csv(out / "timeseries.csv")
    assert len(df) == 2001 and np.all(np.isfinite(df[["d", "theta", "u", "s"]].to_numpy()))
    return meta


def _closed_loop_poles_match(meta, A, B):
    """The controller was designed on (A, B): the poles it reports are eig(A + B H) of its H."""
    report = meta["controller"]["report"]
    H = np.asarray(report["H"])
    expected = np.sort_complex(np.linalg.eigvals(A + np.outer(B, H)))
    reported = np.sort_complex(np.array([complex(re, im) for re, im in report["poles_A_plus_BH"]]))
    np.testing.assert_allclose(reported, expected, rtol=1e-9, atol=1e-9)


def test_cosim_run_design_by_linearising_the_fmu(tmp_path, fmu2_path):
    meta = _run(tmp_path / "lin", 'design.source="linearize"')
    A_ref, B_ref = analytic_linearisation(Physics(g=9.8))  # paper-s1's plant has g = 9.8
    A, B = np.asarray(meta["design_model"]["A"]), np.asarray(meta["design_model"]["B"])
    # central differences of the FMU's derivatives: exact up to truncation and rounding
    np.testing.assert_allclose(A, A_ref, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(B, B_ref, rtol=1e-6, atol=1e-9)
    _closed_loop_poles_match(meta, A_ref, B_ref)


def test_cosim_run_design_from_given_matrices(tmp_path, fmu2_path):
    # The model of a heavier cart (Mc = 25 kg) than the plant's 18.04 kg: the design
    # must come from these matrices, not from the plant's or [design.parameters]' physics.
    A_given, B_given = analytic_linearisation(Physics(Mc=25.0, g=9.8))
    A_plant, _ = analytic_linearisation(Physics(g=9.8))
    assert np.abs(A_given - A_plant).max() > 1e-2
    meta = _run(
        tmp_path / "mat",
        'design.source="matrices"',
        f"design.A={_toml_array(A_given)}",
        f"design.B={_toml_array(B_given)}",
    )
    assert np.array_equal(np.asarray(meta["design_model"]["A"]), A_given)
    assert np.array_equal(np.asarray(meta["design_model"]["B"]), B_given)
    _closed_loop_poles_match(meta, A_given, B_given)
