"""Figures rendered on both cores (cosim.report.render): a forked helper draws part of them, with
the bytes of a drawing in this process; whatever happens to the helper, its figures are drawn here."""

import functools
import os
import signal
import sys
import threading
import time

import numpy as np
import pytest

import cosim.report.render as render
from cosim.errors import CosimError
from cosim.report.plot import figure_bytes, new_figure
from cosim.report.render import FigureJob, RenderedFigure, helper_processes, render_figures, split_by_weight
from cosim.report.run_figures import render_run_figures, run_figures
from cosim.results.folder import FIGURE_STEMS

forking = pytest.mark.skipif(not hasattr(os, "fork") or sys.platform == "darwin", reason="no fork helper here")

RENDERS = [("png", 50.0), ("svg", 110.0)]


def _small_figure(index: int):
    fig, axes = new_figure(1, title=f"figure {index}", width=3.0, height=2.0, dpi=50)
    t = np.linspace(0.0, 1.0, 200)
    axes[0, 0].plot(t, np.sin((index + 1) * 3.0 * t), label="sin")
    axes[0, 0].legend()
    return fig


JOBS = [FigureJob(functools.partial(_small_figure, i), weight=1.0 + (i % 2)) for i in range(3)]


@pytest.fixture(scope="module")
def reference():
    """Each of JOBS drawn and rendered in this process with the plain figure_bytes (no render module)."""
    out = []
    for job in JOBS:
        fig = job.draw()
        out.append({(fmt, float(dpi)): figure_bytes(fig, fmt, dpi=dpi) for fmt, dpi in RENDERS})
    return out


def _in_helper_only(monkeypatch, action):
    """Make the helper (any process but this one) call ``action()`` instead of drawing."""
    parent = os.getpid()
    real = render.render_figure

    def patched(job, renders):
        if os.getpid() != parent:
            return action(job, renders)
        return real(job, renders)

    monkeypatch.setattr(render, "render_figure", patched)


def _result(n=1500):
    t = np.linspace(0.0, 3.0, n)
    names = ["e_d", "e_theta", "e_d_dot", "e_theta_dot", "d", "theta", "d_dot", "theta_dot"]
    data = {"time": t}
    for k, name in enumerate(names + [n + "_ref" for n in names[4:]] + ["s", "u", "u_tilde", "xi_a"]):
        data[name] = np.sin((k + 1) * t) * np.exp(-t / (k + 1))
    data.update({f"w_hat_{i}": np.cos(i * t) for i in range(1, 5)})
    return data


def test_split_by_weight_balances_the_two_shares_and_gives_the_helper_the_lighter():
    helper, own = split_by_weight([5.0, 5.0, 2.0, 2.0, 3.0])
    assert sorted(helper + own) == [0, 1, 2, 3, 4]
    totals = [sum([5.0, 5.0, 2.0, 2.0, 3.0][i] for i in share) for share in (helper, own)]
    assert totals == [8.0, 9.0]
    assert split_by_weight([1.0]) == ([], [0])


@forking
def test_the_run_figures_drawn_on_two_cores_have_the_bytes_of_a_drawing_in_one_process():
    result = _result()
    options = {"label": "mock", "tolerances": (0.02, 0.02), "width": 4.0, "dpi": 30.0}
    renders = [("png", 30.0), ("svg", 110.0)]
    parallel = render_run_figures(result, renders, processes=2, **options)
    assert [stem for stem, _, _ in parallel] == list(FIGURE_STEMS)
    assert any(figure.helper for _, _, figure in parallel) and not all(figure.helper for _, _, figure in parallel)
    drawn = run_figures(result, **options)  # matplotlib Figures in this process, rendered the plain way
    for (stem, _, rendered), (_, _, fig) in zip(parallel, drawn, strict=True):
        for fmt, dpi in renders:
            assert rendered.data(fmt, dpi) == figure_bytes(fig, fmt, dpi=dpi), (stem, fmt)
    with pytest.raises(CosimError, match="not rendered as pdf at 40 dpi"):
        parallel[0][2].data("pdf", 40)


@forking
@pytest.mark.parametrize(
    "how, failure",
    [
        ("exit", "exited with code 3"),
        ("signal", "killed by signal 9"),
        ("raise", "exited with code 1"),
        ("bad answer", "unreadable answer"),
    ],
)
def test_a_failed_helper_s_figures_are_drawn_here_with_the_same_bytes(monkeypatch, reference, how, failure):
    def action(job, renders):
        if how == "exit":
            os._exit(3)
        if how == "signal":
            os.kill(os.getpid(), signal.SIGKILL)
        if how == "raise":
            raise RuntimeError("drawing failed in the helper")
        return {}  # "bad answer": none of the renderings asked for

    _in_helper_only(monkeypatch, action)
    rendered = render_figures(JOBS, RENDERS, processes=2)
    assert not any(figure.helper for figure in rendered)
    fallback = [figure.helper_failure for figure in rendered if figure.helper_failure]
    assert fallback and all(failure in text for text in fallback), fallback
    assert [dict(figure.files) for figure in rendered] == reference


@forking
def test_a_hung_helper_is_killed_at_its_timeout_and_its_figures_drawn_here(monkeypatch, tmp_path, reference):
    pid_file = tmp_path / "helper.pid"

    def hang(job, renders):
        pid_file.write_text(str(os.getpid()))
        time.sleep(120)

    _in_helper_only(monkeypatch, hang)
    started = time.monotonic()
    rendered = render_figures(JOBS, RENDERS, processes=2, helper_timeout=1.0)
    assert time.monotonic() - started < 60
    assert all("no answer within 1 s" in f.helper_failure for f in rendered if f.helper_failure)
    assert [dict(figure.files) for figure in rendered] == reference
    with pytest.raises(ProcessLookupError):  # killed and reaped, not left running or as a zombie
        os.kill(int(pid_file.read_text()), 0)


@forking
def test_an_error_here_kills_and_reaps_the_helper_before_it_propagates(monkeypatch, tmp_path):
    pid_file = tmp_path / "helper.pid"

    def hang(job, renders):
        pid_file.write_text(str(os.getpid()))
        time.sleep(120)

    _in_helper_only(monkeypatch, hang)

    def broken():
        for _ in range(200):  # until the helper has started drawing
            if pid_file.exists():
                break
            time.sleep(0.05)
        raise KeyboardInterrupt

    _, own = split_by_weight([job.weight for job in JOBS])
    jobs = [FigureJob(broken, job.weight) if i in own else job for i, job in enumerate(JOBS)]
    with pytest.raises(KeyboardInterrupt):
        render_figures(jobs, RENDERS, processes=2)
    with pytest.raises(ProcessLookupError):
        os.kill(int(pid_file.read_text()), 0)


def test_without_fork_every_figure_is_drawn_here(monkeypatch, reference):
    def no_fork():
        raise OSError("fork: resource temporarily unavailable")

    monkeypatch.setattr(os, "fork", no_fork)
    rendered = render_figures(JOBS, RENDERS, processes=2)
    assert not any(figure.helper or figure.helper_failure for figure in rendered)
    assert [dict(figure.files) for figure in rendered] == reference
    monkeypatch.delattr(os, "fork")
    assert helper_processes() == 1
    assert not any(figure.helper for figure in render_figures(JOBS[:2], RENDERS))


def test_the_environment_variable_and_the_calling_thread_choose_the_processes(monkeypatch):
    monkeypatch.setenv("COSIM_FIGURE_PROCESSES", "1")
    assert helper_processes() == 1
    monkeypatch.setenv("COSIM_FIGURE_PROCESSES", "3")
    with pytest.raises(CosimError, match=r"COSIM_FIGURE_PROCESSES='3': expected 1 or 2"):
        helper_processes()
    monkeypatch.delenv("COSIM_FIGURE_PROCESSES")
    seen = []
    worker = threading.Thread(target=lambda: seen.append(helper_processes()))
    worker.start()
    worker.join()
    assert seen == [1]  # never forked from a thread pool's thread
    with pytest.raises(CosimError, match="processes=3"):
        render_figures(JOBS, RENDERS, processes=3)
    with pytest.raises(CosimError, match="unknown figure format 'jpg'"):
        render_figures(JOBS, [("jpg", 50.0)], processes=1)


def test_a_rendered_figure_is_written_and_inlined_as_its_bytes(tmp_path):
    from cosim.report.page_kit import REPORT_FIGURE_RENDER
    from cosim.report.run_figures import write_figures

    result = _result(300)
    result["s"] = np.full_like(result["time"], np.nan)  # no sliding variable: fig. 3 left out, with its reason
    renders = [("png", 30.0), REPORT_FIGURE_RENDER]
    rendered = render_run_figures(result, renders, width=4.0, dpi=30.0, processes=1)
    assert "no sliding variable" in rendered[2][2]
    paths = write_figures(result, tmp_path, formats=("png",), dpi=30.0, figures=rendered)
    figures = [figure for _, _, figure in rendered if not isinstance(figure, str)]
    assert [p.name for p in paths] == [f"{stem}.png" for stem in FIGURE_STEMS if not stem.startswith("fig3")]
    for path, figure in zip(paths, figures, strict=True):
        assert isinstance(figure, RenderedFigure) and path.read_bytes() == figure.data("png", 30)
