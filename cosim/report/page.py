"""``report.html``: one self-contained file showing a result folder.

What it holds
-------------
* A run folder: the status (a failure with its stage, time and reason, and any
  write errors), the metrics with typeset units and, for a metric that could not be
  computed, why (summary.json's ``metric_notes``), the paper's Figures 1-5 (a figure
  the controller has no signal for is left out and listed with the reason), and the
  provenance: FMU name, file, SHA-256, FMI version and interface, package versions,
  platform, the controller's method and report, and the resolved scenario.
* A sweep folder (``sweep.json``): the campaign, the counts by status, the robustness
  table, the sweep's figures and its failed samples (:mod:`cosim.report.sweep_page`).
* A folder of runs (``cosim compare``, any folder holding run folders): one
  table of every run (status and metrics, linking the run's own report.html when
  present), and per group of runs (runs sharing a parent folder, e.g. one scenario
  of a comparison) the overlay of e_d, e_theta and u and the metrics bar chart.

Choices
-------
* Figures are SVG inlined as ``data:image/svg+xml;base64`` images: each figure keeps
  its own ids, and the browser reports whether it decoded it (``naturalWidth``).
* Deterministic: same folder content -> same bytes. No date, wall time or absolute
  result path is shown; SVGs are written with a fixed ``svg.hashsalt`` and no date.
* Offline: no external URL; the only script is inline and records, in the
  ``data-check`` attribute of ``<body>``, the JavaScript errors and the rendered size
  of every figure (read by the tests through headless Chromium's ``--dump-dom``).
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

from cosim.report.folders import (
    RunFolder,
    find_run_folders,
    is_run_folder,
    is_sweep_folder,
    load_run_folder,
)
from cosim.report.labels import metric_title, typeset_unit
from cosim.report.plot import DEFAULT_DPI, figure_bytes, labels_of

REPORT_NAME = "report.html"

#: The rendering of a figure inlined in report.html: (format, dpi).
REPORT_FIGURE_RENDER: tuple[str, float] = ("svg", DEFAULT_DPI)

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:2em auto;max-width:70em;
padding:0 1em;color:#222;background:#fff;line-height:1.4}
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:.25em .6em;text-align:left;
vertical-align:top}th{background:#f4f4f4}td.num{text-align:right;font-variant-numeric:tabular-nums}
.status{display:inline-block;padding:.15em .6em;border-radius:.3em;font-weight:bold}
.completed{background:#d9f2dc;color:#14501c}.failed{background:#f9d6d5;color:#7a1410}
figure{margin:1em 0}figure img{max-width:100%;height:auto;display:block}figcaption{color:#555;font-size:.9em}
.note{color:#555}.wide{overflow-x:auto}pre{background:#f7f7f7;padding:.6em;overflow:auto;font-size:.85em}
"""

# Runs in the browser: records errors and each figure's rendered size in <body data-check>.
_SCRIPT = """
(function(){var errors=[];
window.addEventListener('error',function(e){errors.push(String(e.message||e.type));});
window.addEventListener('load',function(){var figs=[];
document.querySelectorAll('img.figure').forEach(function(img){var r=img.getBoundingClientRect();
figs.push({id:img.id,complete:img.complete,naturalWidth:img.naturalWidth,width:r.width,height:r.height});});
document.body.setAttribute('data-check',JSON.stringify({errors:errors,figures:figs}));});})();
"""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _format_value(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    return str(value)


def _svg_img(fig, *, ident: str, alt: str) -> str:
    """``fig``: a matplotlib Figure, or a :class:`cosim.report.render.RenderedFigure` with
    the rendering :data:`REPORT_FIGURE_RENDER`."""
    from cosim.report.render import RenderedFigure

    fmt, dpi = REPORT_FIGURE_RENDER
    svg = fig.data(fmt, dpi) if isinstance(fig, RenderedFigure) else figure_bytes(fig, fmt, dpi=dpi)
    data = base64.b64encode(svg).decode("ascii")
    return f'<img class="figure" id="{_e(ident)}" alt="{_e(alt)}" src="data:image/svg+xml;base64,{data}">'


def _page(title: str, body: str) -> str:
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">\n<title>{_e(title)}</title>\n'
        f"<style>{_CSS}</style>\n<script>{_SCRIPT}</script>\n</head>\n<body>\n{body}\n</body>\n</html>\n"
    )


def _status_badge(status: str, text: str | None = None) -> str:
    """A status as a coloured badge: completed green, anything else (failed, crashed, hung,
    timed out, a sweep's missing sample) styled as a failure."""
    look = "completed" if status == "completed" else "failed"
    return f'<span class="status {look}">{_e(status if text is None else text)}</span>'


def _status_block(metadata: Mapping[str, Any]) -> str:
    status = metadata.get("status") or "unknown"
    parts = [f"<p>Status: {_status_badge(status)}</p>"]
    failure = metadata.get("failure")
    if failure:
        when = failure.get("time")
        when_text = f" at t = {when:g} s" if isinstance(when, (int, float)) else ""
        parts.append(
            f"<p>Failed during <b>{_e(failure.get('stage') or '?')}</b>{_e(when_text)}: "
            f"{_e(failure.get('error_type') or '')}: {_e(failure.get('reason') or '')}. "
            "The figures and metrics below are those of the rows recorded before the failure.</p>"
        )
    for error in metadata.get("write_errors") or []:
        parts.append(f'<p class="failed">Writing failed: {_e(error)}</p>')
    return "\n".join(parts)


def _metrics_table(summary: Mapping[str, Any]) -> str:
    from cosim.metrics import METRIC_NAMES, missing_metric_word

    if not summary:
        return '<p class="note">No summary.json: the run wrote no metrics.</p>'
    units = summary.get("units") or {}
    notes = summary.get("metric_notes") or {}
    rows = ["<table><tr><th>metric</th><th>name</th><th>value</th><th>unit</th><th>note</th></tr>"]
    for name in METRIC_NAMES:
        if name not in summary:
            continue
        value = summary.get(name)
        word = missing_metric_word(name, value)
        rows.append(
            f"<tr><td>{_e(metric_title(name))}</td><td><code>{_e(name)}</code></td>"
            f'<td class="num">{_e(word or _format_value(value))}</td><td>{_e(typeset_unit(units.get(name, "")))}</td>'
            f"<td>{_e(notes.get(name, ''))}</td></tr>"
        )
    rows.append("</table>")
    options = summary.get("metric_options")
    if options:
        rows.append(
            '<p class="note">t_c: earliest time after which |e_d| ≤ '
            f"{_e(_format_value(options.get('tolerance_e_d')))} m and |e_θ| ≤ {_e(_format_value(options.get('tolerance_e_theta')))} rad "
            f"to the end; steady window: t ≥ {_e(_format_value(options.get('steady_start')))} s.</p>"
        )
    return "\n".join(rows)


def _kv_table(pairs: Sequence[tuple[str, Any]]) -> str:
    rows = [f"<tr><th>{_e(k)}</th><td>{_e(_format_value(v))}</td></tr>" for k, v in pairs if v is not None]
    return "<table>" + "".join(rows) + "</table>" if rows else '<p class="note">none recorded</p>'


def _json_details(summary_text: str, value: Any) -> str:
    text = json.dumps(value, indent=2, sort_keys=True, default=str, allow_nan=True)
    return f"<details><summary>{_e(summary_text)}</summary><pre>{_e(text)}</pre></details>"


def _provenance(metadata: Mapping[str, Any]) -> str:
    fmu = metadata.get("fmu") or {}
    controller = metadata.get("controller") or {}
    scenario = metadata.get("scenario") or {}
    parts = [
        "<h3>Plant FMU</h3>",
        _kv_table(
            [
                ("model name", fmu.get("model_name")),
                ("file", Path(fmu["path"]).name if fmu.get("path") else None),
                ("SHA-256", fmu.get("sha256")),
                ("FMI version", fmu.get("fmi_version")),
                ("interface used", fmu.get("interface_used")),
                ("generation tool", fmu.get("generation_tool")),
            ]
        ),
    ]
    parts += [
        "<h3>Controller</h3>",
        _kv_table([("method", controller.get("method")), ("name", controller.get("name"))]),
    ]
    if controller.get("report"):
        parts.append(_json_details("controller report (gains, design facts)", controller.get("report")))
    parts += [
        "<h3>Packages</h3>",
        _kv_table(sorted((metadata.get("packages") or {}).items())),
        _kv_table([("platform", metadata.get("platform")), ("seeds", json.dumps(metadata.get("seeds") or {}))]),
    ]
    if scenario:
        source = (scenario.get("scenario") or {}).get("file")
        parts.append(_json_details(f"resolved scenario{f' ({Path(source).name})' if source else ''}", scenario))
    return "\n".join(parts)


def _figures_enabled(metadata: Mapping[str, Any]) -> bool:
    output = (metadata.get("scenario") or {}).get("output") or {}
    return bool(output.get("figures", True))


def run_report_html(
    run: RunFolder, *, figures: bool = True, drawn_figures: Sequence[tuple[str, str, Any]] | None = None
) -> str:
    """The HTML of one run folder's report (module docstring); ``drawn_figures``: see :func:`write_report`."""
    from cosim.report.run_figures import render_run_figures

    metadata, summary = run.metadata, run.summary
    name = run.name
    body = [f"<h1>Run {_e(name)}</h1>", _status_block(metadata)]
    description = ((metadata.get("scenario") or {}).get("scenario") or {}).get("description")
    if description:
        body.append(f"<p>{_e(description)}</p>")
    body.append(f'<p class="note">{_e(metadata.get("rows", len(run.data.get("time", ()))))} rows recorded.</p>')
    body += ["<h2>Metrics</h2>", _metrics_table(summary), "<h2>Figures</h2>"]
    n_rows = len(run.data.get("time", ()))
    if not figures:
        body.append(
            '<p class="note">Figures not drawn: the scenario sets <code>[output] figures = false</code> '
            "(<code>cosim report DIR</code> draws them).</p>"
        )
    elif n_rows < 2:
        body.append(f'<p class="note">No figures: {n_rows} row(s) recorded.</p>')
    else:
        options = summary.get("metric_options") or {}
        tolerances = (
            (options["tolerance_e_d"], options["tolerance_e_theta"])
            if "tolerance_e_d" in options and "tolerance_e_theta" in options
            else None
        )
        left_out = []
        if drawn_figures is None:
            # as the run drew them: its [output] width and dpi (the pixel grid lines are thinned to)
            output = (metadata.get("scenario") or {}).get("output") or {}
            drawn_figures = render_run_figures(
                run.data,
                [REPORT_FIGURE_RENDER],
                label=name,
                tolerances=tolerances,
                **{key: output[key] for key in ("width", "dpi") if isinstance(output.get(key), (int, float))},
            )
        for stem, title, figure in drawn_figures:
            if isinstance(figure, str):
                left_out.append(f"<li>{_e(title)}: {_e(figure)}</li>")
                continue
            body.append(
                f"<figure>{_svg_img(figure, ident=stem, alt=title)}<figcaption>{_e(stem)}: {_e(title)}</figcaption></figure>"
            )
        if left_out:
            body.append("<p>Figures left out:</p><ul>" + "".join(left_out) + "</ul>")
    body += ["<h2>Provenance</h2>", _provenance(metadata)]
    return _page(f"cosim report: {name}", "\n".join(body))


def _group_figures(group: str, runs: Sequence[RunFolder], labels: Sequence[str], ident: str) -> list[str]:
    from cosim.report.plot import plot_columns
    from cosim.study import RunRecord, metrics_bar_figure

    out = []
    drawable = [(label, r.data) for label, r in zip(labels, runs) if len(r.data.get("time", ())) >= 2]
    columns = [c for c in ("e_d", "e_theta", "u") if all(c in data for _, data in drawable)]
    if columns and drawable:
        fig = plot_columns(drawable, columns, units=runs[0].units, title=f"Every run of {group}", width=9.0)
        out.append(
            f"<figure>{_svg_img(fig, ident=f'overlay-{ident}', alt=f'overlay {group}')}"
            f"<figcaption>{_e(', '.join(columns))} of every run of {_e(group)}</figcaption></figure>"
        )
    records = [
        RunRecord(
            group,
            label,
            str(r.metadata.get("status") or "unknown"),
            (r.metadata.get("failure") or {}).get("reason"),
            r.summary,
            {},
            str(r.path),
            0.0,
        )
        for label, r in zip(labels, runs)
    ]
    fig = metrics_bar_figure(group, records)
    out.append(
        f"<figure>{_svg_img(fig, ident=f'metrics-{ident}', alt=f'metrics {group}')}"
        f"<figcaption>metrics of every run of {_e(group)}</figcaption></figure>"
    )
    return out


def collection_report_html(root: Path, folders: Sequence[Path | RunFolder], *, figures: bool = True) -> str:
    """The HTML of a folder of runs (module docstring); a run given as a :class:`RunFolder`
    is used as it is, unlinked (a cell that failed before writing its folder: status and
    reason only; the folder may hold an earlier run's report.html)."""
    from cosim.metrics import METRIC_NAMES, missing_metric_word

    runs = [p if isinstance(p, RunFolder) else load_run_folder(p) for p in folders]
    paths = [r.path for r in runs]
    rel = [p.resolve().relative_to(root.resolve()).as_posix() for p in paths]
    n_failed = sum(1 for r in runs if r.metadata.get("status") != "completed")
    body = [
        f"<h1>Results in {_e(root.name)}</h1>",
        f"<p>{len(runs)} runs, {n_failed} not completed.</p>",
        "<h2>Every run</h2>",
    ]
    units: dict[str, str] = next((dict(r.summary["units"]) for r in runs if r.summary.get("units")), {})

    def _head(n: str) -> str:
        unit = typeset_unit(units.get(n, ""))
        return f"<th>{_e(metric_title(n))}" + (f" ({_e(unit)})" if unit else "") + "</th>"

    header = "".join(_head(n) for n in METRIC_NAMES)
    rows = [f'<div class="wide"><table><tr><th>run</th><th>status</th>{header}</tr>']
    for run, path, name, given in zip(runs, paths, rel, [isinstance(p, RunFolder) for p in folders]):
        own_report = not given and (path / REPORT_NAME).is_file()
        link = f'<a href="{_e(name)}/{REPORT_NAME}">{_e(name)}</a>' if own_report else _e(name)
        failure = run.metadata.get("failure") or {}
        status = _e(run.metadata.get("status") or "unknown") + (f": {_e(failure.get('reason'))}" if failure else "")
        notes = run.summary.get("metric_notes") or {}
        cells = "".join(
            f'<td class="num" title="{_e(notes.get(n, ""))}">{_e(missing_metric_word(n, run.summary.get(n)) or _format_value(run.summary.get(n)))}</td>'
            if run.summary
            else "<td></td>"  # no metrics at all: not a run that did not converge
            for n in METRIC_NAMES
        )
        rows.append(f"<tr><td>{link}</td><td>{status}</td>{cells}</tr>")
    rows.append("</table></div>")
    body += rows
    by_note: dict[str, list[str]] = {}
    for run, name in zip(runs, rel):
        for metric, note in (run.summary.get("metric_notes") or {}).items():
            by_note.setdefault(f"{metric_title(metric)}: {note}", []).append(name)
    notes = [
        f"{note} ({'every run' if len(names) == len(runs) else ', '.join(names)})"
        for note, names in sorted(by_note.items())
    ]
    if notes:
        body.append("<p>Why some metrics are missing:</p><ul>" + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul>")
    if figures:
        groups: dict[str, list[int]] = {}
        for i, name in enumerate(rel):
            groups.setdefault(str(Path(name).parent) if "/" in name else ".", []).append(i)
        for g, (group, members) in enumerate(groups.items()):
            title = root.name if group == "." else group
            body.append(f"<h2>{_e(title)}</h2>")
            labels = labels_of([paths[i] for i in members])
            body += _group_figures(title, [runs[i] for i in members], labels, str(g))
    return _page(f"cosim report: {root.name}", "\n".join(body))


def write_report(
    path: str | os.PathLike,
    *,
    figures: bool | None = None,
    data: Mapping[str, np.ndarray] | None = None,
    drawn_figures: Sequence[tuple[str, str, Any]] | None = None,
    runs: Sequence[Path | RunFolder] | None = None,
) -> Path:
    """Write ``path/report.html`` for a run folder or a folder of runs; return its path.

    Parameters
    ----------
    path : path-like
        A run folder (timeseries.csv + metadata.json), a sweep folder (``sweep.json``:
        the page of :mod:`cosim.report.sweep_page`, as ``cosim sweep`` wrote it) or a
        folder holding run folders.
    figures : bool, optional
        Draw the figures; by default as the run's scenario says (``[output].figures``)
        for a run folder, and always for a sweep or a folder of runs.
    data : mapping of column name to array, optional
        A run folder's time series as the caller holds it (the run that has just
        written it), instead of reading timeseries.csv back. Without figures the
        time series is not read at all.
    drawn_figures : sequence of (stem, title, figure or reason), optional
        A run folder's figures as the caller drew them (for the run's own figure
        files) from the same rows and the scenario's options, so they are not drawn
        twice: :func:`cosim.report.run_figures.render_run_figures`' renderings, among them
        :data:`REPORT_FIGURE_RENDER`; the SVG bytes are those of a fresh drawing.
    runs : sequence of Path or RunFolder, optional
        The runs of a folder of runs, instead of every run folder found below ``path``
        (``cosim compare``: this study's cells, not those an earlier study left there).

    Raises
    ------
    cosim.errors.CosimError
        No such folder, or no run in it.
    """
    from cosim.results import atomic_open

    root = Path(path)
    if runs is not None:
        text = collection_report_html(root, runs, figures=True if figures is None else figures)
    elif is_sweep_folder(root):  # before the run folders: with --timeseries all it holds some
        from cosim.report.sweep_page import sweep_report_html

        text = sweep_report_html(root, draw=figures is not False)
    elif is_run_folder(root):
        run = load_run_folder(root, read_timeseries=False)
        draw = _figures_enabled(run.metadata) if figures is None else figures
        if draw:
            run = load_run_folder(root, data=data)
        text = run_report_html(run, figures=draw, drawn_figures=drawn_figures)
    elif root.is_dir() and (root / "metadata.json").is_file():
        # a run that failed before its first row: metadata only, still worth a report
        run = RunFolder(
            path=root,
            data={},
            columns=(),
            metadata=json.loads((root / "metadata.json").read_text("utf-8")),
            summary=json.loads((root / "summary.json").read_text("utf-8")) if (root / "summary.json").is_file() else {},
        )
        text = run_report_html(run, figures=False)
    else:
        folders = find_run_folders(root)
        text = collection_report_html(root, folders, figures=True if figures is None else figures)
    target = root / REPORT_NAME
    with atomic_open(target, "w") as handle:
        handle.write(text)
    return target
