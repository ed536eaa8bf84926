"""The comparison study's tables: comparison.csv and comparison.md, cell by cell.

``comparison.csv``
    One row per scenario x method: identification, status and failure reason, every
    metric of :data:`cosim.metrics.METRIC_NAMES` (the exact float of summary.json,
    written as its shortest round-trip repr), and the method's gains (``H``, ``E`` as
    JSON arrays, ``gains`` as a JSON object taken from the controller's report).
``comparison.md``
    The same as Markdown tables ready to paste, with the paper's own Table 2 row
    beside ours, and a table of the methods and their gains.

A metric that does not exist is written as a word, never left blank: ``t_c`` ->
``"not converged"``; any other missing metric (no ``T_max`` for a method, an empty
steady window on a short run, a run that failed before its first row) -> ``"n/a"``.

A scenario's ``[requirements]`` add one column each, after the metrics:
``requirement.<name>`` in comparison.csv holds the robustness (its exact float; > 0
met, in the requirement's unit), ``"not judged"`` for a run that did not complete and
``"n/a"`` for a scenario without that requirement; comparison.md shows the robustness
with the verdict, e.g. ``0.0108 (met)``.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

from cosim.metrics import METRIC_NAMES, NOT_AVAILABLE, missing_metric_word
from cosim.report.labels import METRIC_CAVEATS
from cosim.study.methods import ComparisonMethod
from cosim.study.records import RunRecord

#: The paper's own Table 2 row (scenario 1), as printed there.
PAPER_TABLE2_ROW: Mapping[str, str] = MappingProxyType(
    {
        "T_max": "~106.1",
        "t_c": "~40",
        "ratio_T_max_t_c": "~2.65",
        "rmse_e_theta": "5e-3",
        "max_overshoot_e_theta": "0.34",
    }
)

#: Report keys recorded as the method's gains (besides H and E, which get columns).
GAIN_KEYS: tuple[str, ...] = (
    "H_source",
    "a1",
    "a2",
    "a3",
    "a4",
    "Phi",
    "sign",
    "estimator",
    "fixed_time_terms",
    "adaptive_bound",
    "zeta",
    "eta",
    "eps_r_hat0",
    "lqr_Q",
    "lqr_R",
    "sliding_poles",
    "reaching_rate",
    "switching_gain",
    "poles_A_plus_BH",
)

#: Columns of comparison.csv, in order.
CSV_COLUMNS: tuple[str, ...] = (
    "scenario",
    "method",
    "controller_method",
    "group",
    "status",
    "failure",
    *METRIC_NAMES,
    "wall_time_s",
    "run_dir",
    "H",
    "E",
    "gains",
    "description",
)


def metric_cell(name: str, value: Any) -> str:
    """A metric for comparison.csv: the exact float (shortest repr), or a word when missing."""
    return missing_metric_word(name, value) or repr(float(value))


def _json_cell(value: Any) -> str:
    return NOT_AVAILABLE if value is None else json.dumps(value, separators=(",", ":"))


def gains_of(report: Mapping[str, Any]) -> dict[str, Any]:
    """The gains recorded for a method: the :data:`GAIN_KEYS` present in its report, plus T_max facts."""
    gains = {key: report[key] for key in GAIN_KEYS if key in report}
    estimator = report.get("estimator")
    if isinstance(estimator, Mapping):
        gains["estimator"] = dict(estimator)
    bound = report.get("fixed_time_bound")
    if isinstance(bound, Mapping):
        gains["fixed_time_bound"] = {k: bound[k] for k in ("applicable", "T_max", "alpha", "beta") if k in bound}
    return gains


def csv_row(record: RunRecord, method: ComparisonMethod, *, base_dir: Path | None = None) -> dict[str, str]:
    """One row of comparison.csv: every cell a non-empty string."""
    run_dir = Path(record.run_dir)
    if base_dir is not None:
        try:
            run_dir = run_dir.resolve().relative_to(base_dir.resolve())
        except ValueError:
            pass
    row = {
        "scenario": record.scenario_name,
        "method": method.id,
        "controller_method": method.controller_method,
        "group": method.group,
        "status": record.status,
        "failure": record.failure or "none",
    }
    for name in METRIC_NAMES:
        row[name] = metric_cell(name, record.summary.get(name))
    for name, entry in (record.summary.get("requirements") or {}).items():
        rho = entry.get("robustness")
        row[f"{REQUIREMENT_PREFIX}{name}"] = repr(float(rho)) if rho is not None else str(entry.get("verdict"))
    row["wall_time_s"] = f"{record.wall_time_s:.3f}"
    row["run_dir"] = run_dir.as_posix()
    row["H"] = _json_cell(record.report.get("H"))
    row["E"] = _json_cell(record.report.get("E"))
    row["gains"] = _json_cell(gains_of(record.report)) if record.report else NOT_AVAILABLE
    row["description"] = method.description
    return row


#: The column of requirement NAME in comparison.csv: ``requirement.NAME``.
REQUIREMENT_PREFIX = "requirement."


def csv_text(rows: Sequence[Mapping[str, str]]) -> str:
    """comparison.csv as text: the header of :data:`CSV_COLUMNS` (with a ``requirement.<name>``
    column after the metrics for each requirement any row has), then ``rows``."""
    requirements = list(dict.fromkeys(k for row in rows for k in row if k.startswith(REQUIREMENT_PREFIX)))
    at = CSV_COLUMNS.index(METRIC_NAMES[-1]) + 1
    fieldnames = [*CSV_COLUMNS[:at], *requirements, *CSV_COLUMNS[at:]]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=fieldnames, lineterminator="\n", restval=NOT_AVAILABLE)
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def _short(name: str, value: Any) -> str:
    """A metric for the Markdown table: 4 significant digits, or a word."""
    return missing_metric_word(name, value) or f"{float(value):.4g}"


#: Columns of the Markdown results table: metric name -> header.
MARKDOWN_METRICS: tuple[tuple[str, str], ...] = (
    ("T_max", "T_max (s)"),
    ("t_c", "t_c (s)"),
    ("t_floor", "t_floor (s)"),
    ("ratio_t_c_t_floor", "t_c / t_floor"),
    ("ratio_T_max_t_c", "T_max / t_c"),
    ("rmse_e_theta", "RMSE e_θ (rad)"),
    ("rmse_ss_e_theta", "RMSE e_θ, steady (rad)"),
    ("max_overshoot_e_theta", "max abs(e_θ) (rad)"),
    ("rmse_e_d", "RMSE e_d (m)"),
    ("rmse_ss_e_d", "RMSE e_d, steady (m)"),
    ("u_max", "max abs(u) (N)"),
    ("u_effort", "∫u² dt (N²s)"),
    ("chattering", "chattering (N/s)"),
)


def _t_max_range(name: str, records: Sequence[RunRecord]) -> str:
    """For the T_max note: the range of T_max / t_c over the methods that have both."""
    if name != "T_max":
        return ""
    ratios = [
        float(r.summary["T_max"]) / float(r.summary["t_c"])
        for r in records
        if isinstance(r.summary.get("T_max"), (int, float))
        and isinstance(r.summary.get("t_c"), (int, float))
        and r.summary["t_c"] > 0
    ]
    if not ratios:
        return ""
    span = f"{min(ratios):.3g}" if len(ratios) == 1 else f"{min(ratios):.3g} to {max(ratios):.3g}"
    return f" (here T_max / t_c = {span})"


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _requirement_columns(records: Iterable[RunRecord]) -> dict[str, str]:
    """Requirement name -> its Markdown header (``"force: robustness (N)"``), in order of appearance."""
    out: dict[str, str] = {}
    for record in records:
        for name, entry in (record.summary.get("requirements") or {}).items():
            unit = entry.get("unit")
            out.setdefault(name, f"{name}: robustness" + (f" ({unit})" if unit else ""))
    return out


def _requirement_cell(entry: Mapping[str, Any] | None) -> str:
    if entry is None:
        return NOT_AVAILABLE
    rho = entry.get("robustness")
    return str(entry.get("verdict")) if rho is None else f"{float(rho):.4g} ({entry.get('verdict')})"


def markdown_tables(
    records: Sequence[RunRecord],
    methods: Sequence[ComparisonMethod],
    *,
    scenario_descriptions: Mapping[str, str] | None = None,
    metric_options: Mapping[str, Mapping[str, float]] | None = None,
) -> str:
    """The results as Markdown: one table per scenario (the paper's Table 2 row on top), then the gains.

    ``metric_options`` maps a scenario name to its resolved ``[metrics]`` table
    (tolerances, steady window), stated under its table.
    """
    by_id = {m.id: m for m in methods}
    scenario_descriptions = scenario_descriptions or {}
    metric_options = metric_options or {}
    lines: list[str] = []
    scenarios = list(dict.fromkeys(r.scenario_name for r in records))
    for scenario in scenarios:
        requirements = _requirement_columns(r for r in records if r.scenario_name == scenario)
        header = ["method", "status"] + [title for _, title in MARKDOWN_METRICS] + list(requirements.values())
        lines.append(f"#### Scenario `{scenario}`")
        description = scenario_descriptions.get(scenario)
        if description:
            lines.append("")
            lines.append(_md_escape(description) + ".")
        lines.append("")
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "---|" * len(header))
        paper = (
            ["paper, proposed (Table 2: scenario 1, as printed)", "reported"]
            + [PAPER_TABLE2_ROW.get(name, "not reported") for name, _ in MARKDOWN_METRICS]
            + ["not reported"] * len(requirements)
        )
        lines.append("| " + " | ".join(paper) + " |")
        for record in records:
            if record.scenario_name != scenario:
                continue
            status = record.status if record.failure is None else f"failed: {_md_escape(record.failure)}"
            judged = record.summary.get("requirements") or {}
            cells = (
                [f"`{record.method_id}`", status]
                + [_short(name, record.summary.get(name)) for name, _ in MARKDOWN_METRICS]
                + [_requirement_cell(judged.get(name)) for name in requirements]
            )
            lines.append("| " + " | ".join(cells) + " |")
        options = metric_options.get(scenario)
        lines.append("")
        lines.append("Notes on the metrics:")
        lines.append("")
        scenario_records = [r for r in records if r.scenario_name == scenario]
        for name, title in MARKDOWN_METRICS:
            caveat = METRIC_CAVEATS.get(name)
            if caveat:
                lines.append(
                    f"- {_md_escape(title)}: {_md_escape(caveat)}{_md_escape(_t_max_range(name, scenario_records))}."
                )
        lines.append("")
        if options is not None:
            lines.append(
                f"t_c: earliest time after which abs(e_d) <= {options['tolerance_e_d']:g} m and "
                f"abs(e_θ) <= {options['tolerance_e_theta']:g} rad to the end; "
                f"steady: t >= {options['steady_start']:g} s. "
                "Each method's controller table replaces the scenario file's."
            )
        lines.append("")
    lines.append("#### Methods and gains")
    lines.append("")
    lines.append("| method | controller | description | H | E |")
    lines.append("|---|---|---|---|---|")
    seen: set[str] = set()
    for record in records:
        if record.method_id in seen:
            continue
        seen.add(record.method_id)
        method = by_id[record.method_id]
        H = record.report.get("H")
        E = record.report.get("E")
        fmt = lambda v: NOT_AVAILABLE if v is None else "[" + ", ".join(f"{x:.4g}" for x in v) + "]"  # noqa: E731
        lines.append(
            f"| `{method.id}` | {method.controller_method} | {_md_escape(method.description)} | {fmt(H)} | {fmt(E)} |"
        )
    lines.append("")
    return "\n".join(lines)
