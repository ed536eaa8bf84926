"""cosim sweep without running samples: distributions, designs from (seed, i), Sobol wiring, bad input.

The Sobol indices are checked against closed forms: a linear model (S1 = ST =
a_k^2 / sum a^2) and the Ishigami function (Saltelli et al. 2008, a = 7, b = 0.1).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cosim.cli.parser import main
from cosim.errors import ScenarioError
from cosim.sweep import build_spec, make_samples, parse_distribution
from cosim.sweep.report import format_robustness, robustness_table, sobol_indices
from cosim.sweep.sampling import design_points

ROOT = Path(__file__).resolve().parents[2]


def spec_of(params, *, design="random", samples=8, seed=11):
    return build_spec(None, params=params, samples=samples, design=design, seed=seed, source="test")


PARAMS = [
    "plant.parameters.Mc=uniform(14.432, 21.648)",
    "controller.mu=normal(1.0, 0.1)",
    "plant.parameters.n=choice(1, 2, 3)",
    "disturbance.seed=seed()",
]


@pytest.mark.parametrize("design", ["random", "sobol"])
def test_samples_depend_on_seed_and_index_and_2n_keeps_the_first_n(design):
    short = make_samples(spec_of(PARAMS, design=design, samples=8))
    long = make_samples(spec_of(PARAMS, design=design, samples=16))
    assert len(long) == 2 * len(short)
    assert [s.values for s in long[: len(short)]] == [s.values for s in short]
    again = make_samples(spec_of(PARAMS, design=design, samples=8))
    assert [s.values for s in again] == [s.values for s in short]
    other = make_samples(spec_of(PARAMS, design=design, samples=8, seed=12))
    assert [s.values for s in other] != [s.values for s in short]


def test_random_sample_i_is_numpy_seedsequence_spawn_key_i():
    spec = spec_of(["a.x=uniform(2, 4)", "a.y=uniform(0, 1)"], samples=5, seed=2025)
    for sample in make_samples(spec):
        u = np.random.default_rng(np.random.SeedSequence(2025, spawn_key=(sample.index,))).random(2)
        assert sample.values == {"a.x": 2 + 2 * u[0], "a.y": u[1]}


@pytest.mark.parametrize("design", ["random", "lhs", "sobol", "grid"])
def test_every_sample_gets_its_own_seed_from_seed_and_index(design):
    """A ``seed()`` key is a random-stream seed per sample: the j-th such key of sample i is
    the first 32-bit word of numpy's ``SeedSequence(seed, spawn_key=(i, 1, j))``. The keys
    of one sample, and one key over the samples, all differ (8 to 32 samples, 3 keys each:
    at most 96 draws from 2^32 values, a repeat has odds near 1e-6)."""
    keys = ["disturbance.seed", "hardware.sensors.seed", "plant.parameters.seed"]
    params = ["a.x=[0.5, 1.5]", f"{keys[0]}=seed()", "a.y=[1, 2, 3, 4]", f"{keys[1]}=seed()", f"{keys[2]}=seed()"]
    samples = make_samples(spec_of(params, design=design, samples=8, seed=2025))
    assert len(samples) >= 8
    for sample in samples:
        words = [
            int(np.random.SeedSequence(2025, spawn_key=(sample.index, 1, j)).generate_state(1, np.uint32)[0])
            for j in range(3)
        ]
        assert [sample.values[key] for key in keys] == words
        assert all(isinstance(w, int) and 0 <= w < 2**32 for w in words)
        assert len(set(words)) == 3
    seeds = [s.values[keys[0]] for s in samples]
    assert len(set(seeds)) == len(samples)


@pytest.mark.parametrize("design", ["lhs", "sobol"])
def test_lhs_and_sobol_points_come_from_scipys_engines_seeded_by_the_campaign_seed(design):
    """As the sampling docstring says: ``lhs`` is scipy's ``LatinHypercube(d)`` and ``sobol``'s
    base points are scipy's scrambled ``Sobol(2 d)``, each seeded by
    ``default_rng(SeedSequence(seed))``; base point j = (A_j, B_j) gives the group
    A_j, AB_j^1 .. AB_j^d (A_j with coordinate k from B_j), B_j. Another seed, other points.
    A sample's ``u`` is its design point."""
    from scipy.stats import qmc

    params = ["a.x=uniform(0, 1)", "a.y=uniform(0, 1)"]
    points = design_points(spec_of(params, design=design, samples=8, seed=7))
    if design == "lhs":
        expected = qmc.LatinHypercube(d=2, seed=np.random.default_rng(np.random.SeedSequence(7))).random(8)
    else:
        base = qmc.Sobol(d=4, scramble=True, seed=np.random.default_rng(np.random.SeedSequence(7))).random(8)
        expected = np.array([row for p in base for row in ([p[0], p[1]], [p[2], p[1]], [p[0], p[3]], [p[2], p[3]])])
    np.testing.assert_array_equal(points, expected)
    other = design_points(spec_of(params, design=design, samples=8, seed=8))
    assert not np.any(np.isclose(points, other, rtol=0, atol=1e-12))
    assert [s.u for s in make_samples(spec_of(params, design=design, samples=8, seed=7))] == [
        tuple(row) for row in points.tolist()
    ]


def test_distributions_map_the_unit_interval_as_documented():
    assert parse_distribution("uniform(1, 3)", key="k").value(0.25) == 1.5
    normal = parse_distribution("normal(2, 0.5)", key="k")
    assert normal.value(0.5) == 2.0
    assert math.isclose(normal.value(0.8413447460685429), 2.5, rel_tol=1e-12)
    choice = parse_distribution("[4, 5, 6]", key="k")
    assert [choice.value(u) for u in (0.0, 0.33, 0.34, 0.99)] == [4, 4, 5, 6]
    assert isinstance(choice.value(0.5), int)


def test_random_values_follow_their_distribution():
    spec = spec_of(["a.u=uniform(-1, 1)", "a.n=normal(3, 2)", "a.c=choice(0, 1)"], samples=4000, seed=5)
    frame = pd.DataFrame([s.values for s in make_samples(spec)])
    assert abs(frame["a.u"].mean()) < 0.05 and frame["a.u"].between(-1, 1).all()
    assert abs(frame["a.n"].mean() - 3) < 0.15 and abs(frame["a.n"].std() - 2) < 0.1
    assert abs(frame["a.c"].mean() - 0.5) < 0.05


def test_lhs_has_one_point_per_stratum_and_grid_is_the_product():
    points = design_points(spec_of(["a.x=uniform(0,1)", "a.y=uniform(0,1)"], design="lhs", samples=10))
    for column in points.T:
        assert sorted(np.floor(column * 10).astype(int)) == list(range(10))
    grid = make_samples(spec_of(["a.x=[1, 2]", "a.y=['p', 'q', 'r']", "a.s=seed()"], design="grid"))
    assert [(s.values["a.x"], s.values["a.y"]) for s in grid] == [(x, y) for x in (1, 2) for y in "pqr"]


@pytest.mark.parametrize(
    "text",
    ["uniform(1)", "uniform(3, 1)", "normal(0, -1)", "gauss(0, 1)", "uniform(a, b", "choice()", "[1, 2", "seed(3)"],
)
def test_a_dist_that_does_not_parse_is_refused(text):
    with pytest.raises(ScenarioError, match="k"):
        parse_distribution(text, key="k")


def _sobol_frame(spec, model):
    points = design_points(spec)
    frame = pd.DataFrame({"index": range(len(points)), "key": "k", "status": "completed"})
    frame["y"] = model(points)
    return frame


def test_sobol_indices_of_a_linear_model_match_the_closed_form():
    a = np.array([1.0, 2.0, 3.0])
    spec = spec_of(["p.x1=uniform(0,1)", "p.x2=uniform(0,1)", "p.x3=uniform(0,1)"], design="sobol", samples=2048)
    indices = sobol_indices(_sobol_frame(spec, lambda u: u @ a), spec, metrics=("y",))
    expected = a**2 / np.sum(a**2)  # Var(a_k x_k) = a_k^2 / 12, no interactions
    np.testing.assert_allclose(indices["S1"], expected, atol=0.02)
    np.testing.assert_allclose(indices["ST"], expected, atol=0.02)


def test_sobol_indices_of_the_ishigami_function_match_the_closed_form():
    a, b = 7.0, 0.1
    spec = spec_of(["p.x1=uniform(0,1)", "p.x2=uniform(0,1)", "p.x3=uniform(0,1)"], design="sobol", samples=4096)

    def ishigami(u):
        x = np.pi * (2 * u - 1)
        return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])

    v1 = 0.5 * (1 + b * np.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * np.pi**8 * (1 / 18 - 1 / 50)
    var = v1 + v2 + v13
    indices = sobol_indices(_sobol_frame(spec, ishigami), spec, metrics=("y",))
    np.testing.assert_allclose(indices["S1"], [v1 / var, v2 / var, 0.0], atol=0.03)
    np.testing.assert_allclose(indices["ST"], [(v1 + v13) / var, v2 / var, v13 / var], atol=0.03)


def test_robustness_table_counts_and_percentiles():
    spec = spec_of(["p.x=uniform(0, 1)"], samples=5)
    frame = pd.DataFrame(
        {
            "index": range(5),
            "key": list("abcde"),
            "p.x": [0.1, 0.2, 0.3, 0.4, 0.5],
            "status": ["completed", "completed", "completed", "failed", "completed"],
            "t_c": [1.0, 3.0, 2.0, np.nan, np.nan],
        }
    )
    table = robustness_table(frame, spec)
    assert (table["converged"], table["failed"], table["share_converged"]) == (3, 1, 0.6)
    assert table["t_c_p50"] == 2.0 and math.isclose(table["t_c_p90"], 2.8)
    assert table["worst"]["index"] == 4 and table["worst"]["t_c"] is None  # completed, never converged


def test_robustness_table_gives_t_floor_and_t_c_over_t_floor():
    """Converged samples 0, 1, 2 have t_c / t_floor = 1.25, 3.75, 2.5 (t_floor 0.8 s): p50 = 2.5,
    p90 = 2.5 + 0.8 (3.75 - 2.5) = 3.5 (linear interpolation); sample 3 failed, 4 never converged."""
    spec = spec_of(["p.x=uniform(0, 1)"], samples=5)
    t_c = [1.0, 3.0, 2.0, np.nan, np.nan]
    frame = pd.DataFrame(
        {
            "index": range(5),
            "key": list("abcde"),
            "p.x": [0.1, 0.2, 0.3, 0.4, 0.5],
            "status": ["completed", "completed", "completed", "failed", "completed"],
            "t_c": t_c,
            "t_floor": [0.8, 0.8, 0.8, np.nan, 0.8],
            "ratio_t_c_t_floor": [v / 0.8 for v in t_c],
        }
    )
    table = robustness_table(frame, spec)
    assert table["t_floor_min"] == table["t_floor_max"] == 0.8
    assert math.isclose(table["t_c_over_t_floor_p50"], 2.5) and math.isclose(table["t_c_over_t_floor_p90"], 3.5)
    text = format_robustness(table)
    assert "| 0.8 s | 2.5 | 3.5 |" in text
    without = robustness_table(frame.drop(columns=["t_floor", "ratio_t_c_t_floor"]), spec)
    assert without["t_floor_min"] is None and without["t_c_over_t_floor_p99"] is None
    assert "| n/a | n/a | n/a | n/a |" in format_robustness(without)


# ------------------------------------------------------------------ bad input: exit 2, nothing run


@pytest.fixture
def sweep_scenario(faulty_fmu_path, faulty_scenario):
    return faulty_scenario(faulty_fmu_path, stop=0.2, step=0.01)


@pytest.mark.parametrize(
    "param, message",
    [
        ("controller.R2=uniform(0.5, 2)", "closest matches: controller.R"),
        ("plant.parameters.fault_tim=uniform(0.5, 2)", "closest matches: fault_time"),
        ("controller.R=unifrom(0.5, 2)", "does not parse"),
        ("plant.parameters.fault_mode=choice(0, 99)", "max = 14"),
        ("simulation.step=uniform(-0.02, -0.01)", "simulation.step"),
        ("plant.parameters.fault_mode=uniform(0, 1)", "Integer"),
    ],
)
def test_bad_input_exits_2_and_runs_nothing(sweep_scenario, tmp_path, capsys, param, message):
    out = tmp_path / "sweep"
    code = main(["sweep", str(sweep_scenario), "-o", str(out), "--param", param, "--samples", "4", "-q"])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_a_scheduler_that_does_not_answer_exits_2_within_the_connect_timeout(
    sweep_scenario, tmp_path, capsys, monkeypatch
):
    import time

    import cosim.sweep.engine

    monkeypatch.setattr(cosim.sweep.engine, "CONNECT_TIMEOUT_S", 2.0)  # 10 s in use; the same wait
    out = tmp_path / "sweep"
    start = time.monotonic()
    code = main(
        [
            "sweep",
            str(sweep_scenario),
            "-o",
            str(out),
            "--param",
            "controller.R=uniform(0.5, 2)",
            "--samples",
            "2",
            "--scheduler",
            "tcp://127.0.0.1:9",
            "-q",
        ]
    )
    assert code == 2 and time.monotonic() - start < 30
    assert "no Dask scheduler answered within 2 s" in capsys.readouterr().err
    assert not out.exists()


def test_a_dir_of_another_campaign_is_refused_with_what_differs(sweep_scenario, tmp_path, capsys):
    from cosim.sweep import prepare_sweep
    from cosim.sweep.campaign import sweep_document
    from cosim.sweep.store import SweepDirError, SweepStore

    first = prepare_sweep(sweep_scenario, params=["controller.R=uniform(0.5, 2)"], samples=2, seed=1)
    SweepStore(tmp_path / "d").open(sweep_document(first, package_versions={}))
    second = prepare_sweep(sweep_scenario, params=["controller.R=uniform(0.5, 3)"], samples=2, seed=1)
    with pytest.raises(SweepDirError, match=r"parameters.*uniform\(0.5, 2.0\).*uniform\(0.5, 3.0\)"):
        SweepStore(tmp_path / "d").open(sweep_document(second, package_versions={}))
    longer = prepare_sweep(sweep_scenario, params=["controller.R=uniform(0.5, 2)"], samples=4, seed=1)
    SweepStore(tmp_path / "d").open(sweep_document(longer, package_versions={}))  # 2N extends N: accepted
    assert longer.keys[:2] == first.keys


def test_a_sample_of_the_shipped_campaign_takes_the_compiled_loop_in_its_child(tmp_path, fmu2_path):
    # the sample's observers (progress heartbeat, stepping clock) all have a compiled form:
    # one without it would send every sample of a campaign to the Python loop
    import json

    from cosim.runner import Runner
    from cosim.scenario import load_scenario
    from cosim.sweep.engine import SAMPLE_HANDLER

    scenario = load_scenario(ROOT / "scenarios" / "robustness-s1.toml", ["simulation.stop=0.2"])
    with Runner() as runner:
        result = runner.run(SAMPLE_HANDLER, {"scenario": scenario.to_dict(), "out_dir": str(tmp_path / "run")})
    assert result.ok, result.failure
    assert result.value["status"] == "completed" and result.value["timing"]["stepping_s"] > 0
    metadata = json.loads((tmp_path / "run" / "metadata.json").read_text())
    assert metadata["master_loop"] == "compiled"


def test_a_controller_option_left_at_its_default_can_be_swept(fmu2_path):
    # the issue's own example, controller.mu: robustness-s1.toml does not set it
    from cosim.sweep import prepare_sweep

    prepared = prepare_sweep(
        ROOT / "scenarios" / "robustness-s1.toml", params=["controller.mu=uniform(3, 9)"], samples=3
    )
    values = [scenario["controller"]["mu"] for scenario in prepared.scenarios]
    assert [sample.values["controller.mu"] for sample in prepared.samples] == values
    assert all(3 <= v <= 9 for v in values) and len(set(values)) == 3
    with pytest.raises(ScenarioError, match=r"controller\.mu0?"):  # a misspelt option: the closest ones
        prepare_sweep(ROOT / "scenarios" / "robustness-s1.toml", params=["controller.muu=uniform(3, 9)"], samples=3)


def test_the_local_cluster_serves_no_http_on_8787_nor_beyond_loopback():
    # a second sweep on the machine (or anything on 8787) once cost every sweep a warning
    # and an HTTP port open on all interfaces
    import socket
    import warnings

    from cosim.sweep.engine import close_client, open_client

    holder = socket.socket()
    holder.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        holder.bind(("0.0.0.0", 8787))
        holder.listen()
    except OSError:
        pass  # taken already: the same situation
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            client = open_client(jobs=1, scheduler=None)
            try:
                sockets = client.cluster.scheduler.http_server._sockets.values()
                hosts = {sock.getsockname()[0] for sock in sockets}
            finally:
                close_client(client)
    finally:
        holder.close()
    assert hosts == {"127.0.0.1"}
    assert not [w for w in caught if "8787" in str(w.message)]


@pytest.mark.parametrize("workers", [1, 2, 3, 8])
def test_batches_cover_every_sample_shrink_to_single_samples_and_stay_single_for_small_campaigns(workers):
    from cosim.sweep.engine import LARGEST_BATCH, plan_batches

    assert plan_batches(0, workers) == []
    assert plan_batches(4 * workers - 1, workers) == [1] * (4 * workers - 1)  # under 4 per worker: as before
    for n in range(1, 400, 7):
        sizes = plan_batches(n, workers)
        assert sum(sizes) == n
        assert all(1 <= size <= LARGEST_BATCH for size in sizes)
        assert sizes == sorted(sizes, reverse=True)
        # the work left behind each task is at least twice the task for every worker: no long wait at the end
        for i, size in enumerate(sizes):
            assert size == 1 or sum(sizes[i + 1 :]) >= (2 * workers - 1) * size


class _FakeFuture:
    """What run_tasks uses of a distributed Future, already done."""

    def __init__(self, value=None, error=None):
        self.value, self.error = value, error

    def add_done_callback(self, callback):
        callback(self)

    def result(self):
        if self.error is not None:
            raise self.error
        return self.value

    def release(self):
        pass


class _FakeClient:
    """What run_tasks uses of a distributed Client: each batch "runs" at once, in order.

    A batch holding an index of ``kills`` fails as a KilledWorker would (its events never
    sent); ``repeat_events`` sends each event twice (a batch rerun after its worker died)."""

    id = "Client-fake"

    def __init__(self, *, kills=(), repeat_events=False):
        self.kills, self.repeat_events = set(kills), repeat_events
        self.submitted = []
        self.handler = None
        self.topics = []

    def scatter(self, data, **options):
        return "fmu-future"

    def subscribe_topic(self, topic, handler):
        self.topics.append(topic)
        self.handler = handler

    def unsubscribe_topic(self, topic):
        self.handler = None

    def nthreads(self):
        return {"tcp://a": 1, "tcp://b": 1}

    def submit(self, function, batch, fmu, channel, *, key, pure):
        from cosim.sweep.engine import EVENT_RUN

        self.submitted.append(([task["index"] for task in batch], channel))
        if self.kills & {task["index"] for task in batch}:
            return _FakeFuture(error=RuntimeError("KilledWorker: the workers died"))
        records = [{"index": t["index"], "key": t["key"], "status": "completed", "files": {}} for t in batch]
        if channel is not None:
            topic, run = channel
            assert topic == self.id  # the client's own topic, which the scheduler clears once it has left
            # what else the scheduler logs under a client's topic, and another sweep's sample
            self.handler((0.0, {"action": "update-graph", "count": 1}))
            self.handler((0.0, {EVENT_RUN: "another-run", "record": {**records[0], "key": "other"}}))
            for record in records * (2 if self.repeat_events else 1):
                self.handler((0.0, {EVENT_RUN: run, "record": record}))
        return _FakeFuture(value=records)


def _tasks(n, timeseries="none"):
    return [{"index": i, "key": f"k{i:02d}", "timeseries": timeseries} for i in range(n)]


def test_lean_samples_go_in_batches_streamed_as_events_and_each_is_recorded_once():
    from cosim.sweep.engine import plan_batches, run_tasks

    client, seen = _FakeClient(repeat_events=True), []
    run_tasks(client, _tasks(16), b"fmu", seen.append)
    assert [len(indices) for indices, _ in client.submitted] == plan_batches(16, 2)
    assert all((topic is None) == (len(indices) == 1) for indices, topic in client.submitted)
    assert sorted(record["index"] for record in seen) == list(range(16))  # once each, events repeated or not
    assert client.topics == [client.id] and client.handler is None  # unsubscribed at the end


def test_samples_that_ship_a_timeseries_go_one_per_task_without_events():
    from cosim.sweep.engine import run_tasks

    for timeseries in ("failed", "all"):
        client, seen = _FakeClient(), []
        run_tasks(client, _tasks(16, timeseries), b"fmu", seen.append)
        assert client.submitted == [([i], None) for i in range(16)]
        assert sorted(record["index"] for record in seen) == list(range(16))


def test_a_batch_whose_workers_died_reruns_one_sample_per_task_and_only_the_killer_is_lost():
    from cosim.sweep.engine import run_tasks

    client, seen = _FakeClient(kills={2}), []
    run_tasks(client, _tasks(16), b"fmu", seen.append)
    first = client.submitted[0][0]
    assert 2 in first and len(first) > 1
    assert all(([i], None) in client.submitted for i in first)  # each rerun alone
    by_index = {record["index"]: record for record in seen}
    assert sorted(by_index) == list(range(16)) and len(seen) == 16
    assert by_index[2]["status"] == "failed" and by_index[2]["failure"]["kind"] == "worker-lost"
    assert "KilledWorker" in by_index[2]["failure"]["message"]
    assert all(record["status"] == "completed" for index, record in by_index.items() if index != 2)


def test_sweep_table_keys_are_the_scenario_specs(monkeypatch):
    """[sweep] takes the keys the scenario specification lists for it, and names them when refusing another."""
    from cosim.scenario import spec as scenario_spec
    from cosim.scenario.spec import Key, keys_of
    from cosim.sweep.spec import build_spec

    table = {"samples": 3, "design": "lhs", "seed": 5, "parameters": {"plant.parameters.Mc": "uniform(14, 22)"}}
    assert set(table) == set(keys_of("sweep"))
    spec = build_spec(table, params=[], samples=None, design=None, seed=None, source="c.toml")
    assert (spec.samples, spec.design, spec.seed) == (3, "lhs", 5)
    with pytest.raises(ScenarioError) as info:
        build_spec({**table, "sample": 3}, params=[], samples=None, design=None, seed=None, source="c.toml")
    assert str(info.value) == (
        "c.toml: [sweep] has unknown keys ['sample']; expected samples, design, seed, parameters"
    )
    # a key added to the specification is taken (and named in the message)
    extra = Key("sweep", "budget", "number", "none", "s", "> 0", "stop the campaign after this long")
    monkeypatch.setattr(scenario_spec, "KEYS", (*scenario_spec.KEYS, extra))
    build_spec({**table, "budget": 60.0}, params=[], samples=None, design=None, seed=None, source="c.toml")
    with pytest.raises(ScenarioError, match=r"expected samples, design, seed, parameters, budget$"):
        build_spec({**table, "sample": 3}, params=[], samples=None, design=None, seed=None, source="c.toml")
