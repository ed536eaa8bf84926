"""A sweep's report.html (issue 12): written by ``cosim sweep`` and, byte for byte the same,
by ``cosim report DIR``; its numbers recomputed here from summary.csv with numpy.

One small campaign (the session fixture ``small_sweep`` of tests/fixtures/sweep_campaign.py)
on the faulty test FMU (tests/fixtures/faults), 8 samples of 1 s at h = 0.01 s on one Dask worker:
``metrics.tolerance_e_d`` in [0.05, 0.085, 0.09, 0.095] (0.05 never
converges within 1 s, the others at different times) times ``fault_mode`` in [0, 7]
(7: the FMU returns an error status from t = 0.5 s on, so half the samples fail).
"""

from __future__ import annotations

import html
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from report_checks import no_external_urls

from cosim.cli.parser import main
from cosim.report.plot import figure_bytes
from cosim.sweep import build_spec
from cosim.sweep.page import MAX_FAILED_ROWS, load_sweep_folder, sweep_report_html, write_sweep_report
from cosim.sweep.report import sobol_indices, sweep_figures
from cosim.sweep.sampling import design_points


@pytest.fixture
def sweep_dir(small_sweep):
    out, done = small_sweep
    assert done.returncode == 3, done.stderr  # some samples failed: exit 3, every file written
    return out


def _section(text: str, title: str) -> str:
    start = text.index(f"<h2>{title}</h2>")
    end = text.find("<h2>", start + 1)
    return text[start : end if end > 0 else len(text)]


def _numbers(cells: list[str]) -> list[float]:
    return [float(c.replace(" %", "")) for c in cells]


def test_cosim_sweep_writes_report_html_with_the_robustness_of_summary_csv(sweep_dir):
    page = (sweep_dir / "report.html").read_text(encoding="utf-8")
    table = pd.read_csv(sweep_dir / "summary.csv")
    assert len(table) == 8
    completed = table["status"] == "completed"
    converged = completed & np.isfinite(table["t_c"])
    t_c = table.loc[converged, "t_c"].to_numpy()
    assert len(t_c) == 3 and len(set(t_c)) == 3  # the campaign is what the test expects
    robustness = _section(page, "Robustness")
    cells = re.findall(r'<td class="num">([^<]*)</td>', robustness.split("</table>")[0])
    samples, n_completed, n_failed, n_converged, share, p50, p90, p99 = _numbers(cells)
    assert (samples, n_completed, n_failed, n_converged) == (8, completed.sum(), (table["status"] == "failed").sum(), 3)
    assert share == pytest.approx(100 * 3 / 8, abs=0.05)
    for shown, p in zip((p50, p90, p99), (50, 90, 99), strict=True):
        assert shown == pytest.approx(np.percentile(t_c, p), rel=1e-5)
    # the worst case: a completed sample that never converged (tolerance 0.05) beats any t_c
    never = table[completed & ~np.isfinite(table["t_c"])]
    assert list(never["metrics.tolerance_e_d"]) == [0.05]
    worst = never.iloc[0]
    assert f"Worst case: sample {worst['index']} (key <code>{worst['key']}</code>), never converged" in robustness
    assert re.search(r"<th>metrics\.tolerance_e_d</th><td>0\.05</td>", robustness)
    # units of the metrics, and the median of a metric over the completed samples
    row = re.search(r"<code>u_max</code></td><td>N</td>(.*?)</tr>", robustness).group(1)
    count, least, median, largest = re.findall(r'<td class="num">([^<]*)</td>', row)
    u_max = table.loc[completed, "u_max"].to_numpy()
    assert count == f"{len(u_max)} of {completed.sum()}"
    assert [float(least), float(median), float(largest)] == pytest.approx(
        [u_max.min(), np.median(u_max), u_max.max()], rel=1e-5
    )
    assert "<td>N²·s</td>" in robustness and "t_c p50 (s)" in robustness
    # counts by status, and the campaign's spec
    counts = _section(page, "Samples by status")
    assert re.search(r'<span class="status completed">completed</span></td><td class="num">4</td>', counts)
    assert re.search(r'<span class="status failed">failed</span></td><td class="num">4</td>', counts)
    campaign = _section(page, "Campaign")
    assert "<code>choice(0, 7)</code>" in campaign and "<code>choice(0.05, 0.085, 0.09, 0.095)</code>" in campaign
    assert "<th>design</th><td>grid</td>" in campaign and "<th>seed</th><td>0</td>" in campaign


def test_the_failed_samples_are_listed_with_stage_message_and_last_time(sweep_dir):
    page = (sweep_dir / "report.html").read_text(encoding="utf-8")
    table = pd.read_csv(sweep_dir / "summary.csv")
    failed = table[table["status"] == "failed"]
    assert list(failed["plant.parameters.fault_mode"]) == [7, 7, 7, 7]
    # summary.csv says where the run failed as the run recorded it, not where the runner saw it end
    assert set(failed["failure_stage"]) == {"simulation"} and set(failed["failure_last_time"]) == {0.49}
    section = _section(page, "Failed samples")
    rows = re.findall(r"<tr><td class=\"num\">(\d+)</td><td><code>([0-9a-f]+)</code></td>(.*?)</tr>", section)
    assert [(int(i), k) for i, k, _ in rows] == list(zip(failed["index"], failed["key"], strict=True))
    for _, key, rest in rows:
        assert "returned Error" in html.unescape(rest)  # the FMU's error status, from summary.csv's message
        # the first doStep whose end reaches fault_time = 0.5 s fails: the one from 0.49 s (h = 0.01 s)
        assert '<td>error</td><td>simulation</td><td class="num">0.49</td>' in rest
        assert f"<code>runs/{key}/</code>" in rest  # a pointer, not a link
    assert "<a " not in section and "<code>summary.csv</code>" in section
    ids = re.findall(r'<img class="figure" id="([^"]+)"', page)
    assert ids == [
        "sweep-ecdf",
        "sweep-metric_vs_plant_parameters_fault_mode",
        "sweep-metric_vs_metrics_tolerance_e_d",
        "sweep-failures",
    ]


def test_cosim_report_on_the_sweep_folder_writes_the_same_bytes_offline(sweep_dir, tmp_path, capsys):
    folder = tmp_path / "copy"
    shutil.copytree(sweep_dir, folder)
    written = (folder / "report.html").read_bytes()
    (folder / "report.html").unlink()
    assert main(["report", str(folder)]) == 0
    assert (folder / "report.html").read_bytes() == written
    text = written.decode("utf-8")
    assert no_external_urls(text) and "http" not in text
    assert not re.search(r"20\d\d-\d\d-\d\dT", text)  # sweep.json's created_utc is not shown
    document = json.loads((folder / "sweep.json").read_text())
    assert document["fmu"]["sha256"] in text and Path(document["fmu"]["path"]).name in text
    assert document["fmu"]["path"] not in text and str(sweep_dir) not in text  # no absolute path
    packages = {name: v for name, v in document["packages"].items() if v is not None}
    assert packages and all(f"<th>{_html(name)}</th><td>{_html(v)}</td>" in text for name, v in packages.items())
    assert "<th>model name</th><td>FaultyPlant</td>" in text and "<th>FMI version</th><td>2.0</td>" in text
    # with the time series of every sample kept, the folder is still shown as a sweep
    key = pd.read_csv(folder / "summary.csv")["key"][0]
    (folder / "runs" / key).mkdir(parents=True, exist_ok=True)  # a completed lean sample keeps no folder
    if not (folder / "runs" / key / "metadata.json").exists():
        (folder / "runs" / key / "metadata.json").write_text("{}")
    (folder / "runs" / key / "timeseries.csv").write_text("time,e_d\n0.0,0.1\n0.01,0.1\n")
    assert main(["report", str(folder)]) == 0
    assert (folder / "report.html").read_bytes() == written


def _html(value) -> str:
    return html.escape(str(value), quote=True)


def test_the_figures_are_drawn_once_for_the_pngs_and_the_page(sweep_dir, tmp_path, monkeypatch):
    import cosim.sweep.page

    folder = tmp_path / "copy"
    shutil.copytree(sweep_dir, folder)
    calls = []
    real = cosim.sweep.page.sweep_figures  # what write_sweep_report and the page call

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(cosim.sweep.page, "sweep_figures", counting)
    sweep = load_sweep_folder(folder)
    files = write_sweep_report(folder, sweep.spec, sweep.frame)
    assert len(calls) == 1 and folder / "report.html" in files
    assert (folder / "report.html").read_bytes() == (sweep_dir / "report.html").read_bytes()
    units = cosim.sweep.page._units(sweep.document, sweep.spec)  # the parameters' units, on the axes
    fresh = {item.stem: item for item in real(sweep.frame, sweep.spec, units=units)}
    for name in ("ecdf", "failures"):  # a fresh drawing's PNG: the bytes of the shared one
        png = figure_bytes(fresh[name].figure, "png", dpi=fresh[name].dpi)
        assert (folder / "figures" / f"{name}.png").read_bytes() == png


def test_the_page_stays_bounded_for_thousands_of_samples(sweep_dir):
    """No figure or row per sample: 3000 samples (a third failed) give about the page of 300."""
    base = pd.read_parquet(sweep_dir / "summary.parquet")

    def many(n: int) -> pd.DataFrame:
        rng = np.random.default_rng(n)
        rows = base.sample(n, replace=True, random_state=n).reset_index(drop=True)
        rows["index"] = np.arange(n)
        rows["key"] = [f"{i:016x}" for i in range(n)]
        rows["metrics.tolerance_e_d"] = rng.uniform(0.05, 0.1, n)
        for metric in ("t_c", "rmse_e_d", "u_max", "max_overshoot_e_theta"):
            rows[metric] = rows[metric] * rng.uniform(0.5, 1.5, n)
        return rows

    pages = {n: sweep_report_html(sweep_dir, frame=many(n)) for n in (300, 3000)}
    assert len(pages[3000]) < 1.5 * len(pages[300]) and len(pages[3000]) < 1_500_000
    for text in pages.values():
        assert text.count('<img class="figure"') == 4
    failed = _section(pages[3000], "Failed samples")
    n_failed = int((many(3000)["status"] == "failed").sum())
    assert failed.count('<tr><td class="num">') == MAX_FAILED_ROWS
    assert f"… and {n_failed - MAX_FAILED_ROWS} more failed samples" in failed


def test_a_sweep_folder_whose_sweep_json_is_damaged_exits_2(sweep_dir, tmp_path, capsys):
    folder = tmp_path / "copy"
    shutil.copytree(sweep_dir, folder)
    (folder / "sweep.json").write_text("{not json")
    assert main(["report", str(folder)]) == 2
    assert "sweep.json: cannot be read" in capsys.readouterr().err
    (folder / "sweep.json").write_bytes((sweep_dir / "sweep.json").read_bytes())
    (folder / "summary.parquet").unlink()
    assert main(["report", str(folder)]) == 2
    assert "summary.parquet: no such file" in capsys.readouterr().err


def test_sobol_confidence_intervals_are_the_same_for_the_default_seed_0():
    # SALib takes seed 0 as "no seed": the bootstrap must still be seeded (report.html, sobol.csv)
    spec = build_spec(
        None, params=["p.x=uniform(0, 1)", "p.y=uniform(0, 1)"], samples=16, design="sobol", seed=0, source="t"
    )
    points = design_points(spec)
    frame = pd.DataFrame({"index": range(len(points)), "key": "k", "status": "completed"})
    frame["y"] = points @ np.array([1.0, 2.0])
    first, second = (sobol_indices(frame, spec, metrics=("y",)) for _ in range(2))
    assert first.equals(second) and (first["S1_conf"] > 0).all()


def test_a_metric_no_completed_sample_has_is_left_out_of_the_figures_and_said(sweep_dir):
    sweep = load_sweep_folder(sweep_dir)
    ecdf = next(item for item in sweep_figures(sweep.frame, sweep.spec) if item.stem == "ecdf")
    # a 1 s run has no steady window (t >= 20 s): no steady-state RMSE in any sample
    assert sweep.frame["rmse_ss_e_d"].isna().all()
    assert len(ecdf.figure.axes) == 1 and "left out" in ecdf.caption and "rmse_ss_e_d" in ecdf.caption


def test_a_sobol_campaigns_page_holds_the_indices_of_its_runs(tmp_path):
    """A linear model u_max = x + 2 y on Saltelli's design: S1 = ST = a_k^2 / sum a^2 (0.2, 0.8)."""
    spec = {"parameters": {"p.x": "uniform(0, 1)", "p.y": "uniform(0, 1)"}, "design": "sobol", "seed": 0}
    spec.update(samples=256, runs=256 * 4)
    (tmp_path / "sweep.json").write_text(json.dumps({"format": 1, "spec": spec}))  # nothing else recorded
    points = design_points(
        build_spec(
            None,
            params=[f"{k}={v}" for k, v in spec["parameters"].items()],
            samples=256,
            design="sobol",
            seed=0,
            source="t",
        )
    )
    frame = pd.DataFrame({"index": range(len(points)), "key": [f"{i:016x}" for i in range(len(points))]})
    frame["p.x"], frame["p.y"] = points[:, 0], points[:, 1]
    frame["status"] = "completed"
    frame["u_max"] = points @ np.array([1.0, 2.0])
    frame.to_parquet(tmp_path / "summary.parquet", index=False)
    assert main(["report", str(tmp_path)]) == 0
    text = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert 'id="sweep-sobol"' in text
    table = re.findall(
        r"<code>(p\.[xy])</code></td><td class=\"num\">([-0-9.]+) ± [0-9.]+</td>"
        r"<td class=\"num\">([-0-9.]+) ± [0-9.]+</td>",
        text,
    )
    assert [name for name, _, _ in table] == ["p.x", "p.y"]
    for (_, s1, st), expected in zip(table, (0.2, 0.8), strict=True):
        assert float(s1) == pytest.approx(expected, abs=0.05) and float(st) == pytest.approx(expected, abs=0.05)
    first = (tmp_path / "report.html").read_bytes()
    assert main(["report", str(tmp_path)]) == 0 and (tmp_path / "report.html").read_bytes() == first
    assert main(["report", "--no-figures", str(tmp_path)]) == 0
    assert '<img class="figure"' not in (tmp_path / "report.html").read_text(encoding="utf-8")


def test_the_page_of_an_interrupted_sweep_counts_its_missing_samples(sweep_dir, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(sweep_dir, folder)
    frame = pd.read_parquet(folder / "summary.parquet")
    gone = frame.index[-2:]  # as the summary of a sweep stopped before its last two samples
    frame.loc[gone, frame.columns.difference(["index", "key", *frame.columns[2:4]])] = None
    frame.loc[gone, "status"] = "missing"
    frame.to_parquet(folder / "summary.parquet", index=False)
    assert main(["report", str(folder)]) == 0
    text = (folder / "report.html").read_text(encoding="utf-8")
    assert re.search(r'<span class="status failed">missing</span></td><td class="num">2</td>', text)
    assert "4 of 8 samples completed, 2 failed, 2 missing" in text
    assert "the same <code>cosim sweep</code> command into this folder runs them" in text
