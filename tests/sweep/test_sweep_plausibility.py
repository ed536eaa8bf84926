"""The mapping's plausibility in a sweep: checked once, on the nominal scenario, before anything runs.

The references are :func:`cosim.run.plausibility.check_plausibility` called directly on the
nominal scenario (the record every covered sample carries), and the vendor-style FMU
with a wrong theta sign (tests/fixtures/vendor_plant), which ``cosim run`` refuses.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cosim.errors import MappingError
from cosim.sweep import prepare_sweep

ROOT = Path(__file__).resolve().parents[2]
CAMPAIGN = ROOT / "scenarios" / "robustness-s1.toml"


def _wrong_sign_sweep(vendor_fmu_path, wrong_sign_mapping, tmp_path) -> Path:
    scenario = tmp_path / "sweep.toml"
    scenario.write_text(f'''
[simulation]
stop = 0.1
step = 0.01
[plant]
fmu = "{vendor_fmu_path}"
mapping = "{wrong_sign_mapping.name}"
[controller]
method = "lqr"
[sweep]
samples = 3
[sweep.parameters]
"simulation.stop" = "choice(0.1, 0.2)"
''')
    return scenario


def test_the_campaign_checks_its_nominal_scenario_once_for_the_samples_it_covers(fmu2_path, tmp_path, monkeypatch):
    import tempfile

    from cosim.run.assemble import design_model, plant_mapping
    from cosim.run.plausibility import check_plausibility, initial_operating_point
    from cosim.scenario import load_scenario

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    prepared = prepare_sweep(
        CAMPAIGN, params=["plant.parameters.Mp=uniform(3.2, 4.9)"], samples=3, overrides=["simulation.stop=0.2"]
    )
    assert list(tmp_path.iterdir()) == []  # the check's extraction went with it: the client runs no plant
    record = prepared.plausibility
    assert record is not None and prepared.plausibility_covers == [True, True, True]
    assert record["checked"] == ["units", "linearisation"] and record["findings"] == []
    assert "nominal scenario" in record["checked_for"]
    nominal = load_scenario(CAMPAIGN, ["simulation.stop=0.2"])
    mapping = plant_mapping(nominal)
    A, B = design_model(nominal, mapping=mapping)
    direct = check_plausibility(
        fmu2_path, mapping, A, B, operating_point=initial_operating_point(nominal.plant.initial_state)
    )
    assert record["fmu_linearisation"] == direct["fmu_linearisation"]

    # a sample whose operating point differs is not covered: it checks itself, as cosim run would
    moved = prepare_sweep(CAMPAIGN, params=["plant.initial_state.theta=choice(0.34, 0.5)"], samples=4)
    thetas = [s["plant"]["initial_state"]["theta"] for s in moved.scenarios]
    assert moved.plausibility_covers == [theta == 0.34 for theta in thetas]
    off = prepare_sweep(CAMPAIGN, params=[], samples=2, overrides=['plant.plausibility="off"'])
    assert off.plausibility is None and off.plausibility_covers == [False, False]


def test_a_wrong_sign_refuses_the_campaign_before_anything_runs(vendor_fmu_path, wrong_sign_mapping, tmp_path, capsys):
    from cosim.cli.parser import main

    scenario = _wrong_sign_sweep(vendor_fmu_path, wrong_sign_mapping, tmp_path)
    with pytest.raises(MappingError, match=r"nominal scenario.*\n  - outputs\.theta"):
        prepare_sweep(scenario, params=[])
    out = tmp_path / "out"
    assert main(["sweep", str(scenario), "-o", str(out)]) == 2
    assert "outputs.theta" in capsys.readouterr().err and not out.exists()
    accepted = prepare_sweep(scenario, params=[], overrides=['plant.plausibility="warn"'])
    assert accepted.plausibility["mode"] == "warn" and "outputs.theta" in accepted.plausibility["findings"][0]
    assert all(accepted.plausibility_covers)


@pytest.mark.slow
def test_each_covered_samples_metadata_carries_the_campaigns_record(tmp_path):
    from cosim.sweep import run_sweep

    prepared = prepare_sweep(CAMPAIGN, params=["disturbance.seed=seed()"], samples=2, overrides=["simulation.stop=0.2"])
    # --timeseries all: each sample keeps its folder (a completed lean sample keeps none)
    outcome = run_sweep(prepared, tmp_path / "sweep", jobs=1, timeseries="all")
    assert outcome.exit_code == 0
    for key in prepared.keys:
        metadata = json.loads((tmp_path / "sweep" / "runs" / key / "metadata.json").read_text())
        assert metadata["plausibility"] == prepared.plausibility
        assert sorted(p.name for p in (tmp_path / "sweep" / "runs" / key).iterdir()) == [
            "metadata.json",
            "summary.json",
            "timeseries.csv",
        ]
