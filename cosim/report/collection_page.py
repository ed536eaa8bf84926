"""The ``report.html`` of a folder of runs (``cosim compare``, any folder holding run folders).

One table of every run (status and metrics, linking the run's own report.html when
present), and per group of runs (runs sharing a parent folder, e.g. one scenario of a
comparison) the overlay of e_d, e_theta and u and the metrics bar chart.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from cosim.metrics import METRIC_NAMES, missing_metric_word
from cosim.report.bars import BarRow, metrics_bar_figure
from cosim.report.folders import RunFolder, find_run_folders, load_run_folder
from cosim.report.labels import METRIC_CAVEATS, metric_title, typeset_unit
from cosim.report.page_kit import REPORT_NAME, escape, format_value, html_page, svg_img
from cosim.report.plot import labels_of, plot_columns
from cosim.results.writes import atomic_open

__all__ = ["collection_report_html", "write_collection_report"]


def _group_figures(group: str, runs: Sequence[RunFolder], labels: Sequence[str], ident: str) -> list[str]:
    out = []
    drawable = [(label, r.data) for label, r in zip(labels, runs, strict=True) if len(r.data.get("time", ())) >= 2]
    columns = [c for c in ("e_d", "e_theta", "u") if all(c in data for _, data in drawable)]
    if columns and drawable:
        fig = plot_columns(drawable, columns, units=runs[0].units, title=f"Every run of {group}", width=9.0)
        out.append(
            f"<figure>{svg_img(fig, ident=f'overlay-{ident}', alt=f'overlay {group}')}"
            f"<figcaption>{escape(', '.join(columns))} of every run of {escape(group)}</figcaption></figure>"
        )
    rows = [
        BarRow(
            label,
            str(r.metadata.get("status") or "unknown"),
            r.summary,
            (r.metadata.get("failure") or {}).get("reason"),
        )
        for label, r in zip(labels, runs, strict=True)
    ]
    fig = metrics_bar_figure(group, rows)
    out.append(
        f"<figure>{svg_img(fig, ident=f'metrics-{ident}', alt=f'metrics {group}')}"
        f"<figcaption>metrics of every run of {escape(group)}</figcaption></figure>"
    )
    return out


def collection_report_html(root: Path, folders: Sequence[Path | RunFolder], *, figures: bool = True) -> str:
    """The HTML of a folder of runs (module docstring); a run given as a :class:`RunFolder`
    is used as it is, unlinked (a cell that failed before writing its folder: status and
    reason only; the folder may hold an earlier run's report.html)."""
    runs = [p if isinstance(p, RunFolder) else load_run_folder(p) for p in folders]
    paths = [r.path for r in runs]
    rel = [p.resolve().relative_to(root.resolve()).as_posix() for p in paths]
    n_failed = sum(1 for r in runs if r.metadata.get("status") != "completed")
    body = [
        f"<h1>Results in {escape(root.name)}</h1>",
        f"<p>{len(runs)} runs, {n_failed} not completed.</p>",
        "<h2>Every run</h2>",
    ]
    units: dict[str, str] = next((dict(r.summary["units"]) for r in runs if r.summary.get("units")), {})

    def _head(n: str) -> str:
        unit = typeset_unit(units.get(n, ""))
        return f"<th>{escape(metric_title(n))}" + (f" ({escape(unit)})" if unit else "") + "</th>"

    header = "".join(_head(n) for n in METRIC_NAMES)
    rows = [f'<div class="wide"><table><tr><th>run</th><th>status</th>{header}</tr>']
    for run, path, name, given in zip(runs, paths, rel, [isinstance(p, RunFolder) for p in folders], strict=True):
        own_report = not given and (path / REPORT_NAME).is_file()
        link = f'<a href="{escape(name)}/{REPORT_NAME}">{escape(name)}</a>' if own_report else escape(name)
        failure = run.metadata.get("failure") or {}
        status = escape(run.metadata.get("status") or "unknown") + (
            f": {escape(failure.get('reason'))}" if failure else ""
        )
        notes = run.summary.get("metric_notes") or {}
        cells = "".join(
            f'<td class="num" title="{escape(notes.get(n, ""))}">'
            f"{escape(missing_metric_word(n, run.summary.get(n)) or format_value(run.summary.get(n)))}</td>"
            if run.summary
            else "<td></td>"  # no metrics at all: not a run that did not converge
            for n in METRIC_NAMES
        )
        rows.append(f"<tr><td>{link}</td><td>{status}</td>{cells}</tr>")
    rows.append("</table></div>")
    body += rows
    by_note: dict[str, list[str]] = {}
    for run, name in zip(runs, rel, strict=True):
        for metric, note in (run.summary.get("metric_notes") or {}).items():
            by_note.setdefault(f"{metric_title(metric)}: {note}", []).append(name)
    notes = [
        f"{note} ({'every run' if len(names) == len(runs) else ', '.join(names)})"
        for note, names in sorted(by_note.items())
    ]
    if notes:
        body.append(
            "<p>Why some metrics are missing:</p><ul>" + "".join(f"<li>{escape(n)}</li>" for n in notes) + "</ul>"
        )
    caveats = [(n, METRIC_CAVEATS[n]) for n in METRIC_NAMES if n in METRIC_CAVEATS]
    body.append(
        "<p>How to read the metrics:</p><ul>"
        + "".join(f"<li>{escape(metric_title(n))}: {escape(c)}</li>" for n, c in caveats)
        + "</ul>"
    )
    if figures:
        groups: dict[str, list[int]] = {}
        for i, name in enumerate(rel):
            groups.setdefault(str(Path(name).parent) if "/" in name else ".", []).append(i)
        for g, (group, members) in enumerate(groups.items()):
            title = root.name if group == "." else group
            body.append(f"<h2>{escape(title)}</h2>")
            labels = labels_of([paths[i] for i in members])
            body += _group_figures(title, [runs[i] for i in members], labels, str(g))
    return html_page(f"cosim report: {root.name}", "\n".join(body))


def write_collection_report(
    path: str | os.PathLike, *, runs: Sequence[Path | RunFolder] | None = None, figures: bool = True
) -> Path:
    """Write ``path/report.html`` for a folder of runs; return its path.

    ``runs``: the runs to show, instead of every run folder found below ``path``
    (``cosim compare``: this study's cells, not those an earlier study left there).
    """
    root = Path(path)
    text = collection_report_html(root, find_run_folders(root) if runs is None else runs, figures=figures)
    target = root / REPORT_NAME
    with atomic_open(target, "w") as handle:
        handle.write(text)
    return target
