"""The comparison study (`cosim compare`): files, table cells traced to the run folders, acceptance runs.

References: every number of comparison.csv is checked against the run folder's own
summary.json / metadata.json (read back with :mod:`json`) and against metrics
recomputed here from timeseries.csv with numpy; the acceptance runs check the
paper's qualitative result (and t_c recomputed from the CSV).
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from controller import OPTIONS, resolve_options
from cosim.cli.parser import main
from cosim.errors import CosimError, ScenarioError
from cosim.metrics import METRIC_NAMES
from cosim.scenario import load_scenario
from cosim.study import (
    COMPARISON_METHODS,
    CSV_COLUMNS,
    METHOD_IDS,
    README_END,
    ComparisonMethod,
    method_scenario,
    metric_cell,
    replace_readme_block,
    run_comparison,
    select_methods,
)

ROOT = Path(__file__).resolve().parents[2]
S1 = str(ROOT / "scenarios" / "paper-s1.toml")
BIAS = str(ROOT / "scenarios" / "bias-only.toml")
RUN_FILES = ("timeseries.csv", "metadata.json", "summary.json")
RUN_FIGURES = ("fig1_tracking_errors.png", "fig5_control_input.png")
OVERLAYS = ("overlay_errors.png", "overlay_control.png", "metrics_bar.png")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


# --------------------------------------------------------------------------- fast, no FMU


def test_method_table_is_complete_and_every_option_is_valid_for_its_controller():
    ids = set(METHOD_IDS)
    for required in (
        "proposed-paper-H",
        "proposed-lmi-H",
        "proposed-adaptive-bound",
        "state-feedback-lmi-H",
        "lqr",
        "smc",
        "ablation-no-estimator",
        "ablation-no-fixed-time-terms",
        "ablation-sign",
    ):
        assert required in ids
    assert len(ids) == len(COMPARISON_METHODS)
    for method in COMPARISON_METHODS:
        assert method.controller_method in OPTIONS
        resolved = resolve_options(method.controller_method, dict(method.options))  # raises on a bad key/value
        assert method.description
        for key, value in method.options.items():
            # a list value (e.g. lqr_Q) resolves to an array: resolve_options has checked it
            assert isinstance(value, (str, list)) or resolved[key] == value
    by_id = {m.id: m for m in COMPARISON_METHODS}
    assert dict(by_id["proposed-paper-H"].options) == {"H": "paper"}
    assert dict(by_id["proposed-lmi-H"].options) == {"H": "lmi"}
    assert by_id["ablation-no-estimator"].options["estimator"] is False
    assert by_id["ablation-no-fixed-time-terms"].options["fixed_time_terms"] is False
    assert by_id["ablation-sign"].options["sign"] == "sign"


def test_select_methods_rejects_unknown_and_repeated_ids():
    assert [m.id for m in select_methods(["lqr", "smc"])] == ["lqr", "smc"]
    with pytest.raises(ScenarioError, match=r"'pid'.*expected some of: proposed-paper-H"):
        select_methods(["pid"])
    with pytest.raises(ScenarioError, match="put --methods after the scenario files"):
        select_methods(["lqr", "scenarios/paper-s1.toml"])
    with pytest.raises(ScenarioError, match="given twice"):
        select_methods(["lqr", "lqr"])


def test_missing_metrics_are_words_and_floats_round_trip():
    assert metric_cell("t_c", None) == "not converged"
    assert metric_cell("T_max", None) == "n/a"
    assert metric_cell("rmse_ss_e_theta", float("nan")) == "n/a"
    value = 0.1 + 0.2
    assert float(metric_cell("u_max", value)) == value


def test_readme_block_replaced_strictly_between_the_markers():
    text = "# title\n\nbefore\n<!-- results:begin (generated) -->\nold line\n<!-- results:end -->\nafter\n"
    new = replace_readme_block(text, "new block")
    assert new == "# title\n\nbefore\n<!-- results:begin (generated) -->\nnew block\n<!-- results:end -->\nafter\n"
    assert replace_readme_block(new, "new block") == new
    with pytest.raises(CosimError, match="found 0 and 1"):
        replace_readme_block("no begin\n" + README_END + "\n", "x", source="R.md")
    with pytest.raises(CosimError, match=r"R\.md"):
        replace_readme_block("<!-- results:end -->\n<!-- results:begin -->\n", "x", source="R.md")


def test_results_page_block_and_figure_next_to_the_page(tmp_path):
    """--results-page docs/comparison.md: the block between the markers, the figure beside the page, linked by name."""
    from types import SimpleNamespace

    from cosim.study import update_readme, update_results_page

    (tmp_path / "cmp" / "paper-s1").mkdir(parents=True)
    (tmp_path / "cmp" / "paper-s1" / "overlay_errors.png").write_bytes(PNG_MAGIC + b"figure")
    result = SimpleNamespace(
        records=[SimpleNamespace(scenario_name="paper-s1")], out_dir=tmp_path / "cmp", markdown="| table |"
    )
    page = tmp_path / "docs" / "comparison.md"
    page.parent.mkdir()
    page.write_text("# Comparison\n\n<!-- results:begin (generated) -->\nstale\n<!-- results:end -->\ntail\n")
    update_results_page(page, result, command="cosim compare x.toml -o cmp --results-page docs/comparison.md")
    text = page.read_text(encoding="utf-8")
    assert text.startswith("# Comparison\n\n<!-- results:begin (generated) -->\n")
    assert text.endswith("| table |\n<!-- results:end -->\ntail\n") and "stale" not in text
    assert "![tracking errors of every method](comparison-paper-s1.png)" in text
    assert "--results-page docs/comparison.md\n```" in text and "shared/spec" not in text
    assert (tmp_path / "docs" / "comparison-paper-s1.png").read_bytes() == PNG_MAGIC + b"figure"
    # --readme keeps its figure in the README's docs/ folder
    readme = tmp_path / "README.md"
    readme.write_text("<!-- results:begin -->\n<!-- results:end -->\n")
    (tmp_path / "docs" / "comparison-paper-s1.png").unlink()
    update_readme(readme, result, command="cosim compare")
    assert "![tracking errors of every method](docs/comparison-paper-s1.png)" in readme.read_text(encoding="utf-8")
    assert (tmp_path / "docs" / "comparison-paper-s1.png").is_file()
    with pytest.raises(CosimError, match=r"--results-page '.*missing\.md': cannot read it"):
        update_results_page(tmp_path / "missing.md", result, command="c")


def test_cli_refuses_controller_overrides_and_bad_jobs(capsys):
    assert main(["compare", S1, "-o", "unused", "--set", "controller.a2=3"]) == ScenarioError.exit_code
    assert "sets [controller] per method" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["compare", S1, "--jobs", "0"])
    assert exc.value.code == 2
    assert "--jobs" in capsys.readouterr().err
    assert main(["compare", S1, "--methods", "pid"]) == ScenarioError.exit_code
    assert "unknown method" in capsys.readouterr().err
    assert main(["compare", S1, "-o", "unused", "--unset", "controller.H"]) == 2
    assert "--unset 'controller.H': cosim compare sets [controller] per method" in capsys.readouterr().err


def test_bad_jobs_is_a_usage_error_not_a_scenario_error(tmp_path):
    from cosim.errors import UsageError

    with pytest.raises(UsageError, match=r"--jobs 0: expected an integer >= 1") as info:
        run_comparison([load_scenario(S1)], tmp_path, jobs=0)
    assert not isinstance(info.value, ScenarioError) and info.value.exit_code == 2


def test_method_scenario_replaces_only_the_controller():
    import dataclasses

    s1 = load_scenario(S1)
    lqr = method_scenario(s1, select_methods(["lqr"])[0])
    assert lqr.controller.method == "lqr" and s1.controller.method == "proposed"
    assert dataclasses.replace(lqr, controller=s1.controller) == s1


def test_two_scenarios_with_one_name_are_refused(tmp_path):
    s1 = load_scenario(S1)
    with pytest.raises(ScenarioError, match="two scenarios are named 'paper-s1'"):
        run_comparison([s1, s1], tmp_path)


#: Header of each metric column of comparison.md -> its summary.json key, written here from
#: the headers' meaning (not taken from cosim.study), so a swapped column is caught.
MARKDOWN_HEADER_KEYS = {
    "T_max (s)": "T_max",
    "t_c (s)": "t_c",
    "t_floor (s)": "t_floor",
    "t_c / t_floor": "ratio_t_c_t_floor",
    "T_max / t_c": "ratio_T_max_t_c",
    "RMSE e_θ (rad)": "rmse_e_theta",
    "RMSE e_θ, steady (rad)": "rmse_ss_e_theta",
    "max abs(e_θ) (rad)": "max_overshoot_e_theta",
    "RMSE e_d (m)": "rmse_e_d",
    "RMSE e_d, steady (m)": "rmse_ss_e_d",
    "max abs(u) (N)": "u_max",
    "∫u² dt (N²s)": "u_effort",
    "chattering (N/s)": "chattering",
}


def _split_row(line: str) -> list[str]:
    cells = line.strip().removeprefix("|").removesuffix("|").replace("\\|", "\0").split("|")
    return [c.strip().replace("\0", "|") for c in cells]


def _markdown_rows(markdown: str, scenario: str) -> dict[str, dict[str, str]]:
    """The results table of ``scenario``: method id -> {header: cell}."""
    section = markdown.split(f"#### Scenario `{scenario}`\n")[1].split("#### ")[0]
    lines = [ln for ln in section.splitlines() if ln.startswith("|")]
    header = _split_row(lines[0])
    assert set(lines[1]) <= set("|-"), lines[1]
    rows = {}
    for line in lines[2:]:
        cells = _split_row(line)
        assert len(cells) == len(header), line
        rows[cells[0].strip("`")] = dict(zip(header, cells, strict=True))
    return rows


def _expected_markdown_cell(key: str, value) -> str:
    if value is None or not math.isfinite(value):
        return "not converged" if key == "t_c" else "n/a"
    return f"{value:.4g}"


def _assert_markdown_matches_summaries(markdown: str, scenario: str, summaries: dict[str, dict]) -> None:
    rows = _markdown_rows(markdown, scenario)
    for method, summary in summaries.items():
        row = rows[method]
        assert set(row) == {"method", "status", *MARKDOWN_HEADER_KEYS}, sorted(row)
        for header, key in MARKDOWN_HEADER_KEYS.items():
            assert row[header] == _expected_markdown_cell(key, summary[key]), (scenario, method, header)


def test_every_markdown_metric_column_holds_its_own_metric():
    """Distinct values for every metric (and a missing t_c): any two swapped columns differ."""
    from cosim.study import RunRecord, markdown_tables

    methods = select_methods(["lqr", "smc"])
    records, summaries = [], {}
    for j, method in enumerate(methods):
        summary = {name: (1.0 + i + 0.1 * j) * 10.0 ** (i - 5) for i, name in enumerate(METRIC_NAMES)}
        if j == 1:
            summary["t_c"] = None
            summary["ratio_T_max_t_c"] = float("nan")
        summaries[method.id] = summary
        records.append(RunRecord("s1", method.id, "completed", None, summary, {"H": [1.0, 2.0, 3.0, 4.0]}, "x", 0.1))
    markdown = markdown_tables(records, methods)
    _assert_markdown_matches_summaries(markdown, "s1", summaries)
    assert _markdown_rows(markdown, "s1")["smc"]["t_c (s)"] == "not converged"


# --------------------------------------------------------------------------- end to end, shortened


@pytest.fixture(scope="module")
def short_study(tmp_path_factory):
    """Every method on paper-s1 and bias-only, 0.3 s each, 2 worker processes, no figures.

    The figures (the run folders' own, and the study's overlays of twelve methods with the
    page's SVG copies of them) cost several times the 0.3 s runs; :func:`readme_study` draws
    the study's figures and regenerates a README block.
    """
    out = tmp_path_factory.mktemp("study")
    code = main(
        [
            "compare",
            S1,
            BIAS,
            "-o",
            str(out / "cmp"),
            "--set",
            "simulation.stop=0.3",
            "--set",
            "output.figures=false",
            "--jobs",
            "2",
            "--no-figures",
        ]
    )
    assert code == 0
    return out


@pytest.fixture(scope="module")
def readme_study(tmp_path_factory):
    """Two methods on paper-s1, 0.3 s each, with the study's figures, README block regenerated."""
    out = tmp_path_factory.mktemp("readme-study")
    readme = out / "README.md"
    readme.write_text(
        "# x\n\n<!-- results:begin (generated) -->\nstale\n<!-- results:end -->\ntail\n", encoding="utf-8"
    )
    code = main(
        [
            "compare",
            S1,
            "-o",
            str(out / "cmp"),
            "--methods",
            "lqr",
            "ablation-sign",
            "--set",
            "simulation.stop=0.3",
            "--set",
            "output.figures=false",
            "--readme",
            str(readme),
        ]
    )
    assert code == 0
    return out


@pytest.mark.slow
def test_short_study_writes_every_file_one_row_per_method_and_scenario_no_empty_cell(short_study):
    cmp = short_study / "cmp"
    rows = _read_csv(cmp / "comparison.csv")
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    pairs = [(r["scenario"], r["method"]) for r in rows]
    assert sorted(pairs) == sorted((s, m) for s in ("paper-s1", "bias-only") for m in METHOD_IDS)
    for row in rows:
        for column, cell in row.items():
            assert cell.strip(), f"empty cell {column} in {row['scenario']}/{row['method']}"
        assert row["status"] == "completed", row["failure"]
        # 0.3 s: nothing has converged and the steady window (t >= 20 s) is empty: words, not blanks
        assert row["t_c"] == "not converged"
        assert row["rmse_ss_e_theta"] == "n/a"
        run = cmp / row["run_dir"]
        assert run == cmp / row["scenario"] / row["method"]
        for name in RUN_FILES:
            assert (run / name).is_file(), run / name
    assert {r["T_max"] for r in rows if r["method"] in ("lqr", "smc", "state-feedback-lmi-H")} == {"n/a"}
    markdown = (cmp / "comparison.md").read_text(encoding="utf-8")
    assert (
        markdown.count(
            "| paper, proposed (Table 2: scenario 1, as printed) | reported | ~106.1 | ~40 | not reported "
            "| not reported | ~2.65 | 5e-3 |"
        )
        == 2
    )
    for method in METHOD_IDS:
        assert markdown.count(f"| `{method}` | completed |") == 2
        assert f"| `{method}` | {dict((m.id, m.controller_method) for m in COMPARISON_METHODS)[method]} |" in markdown
    assert "||" not in markdown.replace("\\|", "")  # no empty Markdown cell
    assert not list(cmp.rglob("*.tmp")), "a temporary file was left behind"


@pytest.mark.slow
def test_table_numbers_equal_each_runs_summary_and_metadata(short_study):
    cmp = short_study / "cmp"
    rows = _read_csv(cmp / "comparison.csv")
    markdown = (cmp / "comparison.md").read_text(encoding="utf-8")
    for row in rows:
        run = cmp / row["run_dir"]
        summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
        metadata = json.loads((run / "metadata.json").read_text(encoding="utf-8"))
        for name in METRIC_NAMES:
            expected = summary[name]
            if expected is None:
                assert row[name] in ("n/a", "not converged"), name
            else:
                assert float(row[name]) == expected, (row["method"], name)
        report = metadata["controller"]["report"]
        assert metadata["controller"]["method"] == row["controller_method"]
        assert (json.loads(row["H"]) if row["H"] != "n/a" else None) == report.get("H")
        assert (json.loads(row["E"]) if row["E"] != "n/a" else None) == report.get("E")
        # the Markdown row of this run shows the same numbers in every metric column, to 4 digits
        _assert_markdown_matches_summaries(markdown, row["scenario"], {row["method"]: summary})


@pytest.mark.slow
def test_table_metrics_agree_with_metrics_recomputed_from_the_timeseries(short_study):
    cmp = short_study / "cmp"
    for row in _read_csv(cmp / "comparison.csv"):
        frame = pd.read_csv(cmp / row["run_dir"] / "timeseries.csv")
        e_theta = frame["e_theta"].to_numpy()
        u = frame["u"].to_numpy()[:-1]  # the final row's input is never applied
        h = 1e-3
        assert float(row["rmse_e_theta"]) == pytest.approx(math.sqrt(np.mean(e_theta**2)), rel=1e-12)
        assert float(row["max_overshoot_e_theta"]) == pytest.approx(np.max(np.abs(e_theta)), rel=1e-15)
        assert float(row["u_max"]) == pytest.approx(np.max(np.abs(u)), rel=1e-15)
        assert float(row["u_effort"]) == pytest.approx(np.sum(u**2) * h, rel=1e-9)
        assert float(row["chattering"]) == pytest.approx(np.mean(np.abs(np.diff(u))) / h, rel=1e-9)


@pytest.mark.slow
def test_readme_block_regenerated_with_committed_figure(readme_study):
    text = (readme_study / "README.md").read_text(encoding="utf-8")
    assert text.startswith("# x\n\n<!-- results:begin (generated) -->\n")
    assert text.endswith("<!-- results:end -->\ntail\n")
    assert "stale" not in text
    assert "![tracking errors of every method](docs/comparison-paper-s1.png)" in text
    assert "| `ablation-sign` | completed |" in text and "| `lqr` | completed |" in text
    cmp = readme_study / "cmp"
    for name in OVERLAYS:
        assert (cmp / "paper-s1" / name).read_bytes()[:8] == PNG_MAGIC, name
    figure = readme_study / "docs" / "comparison-paper-s1.png"
    assert figure.read_bytes() == (cmp / "paper-s1" / "overlay_errors.png").read_bytes()
    assert not list(cmp.rglob("*.tmp")), "a temporary file was left behind"


@pytest.mark.slow
def test_failed_method_is_a_row_with_its_reason_and_the_study_goes_on(tmp_path):
    scenario = load_scenario(S1, ["simulation.stop=0.2", "output.figures=false"])
    bad = ComparisonMethod("unstable-H", "state-feedback", {"H": [1.0, 1.0, 1.0, 1.0]}, "an H with A + B H unstable")
    result = run_comparison([scenario], tmp_path, methods=[bad, select_methods(["lqr"])[0]], jobs=1, figures=True)
    rows = {r["method"]: r for r in _read_csv(tmp_path / "comparison.csv")}
    assert rows["lqr"]["status"] == "completed"
    assert rows["unstable-H"]["status"] == "failed"
    reason = rows["unstable-H"]["failure"]
    assert "ControllerConfigError" in reason or "ScenarioError" in reason, reason
    assert "H" in reason and "unusable" in reason, reason
    assert all(cell.strip() for cell in rows["unstable-H"].values())
    assert "| `unstable-H` | failed: " in result.markdown
    assert (tmp_path / "paper-s1" / "overlay_errors.png").is_file()


@pytest.mark.slow
def test_the_study_report_shows_this_studys_cells_and_failures_only(tmp_path):
    """report.html of a study written into a folder an earlier study used: its rows are this
    study's cells, not the earlier state-feedback cell left there; a cell that failed before
    writing its run folder is a failed row with its reason, not the earlier completed run
    still in that folder, and shows no 'not converged' for a run that never ran."""
    scenario = load_scenario(S1, ["simulation.stop=0.1", "output.figures=false"])
    earlier = select_methods(["lqr", "smc", "state-feedback-paper-H"])
    run_comparison([scenario], tmp_path, methods=earlier, figures=False, isolation=False, log=io.StringIO())
    bad = ComparisonMethod("smc", "state-feedback", {"H": [1.0, 1.0, 1.0, 1.0]}, "A + B H unstable")
    # no study figures: the page's figures are base64 SVG, which none of the checks below can
    # read; the figures of a study with a failed cell are test_failed_method_is_a_row_...'s
    run_comparison([scenario], tmp_path, methods=[earlier[0], bad], figures=False, isolation=False, log=io.StringIO())
    assert json.loads((tmp_path / "paper-s1" / "smc" / "metadata.json").read_text())["status"] == "completed"
    text = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert "<p>2 runs, 1 not completed.</p>" in text
    assert "state-feedback-paper-H" not in text and "paper-s1/lqr" in text
    row = re.search(r"<tr><td>paper-s1/smc</td><td>failed: ([^<]*)</td>(.*?)</tr>", text)  # no link: not its report
    assert row and "unusable" in row.group(1) and "not converged" not in row.group(2)


@pytest.mark.slow
def test_runs_failing_midway_keep_their_metrics_and_reason(tmp_path):
    """A destabilising actuator fault (u_tilde = u + 1e9 e_d) makes the FMU's doStep fail within a few steps."""
    code = main(
        [
            "compare",
            S1,
            "-o",
            str(tmp_path),
            "--methods",
            "lqr",
            "state-feedback-paper-H",
            "--set",
            "simulation.stop=3",
            "--set",
            "actuator_fault.error_gains=[1e9, 0, 0, 0]",
            "--set",
            "output.figures=false",
        ]
    )
    assert code == 0  # the study itself completed: its rows say which runs failed
    rows = _read_csv(tmp_path / "comparison.csv")
    assert [r["method"] for r in rows] == ["lqr", "state-feedback-paper-H"]
    for row in rows:
        assert row["status"] == "failed"
        metadata = json.loads((tmp_path / row["run_dir"] / "metadata.json").read_text(encoding="utf-8"))
        t_fail = metadata["failure"]["time"]
        assert 0.0 < t_fail < 3.0
        assert row["failure"].startswith(f"SimulationError at t = {t_fail:g} s: ")
        assert "doStep" in row["failure"]
        frame = pd.read_csv(tmp_path / row["run_dir"] / "timeseries.csv")
        assert frame["time"].iloc[-1] == t_fail
        # metrics of the rows recorded up to the failure, not blanks
        assert float(row["max_overshoot_e_theta"]) == pytest.approx(np.max(np.abs(frame["e_theta"])), rel=1e-15)
        assert all(cell.strip() for cell in row.values())
    assert (tmp_path / "paper-s1" / "overlay_errors.png").read_bytes()[:8] == PNG_MAGIC


@pytest.mark.slow
def test_jobs_do_not_change_the_numbers(tmp_path):
    # no figures (the runs' and the study's): they are checked by test_readme_block_regenerated...
    args = ["compare", BIAS, "--methods", "proposed-lmi-H", "smc", "--set", "simulation.stop=0.3"]
    args += ["--set", "output.figures=false", "--no-figures"]
    assert main([*args, "-o", str(tmp_path / "one"), "--jobs", "1"]) == 0
    assert main([*args, "-o", str(tmp_path / "two"), "--jobs", "2"]) == 0
    one, two = (_read_csv(tmp_path / d / "comparison.csv") for d in ("one", "two"))
    assert [(r["method"], r["status"]) for r in one] == [("proposed-lmi-H", "completed"), ("smc", "completed")]
    for row in one + two:
        summary = tmp_path / ("one" if row in one else "two") / row["run_dir"] / "summary.json"
        assert json.loads(summary.read_text())["status"] == "completed"
    for a, b in zip(one, two, strict=True):
        assert {k: v for k, v in a.items() if k != "wall_time_s"} == {k: v for k, v in b.items() if k != "wall_time_s"}


# --------------------------------------------------------------------------- acceptance: full scenario 1


def _settling_time(frame: pd.DataFrame, *, tol_d: float, tol_theta: float) -> float | None:
    """Independent t_c: time after the last sample outside the tolerance band."""
    t = frame["time"].to_numpy()
    bad = (np.abs(frame["e_d"].to_numpy()) > tol_d) | (np.abs(frame["e_theta"].to_numpy()) > tol_theta)
    if bad[-1]:
        return None
    last_bad = np.flatnonzero(bad)
    return float(t[last_bad[-1] + 1] - t[0]) if last_bad.size else 0.0


@pytest.mark.slow
def test_full_scenario_1_paper_H_reproduces_the_paper_and_lmi_H_settles_under_10_s(tmp_path):
    # "settling within tolerance 0.01": |e_theta| <= 0.01 rad (e_d keeps its 0.02 m band)
    assert (
        main(
            [
                "compare",
                S1,
                "-o",
                str(tmp_path),
                "--methods",
                "proposed-paper-H",
                "proposed-lmi-H",
                "--set",
                "metrics.tolerance_e_theta=0.01",
                "--set",
                "output.figures=false",
                "--jobs",
                "2",
                "--no-figures",
            ]
        )
        == 0
    )
    rows = {r["method"]: r for r in _read_csv(tmp_path / "comparison.csv")}
    paper, lmi = rows["proposed-paper-H"], rows["proposed-lmi-H"]
    assert paper["status"] == lmi["status"] == "completed"
    # the paper's 0.34 rad is the initial error: the angle error never grows beyond it
    assert 0.34 <= float(paper["max_overshoot_e_theta"]) <= 0.345
    assert 30.0 <= float(paper["t_c"]) <= 60.0, paper["t_c"]
    assert float(lmi["t_c"]) < 10.0, lmi["t_c"]
    frames = {}
    for row in (paper, lmi):
        frame = frames[row["method"]] = pd.read_csv(
            tmp_path / row["run_dir"] / "timeseries.csv", usecols=["time", "e_d", "e_theta"]
        )
        assert float(row["t_c"]) == pytest.approx(_settling_time(frame, tol_d=0.02, tol_theta=0.01), abs=1e-9)
    # the stricter reading (both errors within 0.01) still puts H_paper's settling between 30 and 60 s
    strict = _settling_time(frames["proposed-paper-H"], tol_d=0.01, tol_theta=0.01)
    assert strict is not None and 30.0 <= strict <= 60.0, strict


def test_output_that_is_a_file_or_cannot_be_created_is_a_clear_error_before_any_run(tmp_path, capsys):
    existing = tmp_path / "comparison.md"
    existing.write_text("not a folder\n", encoding="utf-8")
    assert main(["compare", S1, "-o", str(existing), "--methods", "lqr"]) == 2
    err = capsys.readouterr().err
    assert f"result folder {existing}: exists and is not a folder" in err and "Traceback" not in err
    below_a_file = existing / "study"
    assert main(["compare", S1, "-o", str(below_a_file), "--methods", "lqr"]) == 2
    err = capsys.readouterr().err
    assert f"result folder {below_a_file}: cannot be created: {existing} is a file" in err and "Traceback" not in err
    assert existing.read_text(encoding="utf-8") == "not a folder\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["comparison.md"]  # nothing was run
    with pytest.raises(CosimError, match="exists and is not a folder"):
        run_comparison([load_scenario(S1)], existing, methods=select_methods(["lqr"]))


def test_metrics_bar_chart_tick_labels_do_not_overlap():
    """Twelve methods with paper-s2-like magnitudes (rmse_ss_e_theta 4e-4 .. 4.7e-3 rad): in
    every panel the x tick labels inside the axis are at least half a label height apart."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from cosim.report.bars import BAR_METRICS, BarRow, metrics_bar_figure

    scale = {
        "rmse_e_d": 0.33,
        "rmse_e_theta": 0.048,
        "rmse_ss_e_theta": 4.7e-3,
        "max_overshoot_e_theta": 0.34,
        "t_c": 53.0,
        "u_max": 58.0,
        "u_effort": 2800.0,
        "chattering": 60.0,
    }
    records = []
    for i, method in enumerate(METHOD_IDS):
        summary = {name: scale.get(name, 1.0) * (0.08 + 0.92 * ((7 * i) % 12) / 11) for name in METRIC_NAMES}
        records.append(BarRow(method, "completed", summary))
    for dpi in (100, 110, 150):  # the tick count depends on it; save_figure_as writes at 110
        fig = metrics_bar_figure("paper-s2", records)
        fig.set_dpi(dpi)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        renderer = canvas.get_renderer()
        for ax, name in zip(fig.axes, BAR_METRICS, strict=True):
            lo, hi = sorted(ax.get_xlim())
            shown = [
                t for t, x in zip(ax.get_xticklabels(), ax.get_xticks(), strict=True) if lo <= x <= hi and t.get_text()
            ]
            assert len(shown) >= 2, (dpi, name)
            boxes = sorted((t.get_window_extent(renderer) for t in shown), key=lambda b: b.x0)
            for left, right in itertools.pairwise(boxes):
                # apart by at least about a character's width, not just not touching
                assert right.x0 - left.x1 > 0.5 * left.height, (dpi, name, [t.get_text() for t in shown])


def test_overlays_leave_out_the_earlier_rows_of_a_cell_that_failed_before_stepping(tmp_path):
    """A rerun's cell refused at set-up leaves its folder as it was: those rows are not this study's."""
    from cosim.study import RunRecord, overlay_figures

    def run_folder(path: Path, status: str, amplitude: float) -> str:
        path.mkdir(parents=True)
        time = np.linspace(0.0, 2.0, 201)
        frame = {"time": time, "e_d": amplitude * np.sin(time), "e_theta": amplitude * np.cos(time), "u": -time}
        pd.DataFrame(frame).to_csv(path / "timeseries.csv", index=False)
        (path / "metadata.json").write_text(json.dumps({"status": status}))
        return str(path)

    def records(stale_dir: str) -> list[RunRecord]:
        summary = {name: None for name in METRIC_NAMES}
        return [
            RunRecord(
                "s",
                "lqr",
                "completed",
                None,
                summary,
                {},
                run_folder(tmp_path / stale_dir / "lqr", "completed", 1.0),
                0.1,
            ),
            RunRecord(
                "s",
                "state-feedback-paper-H",
                "failed",
                "MappingError: refused",
                summary,
                {},
                str(tmp_path / stale_dir / "sf"),
                0.1,
            ),
        ]

    with_stale = records("a")
    run_folder(Path(with_stale[1].run_dir), "completed", 5.0)  # the earlier study's complete result of that cell
    without = records("b")  # the same study, with no earlier result in that cell's folder
    (tmp_path / "a" / "figs").mkdir()
    (tmp_path / "b" / "figs").mkdir()
    drawn = [p.read_bytes() for p in overlay_figures("s", with_stale, tmp_path / "a" / "figs")]
    reference = [p.read_bytes() for p in overlay_figures("s", without, tmp_path / "b" / "figs")]
    assert drawn[:2] == reference[:2]  # overlay_errors.png, overlay_control.png: only this study's lines


@pytest.mark.slow
def test_a_crashing_cell_is_a_failed_row_and_the_other_cells_complete(tmp_path, monkeypatch, fmu2_path):
    import cosim.study.runner

    monkeypatch.setattr(
        cosim.study.runner, "RUN_SCENARIO_HANDLER", "tests.fixtures.runner_jobs:run_crashing_one_method"
    )
    monkeypatch.setenv("COSIM_TEST_CRASH_METHOD", "smc")
    for jobs in ("1", "2"):
        out = tmp_path / jobs
        code = main(
            [
                "compare",
                S1,
                "-o",
                str(out),
                "--methods",
                "lqr",
                "smc",
                "--jobs",
                jobs,
                "--set",
                "simulation.stop=1.5",
                "--set",
                "output.figures=false",
                "--no-figures",
            ]
        )
        assert code == 0
        rows = {r["method"]: r for r in _read_csv(out / "comparison.csv")}
        assert rows["lqr"]["status"] == "completed"
        assert rows["smc"]["status"] == "failed"
        assert rows["smc"]["failure"] == "the FMU crashed (SIGSEGV) during doStep at t = 1.0 s"
        meta = json.loads((out / rows["smc"]["run_dir"] / "metadata.json").read_text())
        assert meta["status"] == "crashed" and meta["rows"] == 1000
        assert float(rows["smc"]["max_overshoot_e_theta"]) == pytest.approx(
            np.max(np.abs(pd.read_csv(out / rows["smc"]["run_dir"] / "timeseries.csv")["e_theta"])), rel=1e-15
        )
