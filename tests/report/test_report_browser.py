"""report.html in a real headless Chromium: no JavaScript error, every figure decoded and
laid out with a non-zero size, a screenshot that is not blank (issue 12): a run's page, a
folder of runs' page, and a sweep's page.

Chromium is Debian's ``chromium`` package (``make test`` installs it where it is missing,
tools/install_chromium.sh). The page's own inline script writes what it saw into
``<body data-check>``; ``--dump-dom`` returns the DOM after the load event.
"""

import html
import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from report_checks import mock_run

from cosim.report import write_report

CHROMIUM = shutil.which("chromium")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--enable-logging=stderr",
    "--v=0",
    "--virtual-time-budget=10000",
]


def _browser_required_by() -> str | None:
    """What makes a missing browser a failure rather than a skip: ``make test`` (which installs
    Chromium first) sets COSIM_REQUIRE_BROWSER=1, and CI runs with CI=true. A skip there would
    leave every page unchecked while the run looks green."""
    if os.environ.get("COSIM_REQUIRE_BROWSER", "") not in ("", "0"):
        return f"COSIM_REQUIRE_BROWSER={os.environ['COSIM_REQUIRE_BROWSER']}"
    if os.environ.get("CI") == "true":
        return "CI=true"
    return None


@pytest.fixture(scope="module", autouse=True)
def _chromium_on_the_path():
    """Every test here needs Chromium: without it they fail where it is required, else skip."""
    if CHROMIUM is None:
        required_by = _browser_required_by()
        if required_by:
            pytest.fail(
                f"no chromium on the PATH ({required_by}): the report pages cannot be checked; "
                "tools/install_chromium.sh installs it (make test runs it)",
                pytrace=False,
            )
        pytest.skip("no chromium: run tools/install_chromium.sh (make test does)")


def _console_messages(done):
    """The page's console messages in Chromium's log (``INFO:CONSOLE:1] "..."``, whatever the level)."""
    return [line for line in done.stderr.splitlines() if ":CONSOLE" in line]


def _chromium(tmp_path, *args):
    profile = tmp_path / "profile"
    profile.mkdir(exist_ok=True)
    return subprocess.run(
        [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def _dump_and_screenshot(tmp_path, page):
    """One Chromium start for both: the DOM after the load event and a 1200 x 2400 screenshot."""
    shot = tmp_path / "shot.png"
    window = ["--window-size=1200,2400", "--hide-scrollbars"]
    return _chromium(tmp_path, "--dump-dom", f"--screenshot={shot}", *window, page.as_uri()), shot


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    mock_run(folder / "run", output={"figures": True}, signal_names=("s", "gain_norm"))
    # an inline error in the page would be a console error: the check must see it (see below)
    return write_report(folder / "run")


@pytest.fixture(scope="module")
def report_in_chromium(report, tmp_path_factory):
    """(Chromium's result, the screenshot) of the run's page."""
    return _dump_and_screenshot(tmp_path_factory.mktemp("chromium"), report)


def test_report_loads_without_errors_and_every_figure_renders(report_in_chromium):
    done, _ = report_in_chromium
    assert done.returncode == 0, done.stderr[-2000:]
    match = re.search(r'data-check="([^"]*)"', done.stdout)
    assert match, "the page's check did not run (no data-check on <body>)"
    check = json.loads(html.unescape(match.group(1)))
    assert check["errors"] == []
    assert _console_messages(done) == []  # the page logs nothing; Chromium logs console.error at INFO
    figures = check["figures"]
    assert [f["id"] for f in figures] == [
        "fig1_tracking_errors",
        "fig2_trajectory",
        "fig3_sliding_variable",
        "fig5_control_input",
    ]
    for figure in figures:
        assert figure["complete"] and figure["naturalWidth"] > 0, figure
        assert figure["width"] > 100 and figure["height"] > 100, figure


def test_report_of_a_folder_of_runs_renders_every_figure(tmp_path_factory, tmp_path):
    """The page cosim compare writes (a folder of runs): the overlay and the bar chart render."""
    study = tmp_path_factory.mktemp("study")
    mock_run(study / "paper-s1" / "a")
    mock_run(study / "paper-s1" / "b", H=[-1.0, 16.0, -4.0, 0.0])
    done = _chromium(tmp_path, "--dump-dom", write_report(study).as_uri())
    check = json.loads(html.unescape(re.search(r'data-check="([^"]*)"', done.stdout).group(1)))
    assert check["errors"] == [] and _console_messages(done) == []
    assert [f["id"] for f in check["figures"]] == ["overlay-0", "metrics-0"]
    for figure in check["figures"]:
        assert figure["complete"] and figure["naturalWidth"] > 0 and figure["width"] > 100, figure


def _not_blank(shot):
    import matplotlib.image

    image = matplotlib.image.imread(shot)[..., :3]
    not_white = np.any(image < 0.95, axis=2).mean()
    # the distinct colours, each packed into one integer 0xRRGGBB (np.unique(axis=0) on the
    # 2.9 million rows of a 1200 x 2400 screenshot took 12 s for the same count)
    rgb = (image * 255).astype(np.uint8).reshape(-1, 3).astype(np.uint32)
    colours = np.unique((rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]).size
    return image.shape, not_white, colours


def test_report_of_a_sweep_renders_every_figure_and_is_not_blank(small_sweep, tmp_path):
    """The page cosim sweep writes: the ECDF, each metric against each parameter, the failures."""
    out, sweep = small_sweep
    assert sweep.returncode == 3, sweep.stderr  # the campaign has failed samples
    done, shot = _dump_and_screenshot(tmp_path, out / "report.html")
    assert done.returncode == 0, done.stderr[-2000:]
    check = json.loads(html.unescape(re.search(r'data-check="([^"]*)"', done.stdout).group(1)))
    assert check["errors"] == [] and _console_messages(done) == []
    assert [f["id"] for f in check["figures"]] == [
        "sweep-ecdf",
        "sweep-metric_vs_plant_parameters_fault_mode",
        "sweep-metric_vs_metrics_tolerance_e_d",
        "sweep-failures",
    ]
    for figure in check["figures"]:
        assert figure["complete"] and figure["naturalWidth"] > 0, figure
        assert figure["width"] > 100 and figure["height"] > 100, figure
    assert shot.is_file(), done.stderr[-2000:]
    shape, not_white, colours = _not_blank(shot)
    assert shape[:2] == (2400, 1200) and not_white > 0.03 and colours > 50, (not_white, colours)


def test_the_check_catches_a_broken_page(report, tmp_path):
    """The same check on a page with a script error and an undecodable figure fails."""
    broken = tmp_path / "broken.html"
    script = "<script>console.error('a console error'); undefinedFunction();</script>"
    text = report.read_text(encoding="utf-8").replace("</body>", script + "</body>")
    text = re.sub(r'src="data:image/svg\+xml;base64,[^"]{100}', 'src="data:image/svg+xml;base64,AAAA', text, count=1)
    broken.write_text(text, encoding="utf-8")
    done = _chromium(tmp_path, "--dump-dom", broken.as_uri())
    check = json.loads(html.unescape(re.search(r'data-check="([^"]*)"', done.stdout).group(1)))
    assert any("undefinedFunction" in e for e in check["errors"])
    assert any("a console error" in line for line in _console_messages(done))
    assert check["figures"][0]["naturalWidth"] == 0


def test_screenshot_is_not_blank(report_in_chromium):
    done, shot = report_in_chromium
    assert shot.is_file(), done.stderr[-2000:]
    shape, not_white, colours = _not_blank(shot)
    assert shape[:2] == (2400, 1200)
    assert not_white > 0.03 and colours > 50, (not_white, colours)
