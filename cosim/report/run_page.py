"""The ``report.html`` of one run folder.

It holds the status (a failure with its stage, time and reason, and any write errors),
the plant mapping's check (what was compared with the design model, every finding of a
mapping accepted with ``plausibility = "warn"``, what could not be checked, the FMU
archive's warnings), the metrics with typeset units and, for a metric that could not be computed, why
(summary.json's ``metric_notes``), the requirements' verdicts and robustness (when the
scenario has ``[requirements]``), the paper's Figures 1-5 (a figure the controller has
no signal for is left out and listed with the reason), and the provenance: FMU name,
file, SHA-256, FMI version and interface, package versions, platform, the controller's
method and report, and the resolved scenario.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.metrics import METRIC_NAMES, missing_metric_word
from cosim.report.folders import RunFolder, is_run_folder, load_run_folder
from cosim.report.labels import metric_caveat, metric_title, typeset_unit
from cosim.report.page_kit import (
    REPORT_FIGURE_RENDER,
    REPORT_NAME,
    escape,
    format_value,
    html_page,
    json_details,
    kv_table,
    status_badge,
    svg_img,
)
from cosim.report.run_figures import FIGURE_COLUMNS, render_run_figures
from cosim.results.writes import atomic_open

if TYPE_CHECKING:
    import numpy as np

__all__ = ["run_report_html", "write_run_report"]


def _status_block(metadata: Mapping[str, Any]) -> str:
    status = metadata.get("status") or "unknown"
    parts = [f"<p>Status: {status_badge(status)}</p>"]
    failure = metadata.get("failure")
    if failure:
        when = failure.get("time")
        when_text = f" at t = {when:g} s" if isinstance(when, (int, float)) else ""
        parts.append(
            f"<p>Failed during <b>{escape(failure.get('stage') or '?')}</b>{escape(when_text)}: "
            f"{escape(failure.get('error_type') or '')}: {escape(failure.get('reason') or '')}. "
            "The figures and metrics below are those of the rows recorded before the failure.</p>"
        )
    for error in metadata.get("write_errors") or []:
        parts.append(f'<p class="failed">Writing failed: {escape(error)}</p>')
    return "\n".join(parts)


def _mapping_check(metadata: Mapping[str, Any]) -> str:
    """The mapping's plausibility check (metadata.json's ``plausibility``) and the FMU
    archive's warnings: every finding, and what was not checked, in the user's view."""
    record = metadata.get("plausibility")
    archive_warnings = (metadata.get("fmu") or {}).get("warnings") or []
    if not record and not archive_warnings:
        return ""
    parts = ["<h2>Plant mapping check</h2>"]
    if record:
        mode = record.get("mode")
        if mode == "off":
            parts.append(
                '<p class="note">Not checked: the scenario sets <code>[plant] plausibility = "off"</code>.</p>'
            )
        else:
            checked = ", ".join(record.get("checked") or []) or "nothing"
            parts.append(kv_table([("mode", mode), ("compared", checked)]))
            findings = record.get("findings") or []
            signs_checked = record.get("signs_checked", True)
            accepted = f' (<code>[plant] plausibility = "{escape(mode)}"</code>)'
            if findings:
                parts.append(
                    f'<p class="failed">The mapping is not plausible; the run went ahead all the same{accepted}:</p>'
                    "<ul>" + "".join(f"<li>{escape(f)}</li>" for f in findings) + "</ul>"
                )
            if not signs_checked:
                parts.append(
                    f'<p class="failed">Not checked{accepted}: {escape(record.get("note") or "signs and scales")}</p>'
                )
            elif record.get("note"):
                parts.append(f'<p class="note">{escape(record["note"])}</p>')
            if signs_checked and not findings:
                parts.append("<p>No disagreement with the design model.</p>")
    if archive_warnings:
        parts.append(
            "<p>The FMU archive:</p><ul>" + "".join(f"<li>{escape(w)}</li>" for w in archive_warnings) + "</ul>"
        )
    return "\n".join(parts)


def _note(name: str, notes: Mapping[str, str], summary: Mapping[str, Any]) -> str:
    """A metric row's note: why it is missing (summary.json's ``metric_notes``), else its
    caveat (:func:`cosim.report.labels.metric_caveat`)."""
    return notes.get(name) or metric_caveat(name, summary)


def _metrics_table(summary: Mapping[str, Any]) -> str:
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
            f"<tr><td>{escape(metric_title(name))}</td><td><code>{escape(name)}</code></td>"
            f'<td class="num">{escape(word or format_value(value))}</td>'
            f"<td>{escape(typeset_unit(units.get(name, '')))}</td>"
            f"<td>{escape(_note(name, notes, summary))}</td></tr>"
        )
    rows.append("</table>")
    options = summary.get("metric_options")
    if options:
        rows.append(
            '<p class="note">t_c: earliest time after which |e_d| ≤ '
            f"{escape(format_value(options.get('tolerance_e_d')))} m and "
            f"|e_θ| ≤ {escape(format_value(options.get('tolerance_e_theta')))} rad "
            f"to the end; steady window: t ≥ {escape(format_value(options.get('steady_start')))} s.</p>"
        )
    floor = summary.get("physical_limit") or {}
    if floor.get("u_max") is not None:
        rate = floor.get("rate_max")
        rows.append(
            '<p class="note">t_floor: the least time in which any input with |u| ≤ '
            f"{escape(format_value(floor['u_max']))} N ({escape(floor.get('u_max_source') or '')})"
            + (f" and |du/dt| ≤ {escape(format_value(rate))} N/s" if rate is not None else "")
            + " brings the initial error inside the tolerances and keeps it there"
            + (" for ever" if floor.get("held") else f" for at least {escape(format_value(floor.get('hold')))} s")
            + f", on the design model (a linear programme at a step of {escape(format_value(floor.get('step')))} s). "
            "It ignores "
            + escape(floor.get("ignores") or "the reference, the disturbances and the nonlinearity")
            + ": no controller does better on the plant.</p>"
        )
    return "\n".join(rows)


def requirements_table(requirements: Mapping[str, Any]) -> str:
    """summary.json's ``requirements`` as a table: name, formula, verdict, robustness and its unit, note."""
    rows = [
        "<table><tr><th>requirement</th><th>formula (STL)</th><th>verdict</th><th>robustness</th>"
        "<th>unit</th><th>note</th></tr>"
    ]
    for name, entry in requirements.items():
        verdict = str(entry.get("verdict") or "")
        badge = status_badge("completed" if verdict == "met" else "failed", verdict)
        rows.append(
            f"<tr><td><code>{escape(name)}</code></td><td><code>{escape(entry.get('formula') or '')}</code></td>"
            f'<td>{badge}</td><td class="num">{escape(format_value(entry.get("robustness")))}</td>'
            f"<td>{escape(typeset_unit(entry.get('unit') or ''))}</td><td>{escape(entry.get('note') or '')}</td></tr>"
        )
    rows.append("</table>")
    rows.append(
        '<p class="note">Robustness: the margin by which the run meets the formula (&gt; 0) or violates it '
        "(&lt; 0), in the unit of its comparisons, judged at the communication step (rtamt's discrete-time "
        "semantics); the verdict is the formula's truth on the recorded rows.</p>"
    )
    return "\n".join(rows)


def _provenance(metadata: Mapping[str, Any]) -> str:
    fmu = metadata.get("fmu") or {}
    controller = metadata.get("controller") or {}
    scenario = metadata.get("scenario") or {}
    parts = [
        "<h3>Plant FMU</h3>",
        kv_table(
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
        kv_table([("method", controller.get("method")), ("name", controller.get("name"))]),
    ]
    if controller.get("report"):
        parts.append(json_details("controller report (gains, design facts)", controller.get("report")))
    parts += [
        "<h3>Packages</h3>",
        kv_table(sorted((metadata.get("packages") or {}).items())),
        kv_table([("platform", metadata.get("platform")), ("seeds", json.dumps(metadata.get("seeds") or {}))]),
    ]
    if scenario:
        source = (scenario.get("scenario") or {}).get("file")
        parts.append(json_details(f"resolved scenario{f' ({Path(source).name})' if source else ''}", scenario))
    return "\n".join(parts)


def _figures_enabled(metadata: Mapping[str, Any]) -> bool:
    output = (metadata.get("scenario") or {}).get("output") or {}
    return bool(output.get("figures", True))


def run_report_html(
    run: RunFolder, *, figures: bool = True, drawn_figures: Sequence[tuple[str, str, Any]] | None = None
) -> str:
    """The HTML of one run folder's report (module docstring); ``drawn_figures``: see :func:`write_report`."""
    metadata, summary = run.metadata, run.summary
    name = run.name
    body = [f"<h1>Run {escape(name)}</h1>", _status_block(metadata)]
    description = ((metadata.get("scenario") or {}).get("scenario") or {}).get("description")
    if description:
        body.append(f"<p>{escape(description)}</p>")
    body.append(f'<p class="note">{escape(metadata.get("rows", len(run.data.get("time", ()))))} rows recorded.</p>')
    check = _mapping_check(metadata)
    if check:
        body.append(check)
    body += ["<h2>Metrics</h2>", _metrics_table(summary)]
    if summary.get("requirements"):
        body += ["<h2>Requirements</h2>", requirements_table(summary["requirements"])]
    body.append("<h2>Figures</h2>")
    n_rows = len(run.data.get("time", ()))
    if not figures:
        body.append(
            '<p class="note">Figures not drawn: the scenario sets <code>[output] figures = false</code> '
            "(<code>cosim report DIR</code> draws them).</p>"
        )
    elif n_rows < 2:
        body.append(f'<p class="note">No figures: {n_rows} row(s) recorded.</p>')
    elif drawn_figures is None and any(name not in run.data for name in FIGURE_COLUMNS):
        missing = [name for name in FIGURE_COLUMNS if name not in run.data]
        body.append(
            '<p class="note">Figures not drawn: the time series holds only the columns '
            f"<code>[output] variables</code> chose, without {escape(', '.join(missing))}.</p>"
        )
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
                left_out.append(f"<li>{escape(title)}: {escape(figure)}</li>")
                continue
            body.append(
                f"<figure>{svg_img(figure, ident=stem, alt=title)}<figcaption>{escape(stem)}: "
                f"{escape(title)}</figcaption></figure>"
            )
        if left_out:
            body.append("<p>Figures left out:</p><ul>" + "".join(left_out) + "</ul>")
    body += ["<h2>Provenance</h2>", _provenance(metadata)]
    return html_page(f"cosim report: {name}", "\n".join(body))


def write_run_report(
    path: str | os.PathLike,
    *,
    figures: bool | None = None,
    data: Mapping[str, np.ndarray] | None = None,
    drawn_figures: Sequence[tuple[str, str, Any]] | None = None,
) -> Path:
    """Write ``path/report.html`` for the run folder ``path``; return its path.

    Parameters
    ----------
    path : path-like
        A run folder (timeseries.csv + metadata.json), or the folder of a run that
        failed before its first row (metadata.json only: status and reason).
    figures : bool, optional
        Draw the figures; by default as the run's scenario says (``[output].figures``).
    data : mapping of column name to array, optional
        The run's time series as the caller holds it (the run that has just written
        it), instead of reading timeseries.csv back. Without figures the time series
        is not read at all.
    drawn_figures : sequence of (stem, title, figure or reason), optional
        The run's figures as the caller drew them (for the run's own figure files)
        from the same rows and the scenario's options, so they are not drawn twice:
        :func:`cosim.report.run_figures.render_run_figures`' renderings, among them
        :data:`cosim.report.page_kit.REPORT_FIGURE_RENDER`.
    """
    root = Path(path)
    if is_run_folder(root):
        run = load_run_folder(root, read_timeseries=False)
        draw = _figures_enabled(run.metadata) if figures is None else figures
        if draw:
            run = load_run_folder(root, data=data)
        text = run_report_html(run, figures=draw, drawn_figures=drawn_figures)
    else:
        # a run that failed before its first row: metadata only, still worth a report
        run = RunFolder(
            path=root,
            data={},
            columns=(),
            metadata=json.loads((root / "metadata.json").read_text("utf-8")),
            summary=json.loads((root / "summary.json").read_text("utf-8")) if (root / "summary.json").is_file() else {},
        )
        text = run_report_html(run, figures=False)
    target = root / REPORT_NAME
    with atomic_open(target, "w") as handle:
        handle.write(text)
    return target
