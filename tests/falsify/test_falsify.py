"""cosim falsify on the faulty test FMU (tests/fixtures/faults) in open loop: a violation that
exists, a requirement that holds everywhere, a crashing evaluation, trials, resume after kill -9.

The plant in open loop with a constant force u from rest at d(0) = 0.1 m is a double
integrator: d(t) = 0.1 + u t^2 / 2 (the FMU steps the exact solution). Over a 1 s run and
u >= 0 the largest |d| is the last row's, 0.1 + u / 2, so by hand

* ``always (abs(d) <= 0.4)`` has robustness 0.4 - (0.1 + u/2): violated for u > 0.6;
* ``always (abs(d) <= 0.3)``: 0.2 - u/2, violated for u > 0.4;
* ``always (abs(d) <= 1)``: 0.9 - u/2 >= 0.4 on the box u in [0, 1]: never violated.

The random search's point i of trial t is ``default_rng(SeedSequence(seed + t, spawn_key=(i,)))
.random(d)``, drawn here independently to predict when each trial falsifies.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[2]


def cosim(*args: str) -> subprocess.CompletedProcess:
    """``cosim ARGS`` in this process (the entry point ``python -m cosim`` calls)."""
    from cosim.cli.parser import main

    out, err = io.StringIO(), io.StringIO()
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGTERM, signal.SIGHUP)}
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(args))
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    return subprocess.CompletedProcess(["cosim", *args], code, out.getvalue(), err.getvalue())


@pytest.fixture
def open_loop(faulty_fmu_path, faulty_scenario, tmp_path):
    """The faulty plant's scenario in open loop (u = 0), 1 s at h = 0.01 s, with three requirements."""
    path = faulty_scenario(faulty_fmu_path, stop=1.0, step=0.01)
    text = path.read_text()
    text = text.replace('method = "lqr"\nQ = [1.0, 1.0, 1.0, 1.0]\nR = 1.0', 'method = "open-loop"\nu = 0.0')
    assert 'method = "open-loop"' in text
    text += (
        "\n[requirements]\n"
        'stays = "always (abs(d) <= 0.4)"\n'
        'tight = "always (abs(d) <= 0.3)"\n'
        'loose = "always (abs(d) <= 1)"\n'
    )
    path.write_text(text)
    return path


def random_u(seed: int, i: int) -> float:
    return float(np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,))).random(1)[0])


# --------------------------------------------------------------------------- no simulation


def test_the_optimisers_are_deterministic_and_cmaes_keeps_its_own_random_state():
    from cosim.falsify.search import CmaEs, RandomSearch, default_population

    search = RandomSearch(2, seed=7, population=3)
    first, second = search.ask(), search.ask()
    assert [p.tolist() for p in first + second] == [
        np.random.default_rng(np.random.SeedSequence(7, spawn_key=(i,))).random(2).tolist() for i in range(6)
    ]

    def run(disturb: bool) -> list[list[float]]:
        es, asked = CmaEs(2, seed=3, population=6), []
        for _ in range(3):
            points = es.ask()
            asked += [p.tolist() for p in points]
            if disturb:
                np.random.seed(99)  # anything else in the process using numpy's global generator
                np.random.rand(5)
            es.tell(points, [float(np.sum((p - 0.2) ** 2)) for p in points])
        return asked

    assert run(False) == run(True)
    assert all(0.0 <= x <= 1.0 for point in run(False) for x in point)
    assert [CmaEs(d, 0).population for d in (1, 2, 3, 6)] == [default_population("cmaes", d) for d in (1, 2, 3, 6)]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            ["--param", "controller.u=normal(0.5, 0.1)", "--requirement", "stays"],
            "a falsification searches a box; give every key as uniform(a, b)",
        ),
        (
            ["--param", "controller.uu=uniform(0, 1)", "--requirement", "stays"],
            "--param controller.uu: no such scenario key",
        ),
        (
            ["--param", "controller.u=uniform(0, 1)", "--requirement", "stay"],
            "no such requirement; the scenario has stays, tight, loose; closest match: stays",
        ),
        (
            ["--param", "controller.u=uniform(0, 1)"],
            "--requirement: the scenario has 3; name one of stays, tight, loose",
        ),
        (
            ["--param", "plant.parameters.fault_mode=uniform(0, 99)", "--requirement", "stays"],
            "the box's lowest corner (plant.parameters.fault_mode = 0.0) would be refused",
        ),
    ],
)
def test_bad_input_is_refused_before_anything_runs(open_loop, tmp_path, extra, message):
    out = tmp_path / "search"
    result = cosim("falsify", str(open_loop), "-o", str(out), *extra)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert not out.exists()


# --------------------------------------------------------------------------- searches


@pytest.mark.slow
def test_cmaes_finds_the_violation_and_the_counterexample_replays_to_the_same_robustness(open_loop, tmp_path):
    out = tmp_path / "search"
    args = ["falsify", str(open_loop), "-o", str(out), "--param", "controller.u=uniform(0, 1)"]
    result = cosim(*args, "--requirement", "stays", "--budget", "40", "--seed", "4", "-q")
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "falsification.json").read_text())
    (trial,) = report["trials"]
    assert trial["falsified"] is True and report["arch_comp"]["falsified"] == 1
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == trial["simulations"] <= 40
    u = summary["controller.u"].to_numpy()
    np.testing.assert_allclose(summary["requirement.stays.robustness"], 0.4 - (0.1 + u / 2), atol=1e-12)
    # it stopped at the first violation: every evaluation before it met the requirement
    assert list(summary["requirement.stays.verdict"]) == ["met"] * (len(summary) - 1) + ["violated"]
    assert trial["least"]["parameters"]["controller.u"] > 0.6
    counterexample = out / trial["scenario_file"]
    assert counterexample.name == "trial-0-counterexample.toml"
    replay = cosim("run", str(counterexample), "-o", str(tmp_path / "replay"), "-q", "--no-isolation")
    assert replay.returncode == 0, replay.stderr
    replayed = json.loads((tmp_path / "replay" / "summary.json").read_text())["requirements"]["stays"]
    assert replayed["robustness"] == trial["least_robustness"] and replayed["verdict"] == "violated"
    page = (out / "report.html").read_text()
    assert "Falsification of stays" in page and "falsify-search" in page and "trial-0-counterexample.toml" in page
    # the same command again replays the search from the journal: no simulation, the same result
    again = cosim(*args, "--requirement", "stays", "--budget", "40", "--seed", "4", "-q")
    assert again.returncode == 0 and "(0 simulations run now)" in again.stdout
    assert json.loads((out / "falsification.json").read_text())["trials"] == report["trials"]
    # another search into the same folder is refused
    other = cosim(*args, "--requirement", "stays", "--seed", "5", "-q")
    assert other.returncode == 2 and "holds a falsification of a different campaign" in other.stderr
    # cosim report cannot redraw the page (the folder does not hold the search): it says what can
    redraw = cosim("report", str(out))
    assert redraw.returncode == 2 and "run the same cosim falsify command into it again" in redraw.stderr


@pytest.mark.slow
def test_random_trials_give_arch_comp_figures_as_predicted_from_the_seeds(open_loop, tmp_path):
    out = tmp_path / "trials"
    budget, trials = 6, 3
    result = cosim(
        "falsify",
        str(open_loop),
        "-o",
        str(out),
        "--param",
        "controller.u=uniform(0, 1)",
        "--requirement",
        "tight",
        "--optimizer",
        "random",
        "--population",
        "2",
        "--budget",
        str(budget),
        "--trials",
        str(trials),
        "--seed",
        "10",
        "--jobs",
        "2",
        "-q",
    )
    assert result.returncode == 0, result.stderr
    needed = []
    for t in range(trials):  # tight is violated for u > 0.4
        first = next((i for i in range(budget) if random_u(10 + t, i) > 0.4), None)
        needed.append(None if first is None else first + 1)
    falsified = [n for n in needed if n is not None]
    report = json.loads((out / "falsification.json").read_text())
    assert [t["falsified"] for t in report["trials"]] == [n is not None for n in needed]
    assert [t["simulations"] for t in report["trials"]] == [budget if n is None else n for n in needed]
    arch = report["arch_comp"]
    assert (arch["trials"], arch["falsified"]) == (trials, len(falsified))
    assert arch["mean_simulations"] == pytest.approx(statistics.fmean(falsified))
    assert arch["median_simulations"] == statistics.median(falsified)
    assert f"ARCH-COMP: {len(falsified)} of {trials} trials falsified" in result.stdout


@pytest.mark.slow
def test_a_requirement_that_holds_is_not_falsified_and_a_crash_is_a_recorded_evaluation(open_loop, tmp_path):
    out = tmp_path / "robust"
    result = cosim(
        "falsify",
        str(open_loop),
        "-o",
        str(out),
        "--param",
        "plant.parameters.fault_time=uniform(0.3, 1.7)",
        "--set",
        "plant.parameters.fault_mode=1",  # SIGSEGV in the doStep that reaches fault_time
        "--requirement",
        "loose",
        "--optimizer",
        "random",
        "--population",
        "4",
        "--budget",
        "4",
        "--seed",
        "2",
        "-q",
    )
    assert result.returncode == 0, result.stderr
    fault_times = [0.3 + 1.4 * random_u(2, i) for i in range(4)]
    crashes = [f <= 1.0 for f in fault_times]
    assert any(crashes) and not all(crashes), fault_times  # the seed gives both kinds
    (trial,) = json.loads((out / "falsification.json").read_text())["trials"]
    assert trial["falsified"] is False and trial["simulations"] == 4
    assert trial["failed_evaluations"] == sum(crashes)
    assert trial["least_robustness"] == pytest.approx(0.9, abs=1e-12)  # u = 0: d stays 0.1
    summary = pd.read_csv(out / "summary.csv")
    np.testing.assert_allclose(summary["plant.parameters.fault_time"], fault_times, rtol=1e-15)
    assert list(summary["failure_kind"].fillna("")) == ["crash" if c else "" for c in crashes]
    assert list(summary["requirement.loose.verdict"]) == ["not judged" if c else "met" for c in crashes]
    for key in summary.loc[summary["failure_kind"] == "crash", "key"]:  # the run folder of the dead child says so
        judged = json.loads((out / "runs" / key / "summary.json").read_text())["requirements"]["loose"]
        assert judged["verdict"] == "not judged" and "did not complete (crashed)" in judged["note"]
    assert trial["scenario_file"] == "scenarios/trial-0-least-robust.toml"


@pytest.mark.slow
def test_kill_9_then_the_same_command_runs_only_the_missing_evaluations(open_loop, tmp_path):
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "resumed"
    args = [
        "falsify",
        str(open_loop),
        "-o",
        str(out),
        "--param",
        "controller.u=uniform(0, 1)",
        "--requirement",
        "loose",
        "--optimizer",
        "cmaes",
        "--population",
        "2",
        "--budget",
        "6",
        "--set",
        "plant.parameters.fault_mode=11",  # slow: 15 ms of wall time per step, about 1.5 s an evaluation
        "--set",
        "plant.parameters.fault_time=0.0",
        "--set",
        "plant.parameters.slow_ms=15.0",
        "-q",
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim", *args], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    journal = out / "journal.jsonl"
    descendants: dict[int, object] = {}
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline:
            for child in psutil.Process(proc.pid).children(recursive=True):
                descendants[child.pid] = child
            if journal.exists() and len(journal.read_text().splitlines()) >= 3:
                break
            time.sleep(0.2)
        else:
            pytest.fail("the falsification did not finish three evaluations in time")
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for child in descendants.values():  # the workers (and their children) this test started
            try:
                child.kill()
            except psutil.Error:
                pass
    done = [json.loads(line)["key"] for line in journal.read_text().splitlines() if line.strip().endswith("}")]
    assert 3 <= len(done) < 6
    result = cosim(*args)
    assert result.returncode == 0, result.stderr
    assert f"({6 - len(done)} simulations run now)" in result.stdout
    keys = [json.loads(line)["key"] for line in journal.read_text().splitlines()]
    assert len(keys) == len(set(keys)) == 6  # each evaluation journaled once
    summary = pd.read_csv(out / "summary.csv")
    assert set(done) <= set(summary["key"])  # the search replayed the points it had run
    np.testing.assert_allclose(
        summary["requirement.loose.robustness"], 0.9 - summary["controller.u"].to_numpy() / 2, atol=1e-12
    )
