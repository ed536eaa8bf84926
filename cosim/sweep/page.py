"""A sweep's ``report.html``: one self-contained page for ``cosim sweep -o DIR``.

``cosim sweep`` writes it at the end of every campaign (failed samples included), and
``cosim report DIR`` on a sweep folder (one holding ``sweep.json``) writes the same
bytes from the folder's files: ``sweep.json``, ``summary.parquet`` (the summary with
its column types; ``summary.csv`` holds the same rows), the ``runs/<key>/metadata.json``
of each failed sample listed (the stage and time its run recorded) and of the first
finished sample (the FMU's model name and FMI version).

What it holds
-------------
* The campaign: scenario, scenario file (its name), design, seed, samples and runs,
  every swept key with its distribution and the range of values drawn, and the
  resolved base scenario.
* The counts by status (completed, failed, missing: an interrupted sweep) and the
  failures by kind (:func:`cosim.sweep.report.failure_kinds`).
* The robustness table (:func:`cosim.sweep.report.robustness_table`): the share that
  converged, t_c at p50, p90 and p99 (s), the worst case with its parameters; for each
  requirement (sweep.json's), the share met, the smallest robustness and the sample
  with it; and, over the completed samples, each metric's least, median and largest
  value with its unit.
* The sweep's figures (:func:`cosim.sweep.report.sweep_figures`) inlined as
  deterministic SVG, and with ``--design sobol`` the Sobol indices as a table.
* The failed samples, at most :data:`MAX_FAILED_ROWS` in index order: index, key,
  kind, stage and simulated time of the failure (as the run recorded them in its
  metadata.json, else the isolated runner's stage and last progress), the message,
  and the sample's folder ``runs/<key>/`` written out (no link: it holds JSON and,
  with ``--timeseries``, the rows up to the failure).
  Every sample is in ``summary.csv``, which the page names.
* The provenance: the FMU's file name, SHA-256 and size (sweep.json), its model name,
  FMI version and interface (the first finished sample's, ``provenance.json``), and the
  package versions of sweep.json.

Choices
-------
* The page's size does not grow with the sample count beyond the bounded tables: no
  per-sample figure or row (only the failed ones, capped), and the figures rasterize
  their points above :data:`cosim.sweep.report.DENSE_SAMPLES` samples.
* Deterministic and offline as every report (:mod:`cosim.report.page_kit`): no date, no
  absolute path (sweep.json's ``created_utc`` and paths are left out), no external URL.
* Units are those of the metrics (``cosim.metrics.METRIC_UNITS``) and of the swept
  keys (:func:`cosim.sweep.report.parameter_units`: a plant parameter's as the FMU
  declares it, the others' as the scenario file takes them), on every axis.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.errors import CosimError
from cosim.metrics import METRIC_NAMES, METRIC_UNITS
from cosim.report.folders import SWEEP_FILE
from cosim.report.labels import metric_title, typeset_unit
from cosim.report.page_kit import (
    REPORT_NAME,
    escape,
    format_value,
    html_page,
    json_details,
    kv_table,
    status_badge,
    svg_img,
)
from cosim.report.plot import save_figure_as
from cosim.results.writes import atomic_open, write_json, write_text
from cosim.sweep.report import (
    failure_kinds,
    format_robustness,
    format_sobol,
    numeric_parameters,
    parameter_units,
    requirements_table,
    robustness_table,
    sobol_indices,
    sweep_figures,
)
from cosim.sweep.spec import SweepSpec, build_spec

if TYPE_CHECKING:
    from pandas import DataFrame, Series

#: The failed samples listed in the page, at most (the others are in summary.csv).
MAX_FAILED_ROWS = 100
#: A failure message is cut to this many characters in the page (summary.csv has it all).
MAX_MESSAGE_CHARS = 400
SUMMARY_TABLE = "summary.parquet"
#: What the first finished sample's metadata.json said of its FMU (written by cosim.sweep.store).
PROVENANCE_FILE = "provenance.json"
STATUSES = ("completed", "failed", "missing")


@dataclass(frozen=True)
class SweepFolder:
    """A sweep folder, read: its sweep.json, the campaign rebuilt from it, and its summary."""

    path: Path
    document: Mapping[str, Any]
    spec: SweepSpec
    frame: DataFrame  # one row per sample in index order


def _read_document(root: Path) -> dict[str, Any]:
    path = root / SWEEP_FILE
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise CosimError(f"{path}: cannot be read as a sweep's JSON ({exc})") from None
    if not isinstance(document, dict) or not isinstance(document.get("spec"), dict):
        raise CosimError(f"{path}: not a sweep's sweep.json (no 'spec' table)")
    return document


def _spec_of(document: Mapping[str, Any], source: str) -> SweepSpec:

    spec = document["spec"]
    parameters = spec.get("parameters") or {}
    return build_spec(
        None,
        params=[f"{key}={text}" for key, text in parameters.items()],
        samples=spec.get("samples"),
        design=spec.get("design"),
        seed=spec.get("seed"),
        source=source,
    )


def load_sweep_folder(path: str | os.PathLike, *, frame: Any = None) -> SweepFolder:
    """Read a sweep folder: ``sweep.json`` and (unless ``frame`` is given) ``summary.parquet``.

    Raises
    ------
    cosim.errors.CosimError
        sweep.json or the summary is missing or unreadable (the message names the file).
    """
    root = Path(path)
    document = _read_document(root)
    spec = _spec_of(document, str(root / SWEEP_FILE))
    if frame is None:
        import pandas as pd

        table = root / SUMMARY_TABLE
        if not table.is_file():
            raise CosimError(
                f"{table}: no such file; the sweep has not written its summary yet (cosim sweep writes it at the end)"
            )
        try:
            frame = pd.read_parquet(table)
        except (OSError, ValueError) as exc:
            raise CosimError(f"{table}: cannot be read ({exc})") from None
    return SweepFolder(path=root, document=document, spec=spec, frame=frame)


def _units(document: Mapping[str, Any], spec: SweepSpec) -> dict[str, str]:
    """Each swept key's unit (:func:`cosim.sweep.report.parameter_units`, the FMU of sweep.json)."""
    return parameter_units(spec.keys, fmu_path=(document.get("fmu") or {}).get("path"))


def _read_metadata(root: Path, key: str) -> dict[str, Any]:
    try:
        return json.loads((root / "runs" / key / "metadata.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _cell(value: Any) -> Any:
    """A frame's cell as a plain value; None for NA/NaN."""
    if value is None:
        return None
    try:
        import pandas as pd

        if pd.isna(value):
            return None
    except (TypeError, ValueError):
        pass
    return value.item() if hasattr(value, "item") else value


def _first_number(*values: Any) -> float | None:
    for value in values:
        if isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value):
            return float(value)
    return None


def _seconds(value: Any) -> str:
    return "n/a" if value is None else format_value(float(value))


def _campaign(sweep: SweepFolder) -> str:
    document, spec, frame = sweep.document, sweep.spec, sweep.frame
    scenario = ((document.get("identity") or {}).get("scenario")) or {}
    info = scenario.get("scenario") or {}
    runs = document["spec"].get("runs", len(frame))
    samples_meaning = {
        "sobol": f"{spec.samples} base points of Saltelli's scheme, N (D + 2) = {runs} runs",
        "grid": f"the product of the lists: {runs} runs (--samples is not used)",
    }.get(spec.design, f"{spec.samples} samples, {runs} runs")
    source = document.get("scenario_file")
    sampler = (document.get("sampler") or {}).get("seed_sequence")
    parts = [
        kv_table(
            [
                ("scenario", info.get("name")),
                ("scenario file", Path(source).name if source else None),
                ("design", spec.design),
                ("seed", spec.seed),
                ("samples", samples_meaning),
                ("sample i's stream", sampler),
            ]
        )
    ]
    rows = ["<table><tr><th>swept key</th><th>distribution</th><th>design dimension</th><th>values drawn</th></tr>"]
    for key, distribution in spec.parameters:
        drawn = ""
        if key in frame:
            values = frame[key]
            if np.issubdtype(np.asarray(values).dtype, np.number) and len(values):
                drawn = f"{format_value(_cell(values.min()))} … {format_value(_cell(values.max()))}"
            else:
                drawn = f"{values.nunique()} distinct"
        dimension = "yes" if distribution.is_design_dimension else "no (a random-stream seed per sample)"
        rows.append(
            f"<tr><td><code>{escape(key)}</code></td><td><code>{escape(distribution.text)}</code></td>"
            f"<td>{escape(dimension)}</td><td>{escape(drawn)}</td></tr>"
        )
    rows.append("</table>")
    parts.append("".join(rows))
    if scenario:
        parts.append(json_details("base scenario (resolved; each sample sets its swept keys)", scenario))
    return "\n".join(parts)


def _counts(frame: DataFrame, kinds: Series) -> str:
    n = len(frame)
    rows = ["<table><tr><th>status</th><th>samples</th><th>share</th></tr>"]
    for status in STATUSES:
        count = int((frame["status"] == status).sum())
        if count or status != "missing":
            share = f"{100 * count / n:.1f} %" if n else ""
            rows.append(
                f'<tr><td>{status_badge(status)}</td><td class="num">{count}</td><td class="num">{share}</td></tr>'
            )
    rows.append("</table>")
    out = ["".join(rows)]
    failed = frame[frame["status"] == "failed"]
    if len(failed):
        by: dict[str, int] = {}
        for kind in kinds[failed.index]:
            by[str(kind)] = by.get(str(kind), 0) + 1
        table = ["<table><tr><th>failure kind</th><th>samples</th></tr>"]
        table += [f'<tr><td>{escape(kind)}</td><td class="num">{count}</td></tr>' for kind, count in sorted(by.items())]
        out.append("".join(table) + "</table>")
    if (frame["status"] == "missing").any():
        out.append(
            '<p class="note">Missing samples have not run (an interrupted sweep): '
            "the same <code>cosim sweep</code> command into this folder runs them.</p>"
        )
    return "\n".join(out)


def _robustness(sweep: SweepFolder) -> str:

    frame, spec = sweep.frame, sweep.spec
    table = robustness_table(frame, spec)
    share = table["share_converged"]
    parts = [
        "<table><tr><th>samples</th><th>completed</th><th>failed</th><th>converged</th><th>share converged</th>"
        "<th>t_c p50 (s)</th><th>t_c p90 (s)</th><th>t_c p99 (s)</th></tr>"
        f'<tr><td class="num">{table["samples"]}</td><td class="num">{table["completed"]}</td>'
        f'<td class="num">{table["failed"]}</td><td class="num">{table["converged"]}</td>'
        f'<td class="num">{"n/a" if share is None else f"{100 * share:.1f} %"}</td>'
        + "".join(f'<td class="num">{escape(_seconds(table[f"t_c_p{p}"]))}</td>' for p in (50, 90, 99))
        + "</tr></table>"
    ]
    low, high = table.get("t_floor_min"), table.get("t_floor_max")
    floor = _seconds(low) if low == high else f"{_seconds(low)} - {_seconds(high)}"
    parts.append(
        "<table><tr><th>t_floor (s)</th><th>t_c / t_floor p50</th><th>t_c / t_floor p90</th>"
        "<th>t_c / t_floor p99</th></tr>"
        f'<tr><td class="num">{escape(floor)}</td>'
        + "".join(f'<td class="num">{escape(_seconds(table.get(f"t_c_over_t_floor_p{p}")))}</td>' for p in (50, 90, 99))
        + "</tr></table>"
    )
    metrics = ((sweep.document.get("identity") or {}).get("scenario") or {}).get("metrics") or {}
    swept = [k for k in spec.keys if k.startswith("metrics.")]
    parts.append(
        '<p class="note">Converged: completed with a finite t_c, the earliest time after which '
        f"|e_d| ≤ {escape(format_value(metrics.get('tolerance_e_d')))} m and "
        f"|e_θ| ≤ {escape(format_value(metrics.get('tolerance_e_theta')))} rad to the end"
        + (f" (swept here: {escape(', '.join(swept))}, each sample's own)" if swept else "")
        + ". The percentiles are over the converged samples (numpy's linear interpolation). t_floor: the "
        "physical limit, the minimum time any input within the actuator's bound needs on the design model "
        "(no reference, disturbance or nonlinearity: a lower bound).</p>"
    )
    worst = table["worst"]
    if worst is not None:
        when = "never converged" if worst["t_c"] is None else f"t_c = {format_value(worst['t_c'])} s"
        parts.append(
            f"<p>Worst case: sample {worst['index']} (key <code>{escape(worst['key'])}</code>), {escape(when)}.</p>"
        )
        parts.append(kv_table([(key, value) for key, value in worst["parameters"].items()]))
    judged = requirements_table(frame, spec, sweep.document.get("requirements"))
    if judged:
        parts.append(_requirements_html(judged))
    completed = frame[frame["status"] == "completed"]
    rows = [
        "<h3>Metrics over the completed samples</h3>",
        "<table><tr><th>metric</th><th>name</th><th>unit</th><th>samples with a value</th>"
        "<th>least</th><th>median</th><th>largest</th></tr>",
    ]
    for name in METRIC_NAMES:
        if name not in frame:
            continue
        values = completed[name].astype(float).to_numpy()
        values = values[np.isfinite(values)]
        stats = [format_value(float(f(values))) for f in (np.min, np.median, np.max)] if len(values) else ["", "", ""]
        rows.append(
            f"<tr><td>{escape(metric_title(name))}</td><td><code>{escape(name)}</code></td>"
            f"<td>{escape(typeset_unit(METRIC_UNITS.get(name, '')))}</td>"
            f'<td class="num">{len(values)} of {len(completed)}</td>'
            + "".join(f'<td class="num">{escape(s)}</td>' for s in stats)
            + "</tr>"
        )
    rows.append("</table>")
    parts.append("".join(rows))
    return "\n".join(parts)


def _requirements_html(judged: Sequence[Mapping[str, Any]]) -> str:
    rows = [
        "<h3>Requirements</h3><table><tr><th>requirement</th><th>formula (STL)</th><th>met</th>"
        "<th>share met</th><th>least robustness</th><th>unit</th><th>sample with it</th></tr>"
    ]
    for entry in judged:
        least = entry["least"]
        where = ""
        if least is not None:
            params = ", ".join(f"{k} = {format_value(_cell(v))}" for k, v in least["parameters"].items())
            where = f"sample {least['index']} (runs/{least['key']}/, {least['verdict']}): {params}"
        share = entry["share_met"]
        rows.append(
            f"<tr><td><code>{escape(entry['name'])}</code></td>"
            f"<td><code>{escape(entry.get('formula') or '')}</code></td>"
            f'<td class="num">{entry["met"]} of {entry["samples"]}</td>'
            f'<td class="num">{"n/a" if share is None else f"{100 * share:.1f} %"}</td>'
            f'<td class="num">{escape("n/a" if least is None else format_value(least["robustness"]))}</td>'
            f"<td>{escape(typeset_unit(entry.get('unit') or ''))}</td><td>{escape(where)}</td></tr>"
        )
    rows.append("</table>")
    rows.append(
        '<p class="note">Share met: of all samples (a failed sample is not judged, so it does not meet a '
        "requirement). Least robustness: over the samples judged; &lt; 0 is a violation by that margin.</p>"
    )
    return "".join(rows)


def _sobol_table(indices: DataFrame | None) -> str:
    if indices is None:
        return ""
    if not len(indices):
        return '<p class="note">No Sobol index: too few complete groups of D + 2 runs with finite, varying metrics.</p>'
    rows = [
        "<h3>Sobol indices</h3><table><tr><th>metric</th><th>parameter</th><th>S1</th><th>ST</th><th>groups</th></tr>"
    ]
    for row in indices.itertuples():
        rows.append(
            f"<tr><td>{escape(metric_title(row.metric))}</td><td><code>{escape(row.parameter)}</code></td>"
            f'<td class="num">{row.S1:.3f} ± {row.S1_conf:.3f}</td>'
            f'<td class="num">{row.ST:.3f} ± {row.ST_conf:.3f}</td>'
            f'<td class="num">{row.groups}</td></tr>'
        )
    rows.append("</table>")
    rows.append(
        '<p class="note">SALib, calc_second_order = False, estimate ± its 95 % bootstrap half-width; '
        "a group with a failed or non-finite run is left out.</p>"
    )
    return "".join(rows)


def _failed_samples(sweep: SweepFolder, kinds: Series) -> str:
    frame = sweep.frame
    failed = frame[frame["status"] == "failed"]
    pointer = (
        '<p class="note">Every sample (parameters, status, failure details, metrics): <code>summary.csv</code> '
        "(and summary.parquet) in this folder; a failed sample's own files (and, with --timeseries, "
        "a kept sample's): <code>runs/&lt;key&gt;/</code>.</p>"
    )
    if not len(failed):
        return "<p>No sample failed.</p>" + pointer
    rows = [
        '<div class="wide"><table><tr><th>index</th><th>key</th><th>kind</th><th>stage</th>'
        "<th>last time (s)</th><th>message</th><th>folder</th></tr>"
    ]
    for position, row in failed.head(MAX_FAILED_ROWS).iterrows():
        key = str(row["key"])
        # the run's own record first (its stage and time: the isolated runner sees an error
        # the run raised only as it ends), then the summary row (a crash, a hang: the runner's)
        failure = _read_metadata(sweep.path, key).get("failure") or {}
        stage = failure.get("stage") or _cell(row.get("failure_stage"))
        last_time = _first_number(failure.get("time"), _cell(row.get("failure_last_time")))
        message = _cell(row.get("failure_message"))
        if message is None and failure:
            message = f"{failure.get('error_type') or ''}: {failure.get('reason') or ''}".strip(": ")
        message = str(message or "")
        if len(message) > MAX_MESSAGE_CHARS:
            message = message[: MAX_MESSAGE_CHARS - 1] + "…"
        rows.append(
            f'<tr><td class="num">{escape(_cell(row["index"]))}</td><td><code>{escape(key)}</code></td>'
            f"<td>{escape(kinds[position])}</td><td>{escape(stage or '?')}</td>"
            f'<td class="num">{escape("" if last_time is None else format_value(float(last_time)))}</td>'
            f"<td>{escape(message)}</td><td><code>runs/{escape(key)}/</code></td></tr>"
        )
    rows.append("</table></div>")
    more = len(failed) - MAX_FAILED_ROWS
    if more > 0:
        rows.append(f'<p class="note">… and {more} more failed samples, not listed here: see summary.csv.</p>')
    return "".join(rows) + pointer


def _provenance(sweep: SweepFolder) -> str:
    document, frame = sweep.document, sweep.frame
    fmu = document.get("fmu") or {}
    sample_fmu: Mapping[str, Any] = {}
    try:  # what the first finished sample said of its FMU (cosim.sweep.store)
        sample_fmu = json.loads((sweep.path / PROVENANCE_FILE).read_text(encoding="utf-8")).get("fmu") or {}
    except (OSError, ValueError):
        pass
    if not sample_fmu:  # a folder written before provenance.json: the first sample folder that says
        runs = sweep.path / "runs"
        kept = {p.name for p in runs.iterdir()} if runs.is_dir() else set()
        for key in frame.loc[frame["status"] != "missing", "key"]:
            if str(key) in kept:
                sample_fmu = _read_metadata(sweep.path, str(key)).get("fmu") or {}
                if sample_fmu:
                    break
    return "\n".join(
        [
            "<h3>Plant FMU</h3>",
            kv_table(
                [
                    ("file", Path(fmu["path"]).name if fmu.get("path") else None),
                    ("SHA-256", fmu.get("sha256")),
                    ("size (bytes)", fmu.get("bytes")),
                    ("model name", sample_fmu.get("model_name")),
                    ("FMI version", sample_fmu.get("fmi_version")),
                    ("interface used", sample_fmu.get("interface_used")),
                    ("generation tool", sample_fmu.get("generation_tool")),
                ]
            ),
            "<h3>Packages</h3>",
            kv_table(sorted((document.get("packages") or {}).items())),
        ]
    )


def sweep_report_html(
    path: str | os.PathLike,
    *,
    frame: Any = None,
    indices: Any = None,
    figures: Sequence[Any] | None = None,
    draw: bool = True,
) -> str:
    """The HTML of a sweep folder's report (module docstring).

    Parameters
    ----------
    path : path-like
        The sweep folder (``sweep.json``).
    frame : pandas.DataFrame, optional
        The summary as the caller holds it (``cosim sweep``, which has just written
        it), instead of reading summary.parquet back.
    indices : pandas.DataFrame, optional
        ``--design sobol``: :func:`cosim.sweep.report.sobol_indices` as the caller
        computed them; computed here when not given.
    figures : sequence of :class:`cosim.sweep.report.SweepFigure`, optional
        The figures as the caller drew them for their PNG files, from the same frame;
        drawn here when not given (the SVG bytes are those of a fresh drawing).
    draw : bool
        False leaves the figures out (``cosim report --no-figures``).
    """

    sweep = load_sweep_folder(path, frame=frame)
    frame, spec = sweep.frame, sweep.spec
    if spec.design == "sobol" and indices is None:
        indices = sobol_indices(frame, spec)
    kinds = failure_kinds(frame)
    info = (((sweep.document.get("identity") or {}).get("scenario")) or {}).get("scenario") or {}
    name = info.get("name") or sweep.path.name
    n_done = int((frame["status"] == "completed").sum())
    n_failed = int((frame["status"] == "failed").sum())
    n_missing = int((frame["status"] == "missing").sum())
    summary_status = "completed" if n_done == len(frame) else "failed"
    verdict = f"{n_done} of {len(frame)} samples completed, {n_failed} failed" + (
        f", {n_missing} missing" if n_missing else ""
    )
    body = [f"<h1>Sweep of {escape(name)}</h1>"]
    if info.get("description"):
        body.append(f"<p>{escape(info['description'])}</p>")
    body += [
        f"<p>Status: {status_badge(summary_status, verdict)}</p>",
        "<h2>Campaign</h2>",
        _campaign(sweep),
        "<h2>Samples by status</h2>",
        _counts(frame, kinds),
        "<h2>Robustness</h2>",
        _robustness(sweep),
        "<h2>Figures</h2>",
    ]
    if not draw:
        body.append('<p class="note">Figures left out (<code>cosim report --no-figures</code>).</p>')
    else:
        units = _units(sweep.document, spec)
        drawn = sweep_figures(frame, spec, indices=indices, units=units) if figures is None else figures
        for item in drawn:
            body.append(
                f"<figure>{svg_img(item.figure, ident=f'sweep-{item.stem}', alt=item.caption)}"
                f"<figcaption>{escape(item.stem)}: {escape(item.caption)}</figcaption></figure>"
            )
        if not numeric_parameters(frame, spec):
            body.append('<p class="note">No swept key with numeric values: only the ECDF is drawn.</p>')
        elif not any(item.stem.startswith("metric_vs_") for item in drawn):
            body.append(
                '<p class="note">No metric drawn against the parameters: no completed sample has a metric value.</p>'
            )
        if numeric_parameters(frame, spec) and not n_failed:
            body.append('<p class="note">No sample failed: no map of where the failures lie.</p>')
    body.append(_sobol_table(indices))
    body += ["<h2>Failed samples</h2>", _failed_samples(sweep, kinds), "<h2>Provenance</h2>", _provenance(sweep)]
    return html_page(f"cosim report: sweep {name}", "\n".join(part for part in body if part))


def write_sweep_page(path: str | os.PathLike, **options: Any) -> Path:
    """Write ``path/report.html`` (:func:`sweep_report_html`, same options) atomically; return its path."""
    text = sweep_report_html(path, **options)
    target = Path(path) / REPORT_NAME
    with atomic_open(target, "w") as handle:
        handle.write(text)
    return target


def write_sweep_report(
    out_dir: str | os.PathLike, spec: SweepSpec, frame: DataFrame, *, html: bool = True
) -> list[Path]:
    """Write the robustness table, the figures, (sobol) the indices and ``report.html``
    into ``out_dir``; return the files.

    Each figure is drawn once, for its PNG and for report.html
    (:func:`write_sweep_page`), which is the page
    ``cosim report DIR`` writes from the folder.
    """
    out = Path(out_dir)
    try:
        requirements = _read_document(out).get("requirements")
    except CosimError:  # no sweep.json (a summary written elsewhere): the names from the frame
        requirements = None
    table = robustness_table(frame, spec, requirements)
    files = [write_json(out / "robustness.json", table), write_text(out / "robustness.md", format_robustness(table))]
    indices = None
    if spec.design == "sobol":
        indices = sobol_indices(frame, spec)
        files.append(write_text(out / "sobol.csv", indices.to_csv(index=False)))
        files.append(write_text(out / "sobol.md", format_sobol(indices)))
    try:
        units = _units(_read_document(out), spec)
    except CosimError:  # no sweep.json (yet): the parameter axes say "unit unknown"
        units = None
    drawn = sweep_figures(frame, spec, indices=indices, units=units)
    (out / "figures").mkdir(exist_ok=True)
    for item in drawn:
        files.append(save_figure_as(item.figure, out / "figures" / f"{item.stem}.png", dpi=item.dpi))
    if html:
        files.append(write_sweep_page(out, frame=frame, indices=indices, figures=drawn))
    return files
