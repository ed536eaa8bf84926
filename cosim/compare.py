"""The comparison study: every method on the same plant FMU, scenarios and metric code.

``cosim compare SCENARIO.toml [...] -o DIR`` runs each method of
:data:`COMPARISON_METHODS` on each scenario, one :func:`cosim.run.run_scenario` call
per (scenario, method), each in its own run folder ``DIR/<scenario>/<method>/``
(timeseries.csv, metadata.json, summary.json, figures), and writes:

``DIR/comparison.csv``
    One row per scenario x method: identification, status and failure reason, every
    metric of :data:`cosim.metrics.METRIC_NAMES` (the exact float of summary.json,
    written as its shortest round-trip repr), and the method's gains (``H``, ``E`` as
    JSON arrays, ``gains`` as a JSON object taken from the controller's report).
``DIR/comparison.md``
    The same as Markdown tables ready to paste, with the paper's own Table 2 row
    beside ours, and a table of the methods and their gains.
``DIR/<scenario>/overlay_errors.png``, ``overlay_control.png``, ``metrics_bar.png``
    e_d and e_theta of every method on one time axis; their control inputs; a bar
    chart of the metrics.

Choices where the spec is silent
--------------------------------
* A method's controller table *replaces* the scenario's ``[controller]`` table (the
  scenario's own controller choice is what ``cosim run`` uses; the study fixes the
  method), so ``--set controller.*`` is refused: change :data:`COMPARISON_METHODS`.
* The ablations and the adaptive-bound variant use the LMI-designed H (the project's
  recommended setting), so each differs from ``proposed-lmi-H`` in exactly one
  respect; the estimator and fixed-time-term ablations are repeated with H_paper,
  whose weak nominal loop leaves more work to those terms. State feedback is run with both H's, so that what the sliding-mode and
  estimator terms add to the same nominal gain can be read off directly.
* A metric that does not exist is written as a word, never left blank:
  ``t_c`` -> ``"not converged"``; any other missing metric (no ``T_max`` for a
  method, an empty steady window on a short run, a run that failed before its first
  row) -> ``"n/a"``. A failed run is a row with ``status = failed`` and its reason;
  its metrics are those of the rows it recorded (see :mod:`cosim.metrics`).
* With ``--jobs N`` the runs are distributed over N worker processes (started with
  ``spawn``, so no state at all is inherited); the files do not depend on N.
"""

from __future__ import annotations

import concurrent.futures
import copy
import csv
import dataclasses
import io
import json
import math
import multiprocessing
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Iterable, Mapping, Sequence, TextIO

from cosim.errors import CosimError, ScenarioError, UsageError
from cosim.metrics import METRIC_NAMES, METRIC_UNITS, NOT_AVAILABLE, missing_metric_word
from cosim.results import atomic_open, save_figure, write_json
from cosim.scenario import ControllerSettings, FrozenMap, Scenario


# --------------------------------------------------------------------------- the methods


@dataclass(frozen=True)
class ComparisonMethod:
    """One method of the study: a controller method of :mod:`controller` and its options.

    Attributes
    ----------
    id : str
        Name of the method in the study (run folder, table rows), e.g. ``"proposed-lmi-H"``.
    controller_method : str
        The method passed to :func:`controller.make_controller` (one of ``controller.METHODS``).
    options : Mapping[str, Any]
        The controller options (the ``[controller]`` table minus ``method``).
    description : str
        What the method is, for the tables.
    group : str
        ``"proposed"``, ``"baseline"`` or ``"ablation"``.
    """

    id: str
    controller_method: str
    options: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    group: str = "baseline"

    def __post_init__(self) -> None:
        if not self.id or any(c in self.id for c in "/\\ "):
            raise ValueError(f"ComparisonMethod.id = {self.id!r}: expected a non-empty name without '/', '\\' or spaces")
        if self.group not in ("proposed", "baseline", "ablation"):
            raise ValueError(f"ComparisonMethod.group = {self.group!r}: expected 'proposed', 'baseline' or 'ablation'")
        object.__setattr__(self, "options", MappingProxyType(dict(self.options)))

    def controller_table(self) -> dict[str, Any]:
        """The ``[controller]`` table of a scenario running this method."""
        return {"method": self.controller_method, **copy.deepcopy(dict(self.options))}


#: Every method of the study, in table order.
COMPARISON_METHODS: tuple[ComparisonMethod, ...] = (
    ComparisonMethod(
        "proposed-paper-H", "proposed", {"H": "paper"},
        "proposed controller (eq. 17-37) with the paper's H_paper (reproduction)", "proposed",
    ),
    ComparisonMethod(
        "proposed-lmi-H", "proposed", {"H": "lmi"},
        "proposed controller with H from the LMI (eq. 44-45), smooth sign", "proposed",
    ),
    ComparisonMethod(
        "proposed-adaptive-bound", "proposed-adaptive-bound", {"H": "lmi"},
        "Corollary 1: eps_r estimated on line (eq. 46-48), LMI H", "proposed",
    ),
    ComparisonMethod(
        "state-feedback-paper-H", "state-feedback", {"H": "paper"},
        "u = H e alone with H_paper", "baseline",
    ),
    ComparisonMethod(
        "state-feedback-lmi-H", "state-feedback", {"H": "lmi"},
        "u = H e alone with the LMI H", "baseline",
    ),
    ComparisonMethod(
        "lqr", "lqr", {},
        "u = -K e, K from the Riccati equation (Q = I, R = 1e-3)", "baseline",
    ),
    ComparisonMethod(
        "smc", "smc", {},
        "conventional SMC: sigma = E e (Ackermann, poles -1, -2, -3), equivalent control + reaching law, no estimator",
        "baseline",
    ),
    ComparisonMethod(
        "ablation-no-estimator", "proposed", {"H": "lmi", "estimator": False},
        "proposed (LMI H) without u_d: no RBF estimator", "ablation",
    ),
    ComparisonMethod(
        "ablation-no-fixed-time-terms", "proposed", {"H": "lmi", "fixed_time_terms": False},
        "proposed (LMI H) without the a3/a4 fixed-time terms", "ablation",
    ),
    ComparisonMethod(
        "ablation-sign", "proposed", {"H": "lmi", "sign": "sign"},
        "proposed (LMI H) with the discontinuous sign instead of the smooth sign", "ablation",
    ),
    ComparisonMethod(
        "ablation-no-estimator-paper-H", "proposed", {"H": "paper", "estimator": False},
        "proposed (H_paper) without u_d: no RBF estimator", "ablation",
    ),
    ComparisonMethod(
        "ablation-no-fixed-time-terms-paper-H", "proposed", {"H": "paper", "fixed_time_terms": False},
        "proposed (H_paper) without the a3/a4 fixed-time terms", "ablation",
    ),
)

METHOD_IDS: tuple[str, ...] = tuple(m.id for m in COMPARISON_METHODS)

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
    "H_source", "a1", "a2", "a3", "a4", "Phi", "sign", "estimator", "fixed_time_terms", "adaptive_bound",
    "zeta", "eta", "eps_r_hat0", "lqr_Q", "lqr_R", "sliding_poles", "reaching_rate", "switching_gain",
    "poles_A_plus_BH",
)  # fmt: skip

#: Columns of comparison.csv, in order.
CSV_COLUMNS: tuple[str, ...] = (
    ("scenario", "method", "controller_method", "group", "status", "failure")
    + METRIC_NAMES
    + ("wall_time_s", "run_dir", "H", "E", "gains", "description")
)



def select_methods(ids: Iterable[str] | None) -> tuple[ComparisonMethod, ...]:
    """The methods named by ``ids`` (in the order given), all of them for ``None``.

    Raises
    ------
    cosim.errors.ScenarioError
        An unknown or repeated id, naming the valid ones.
    """
    if ids is None:
        return COMPARISON_METHODS
    by_id = {m.id: m for m in COMPARISON_METHODS}
    chosen: list[ComparisonMethod] = []
    for name in ids:
        if name not in by_id:
            hint = " (a scenario file? put --methods after the scenario files)" if name.endswith(".toml") else ""
            raise ScenarioError(
                f"--methods {name!r}: unknown method{hint}; expected some of: {', '.join(METHOD_IDS)}"
            )
        if by_id[name] in chosen:
            raise ScenarioError(f"--methods {name!r}: given twice")
        chosen.append(by_id[name])
    if not chosen:
        raise ScenarioError(f"--methods: no method given; expected some of: {', '.join(METHOD_IDS)}")
    return tuple(chosen)


def method_scenario(scenario: Scenario, method: ComparisonMethod) -> Scenario:
    """The scenario with ``method``'s ``[controller]`` table."""
    controller = ControllerSettings(method=method.controller_method, options=FrozenMap(copy.deepcopy(dict(method.options))))
    return dataclasses.replace(scenario, controller=controller)


# --------------------------------------------------------------------------- one run


@dataclass(frozen=True)
class RunTask:
    """One (scenario, method) run: what a worker process needs, all picklable."""

    scenario_name: str
    method_id: str
    scenario: Scenario
    run_dir: str


@dataclass(frozen=True)
class RunRecord:
    """The outcome of one run, as read back from its run folder.

    Attributes
    ----------
    scenario_name, method_id : str
    status : str
        ``"completed"`` or ``"failed"``.
    failure : str or None
        The reason of a failure, with the time it happened when known.
    summary : dict
        The metrics (summary.json; every metric ``None`` when the run failed before writing it).
    report : dict
        The controller's report (metadata.json), ``{}`` when it has none.
    run_dir : str
    wall_time_s : float
    """

    scenario_name: str
    method_id: str
    status: str
    failure: str | None
    summary: Mapping[str, Any]
    report: Mapping[str, Any]
    run_dir: str
    wall_time_s: float
    notes: Mapping[str, str] = field(default_factory=dict)  # why a metric is missing (summary.json)


def _read_json(path: Path) -> dict | None:
    try:
        with open(path, encoding="utf-8") as handle:
            return json.load(handle)
    except (OSError, ValueError):
        return None


def run_one(task: RunTask) -> RunRecord:
    """Run one method on one scenario; never raises for a failed run (it is recorded).

    The record is read back from the run folder's summary.json and metadata.json,
    so the table shows exactly what the folder holds.
    """
    from cosim.run import run_scenario

    start = time.perf_counter()
    run_dir = Path(task.run_dir)
    error: BaseException | None = None
    try:
        run_scenario(task.scenario, run_dir, progress=False)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # noqa: BLE001 - a failed method is a row, the study goes on
        error = exc
    wall = time.perf_counter() - start
    summary = _read_json(run_dir / "summary.json") or {}
    metadata = _read_json(run_dir / "metadata.json") or {}
    controller = metadata.get("controller") or {}
    report = controller.get("report") or {}
    status = "failed" if error is not None else "completed"
    failure = None
    if error is not None:
        info = metadata.get("failure") or {}
        reason = info.get("reason") or str(error) or type(error).__name__
        when = info.get("time")
        failure = f"{type(error).__name__} at t = {when:g} s: {reason}" if isinstance(when, (int, float)) else (
            f"{type(error).__name__}: {reason}"
        )
    return RunRecord(
        scenario_name=task.scenario_name,
        method_id=task.method_id,
        status=status,
        failure=failure,
        summary={name: summary.get(name) for name in METRIC_NAMES},
        report=report,
        run_dir=str(run_dir),
        wall_time_s=wall,
        notes=summary.get("metric_notes") or {},
    )


# --------------------------------------------------------------------------- table cells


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
    row["wall_time_s"] = f"{record.wall_time_s:.3f}"
    row["run_dir"] = run_dir.as_posix()
    row["H"] = _json_cell(record.report.get("H"))
    row["E"] = _json_cell(record.report.get("E"))
    row["gains"] = _json_cell(gains_of(record.report)) if record.report else NOT_AVAILABLE
    row["description"] = method.description
    return row


def _csv_text(rows: Sequence[Mapping[str, str]]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CSV_COLUMNS, lineterminator="\n")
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


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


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
    header = ["method", "status"] + [title for _, title in MARKDOWN_METRICS]
    lines: list[str] = []
    scenarios = list(dict.fromkeys(r.scenario_name for r in records))
    for scenario in scenarios:
        lines.append(f"#### Scenario `{scenario}`")
        description = scenario_descriptions.get(scenario)
        if description:
            lines.append("")
            lines.append(_md_escape(description) + ".")
        lines.append("")
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "---|" * len(header))
        paper = ["paper, proposed (Table 2: scenario 1, as printed)", "reported"] + [
            PAPER_TABLE2_ROW.get(name, "not reported") for name, _ in MARKDOWN_METRICS
        ]
        lines.append("| " + " | ".join(paper) + " |")
        for record in records:
            if record.scenario_name != scenario:
                continue
            status = record.status if record.failure is None else f"failed: {_md_escape(record.failure)}"
            cells = [f"`{record.method_id}`", status] + [
                _short(name, record.summary.get(name)) for name, _ in MARKDOWN_METRICS
            ]
            lines.append("| " + " | ".join(cells) + " |")
        options = metric_options.get(scenario)
        lines.append("")
        if options is not None:
            lines.append(
                f"t_c: earliest time after which abs(e_d) <= {options['tolerance_e_d']:g} m and "
                f"abs(e_θ) <= {options['tolerance_e_theta']:g} rad to the end; steady: t >= {options['steady_start']:g} s. "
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


# --------------------------------------------------------------------------- figures


def _read_columns(run_dir: str, columns: Sequence[str]):
    path = Path(run_dir) / "timeseries.csv"
    if not path.is_file():
        return None
    import pandas as pd

    try:
        return pd.read_csv(path, usecols=list(columns))
    except (ValueError, OSError, pd.errors.ParserError):
        return None


def _method_colors(methods: Sequence[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab20"]
    # tab20's even entries are ten distinct hues; the odd ones (their light shades) come after
    order = [cmap(i) for i in range(0, 20, 2)] + [cmap(i) for i in range(1, 20, 2)]
    return {m: order[i % len(order)] for i, m in enumerate(methods)}


def overlay_figures(scenario_name: str, records: Sequence[RunRecord], out_dir: Path) -> list[Path]:
    """Write overlay_errors.png, overlay_control.png and metrics_bar.png of one scenario
    (lines thinned to the pixels: :func:`cosim.report.plot.decimate_minmax`)."""
    from matplotlib.figure import Figure

    from cosim.report.plot import pixel_columns, plot_line

    records = [r for r in records if r.scenario_name == scenario_name]
    colors = _method_colors([r.method_id for r in records])
    groups = {m.id: m.group for m in COMPARISON_METHODS}
    # ablations dashed: they mostly lie on top of the method they ablate
    styles = {r.method_id: ("--" if groups.get(r.method_id) == "ablation" else "-") for r in records}
    data = {r.method_id: _read_columns(r.run_dir, ("time", "e_d", "e_theta", "u")) for r in records}
    paths = []

    def label(record: RunRecord) -> str:
        return record.method_id + ("" if record.status == "completed" else f" ({record.status})")

    fig = Figure(figsize=(9.0, 8.0), layout="constrained")
    n_bins = pixel_columns(fig, dpi=110)
    axes = fig.subplots(2, 1, sharex=True)
    fig.suptitle(f"Tracking errors of every method ({scenario_name})")
    for record in records:
        frame = data[record.method_id]
        if frame is None:
            continue
        for ax, column in zip(axes, ("e_d", "e_theta")):
            plot_line(
                ax, frame["time"], frame[column], n_bins=n_bins, lw=0.9, ls=styles[record.method_id],
                color=colors[record.method_id], label=label(record),
            )  # fmt: skip
    for ax, ylabel in zip(axes, ("e_d (m)", "e_θ (rad)")):
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", fontsize="small", ncols=3)
    axes[-1].set_xlabel("time (s)")
    paths.append(save_figure(fig, out_dir / "overlay_errors.png"))

    fig = Figure(figsize=(9.0, 8.0), layout="constrained")
    axes = fig.subplots(2, 1)
    fig.suptitle(f"Control input u of every method ({scenario_name})")
    # the most chattering inputs are drawn first, so they do not hide the others
    def _chattering(record: RunRecord) -> float:
        value = record.summary.get("chattering")
        return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else 0.0

    ranked = sorted(records, key=_chattering, reverse=True)
    layer = {r.method_id: 2.0 + 0.01 * i for i, r in enumerate(ranked)}
    for record in records:
        frame = data[record.method_id]
        if frame is None:
            continue
        color, style = colors[record.method_id], styles[record.method_id]
        z = layer[record.method_id]
        plot_line(axes[0], frame["time"], frame["u"], n_bins=n_bins, lw=0.8, ls=style, color=color,
                  label=label(record), zorder=z)  # fmt: skip
        early = frame["time"] <= frame["time"].iloc[0] + 5.0
        plot_line(axes[1], frame["time"][early], frame["u"][early], n_bins=n_bins, lw=0.8, ls=style, color=color, zorder=z)
    axes[0].set_title("whole run", fontsize="medium")
    axes[1].set_title("first 5 s", fontsize="medium")
    for ax in axes:
        ax.set_ylabel("u (N)")
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", fontsize="small", ncols=3)
    paths.append(save_figure(fig, out_dir / "overlay_control.png"))

    paths.append(save_figure(metrics_bar_figure(scenario_name, records), out_dir / "metrics_bar.png"))
    return paths


#: Metrics of the bar chart (metrics_bar.png), one panel each.
BAR_METRICS: tuple[str, ...] = (
    "rmse_e_d", "rmse_e_theta", "rmse_ss_e_theta", "max_overshoot_e_theta",
    "t_c", "u_max", "u_effort", "chattering",
)  # fmt: skip


def _missing_reasons(name: str, records: Sequence[RunRecord]) -> dict[str, list[str]]:
    """Reason -> methods, for the records whose metric ``name`` is missing."""
    reasons: dict[str, list[str]] = {}
    for record in records:
        word = missing_metric_word(name, record.summary.get(name))
        if word:
            note = (record.notes or {}).get(name) or (
                f"the run failed ({record.failure})" if record.status != "completed" and record.failure else word
            )
            reasons.setdefault(note, []).append(record.method_id)
    return reasons


def metrics_bar_figure(scenario_name: str, records: Sequence[RunRecord]):
    """The bar chart of :data:`BAR_METRICS` of every method of one scenario (a matplotlib
    ``Figure``, not yet drawn).

    Panel titles are the readable metric names with typeset units (N²·s). A metric
    missing for some methods shows its word ("n/a", "not converged") in place of the
    bar; a metric missing for every method gets no panel. Either way the reasons
    (summary.json's ``metric_notes``) are written under the chart.
    """
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    from cosim.report.labels import metric_title, with_unit

    records = [r for r in records if r.scenario_name == scenario_name]
    colors = _method_colors([r.method_id for r in records])

    def label(record: RunRecord) -> str:
        return record.method_id + ("" if record.status == "completed" else f" ({record.status})")

    shown = [name for name in BAR_METRICS if any(not missing_metric_word(name, r.summary.get(name)) for r in records)]
    footnotes = []
    for name in BAR_METRICS:
        for reason, methods in _missing_reasons(name, records).items():
            who = "every method" if len(methods) == len(records) else ", ".join(methods)
            footnotes.append(f"{metric_title(name)}{'' if name in shown else ' (no panel)'}: {who}: {reason}")
    ncols = max(1, min(4, math.ceil(len(shown) / 2))) if shown else 1
    nrows = max(1, math.ceil(len(shown) / ncols))
    height = 0.5 * len(records) * nrows + 3.0 + 0.18 * len(footnotes)
    fig = Figure(figsize=(12.0, height), layout="constrained")
    fig.suptitle(f"Metrics of every method ({scenario_name})")
    if not shown:
        fig.text(0.5, 0.6, "no metric could be computed for any method", ha="center")
    else:
        axes = fig.subplots(nrows, ncols, sharey=True, squeeze=False).ravel()
        for ax in axes[len(shown):]:
            ax.remove()  # no empty panels
        positions = list(range(len(records)))
        for ax, name in zip(axes, shown):
            values = [record.summary.get(name) for record in records]
            words = [missing_metric_word(name, value) for value in values]
            heights = [0.0 if word else float(value) for value, word in zip(values, words)]
            ax.barh(positions, heights, color=[colors[r.method_id] for r in records])
            positive = [height for height, word in zip(heights, words) if not word and height > 0]
            if positive and max(positive) / min(positive) > 100:
                ax.set_xscale("log")
            else:
                # at most 4 ticks, and small or large values as a x10^n offset: the labels of a
                # 0.001-spaced axis (rmse_ss_e_theta) run into each other otherwise
                ax.xaxis.set_major_locator(MaxNLocator(nbins=4))
                ax.ticklabel_format(axis="x", style="sci", scilimits=(-2, 4), useMathText=True)
            for pos, word in zip(positions, words):
                if word:
                    ax.text(0.02, pos, f"{word} (see below)", va="center", transform=ax.get_yaxis_transform(),
                            fontsize="small", color="0.35")  # fmt: skip
            ax.set_title(with_unit(metric_title(name), METRIC_UNITS[name]), fontsize="medium")
            ax.grid(True, axis="x", alpha=0.3)
        for row in range(nrows):
            axes[row * ncols].set_yticks(positions, [label(r) for r in records])
        axes[0].invert_yaxis()
    if footnotes:
        fig.text(0.01, 0.005, "Missing values:\n" + "\n".join(footnotes), fontsize="small", va="bottom",
                 ha="left", wrap=True)  # fmt: skip
        bottom = min(0.5, 0.02 + 0.17 * (len(footnotes) + 1) / height)  # room for the notes (inches -> fraction)
        fig.get_layout_engine().set(rect=(0.0, bottom, 1.0, 1.0 - bottom))
    return fig


# --------------------------------------------------------------------------- README block

README_BEGIN = "<!-- results:begin"
README_END = "<!-- results:end -->"


def replace_readme_block(text: str, block: str, *, source: str = "README") -> str:
    """``text`` with the lines strictly between the results markers replaced by ``block``.

    Raises
    ------
    cosim.errors.CosimError
        The markers are missing, repeated or out of order.
    """
    lines = text.splitlines(keepends=True)
    begins = [i for i, line in enumerate(lines) if line.lstrip().startswith(README_BEGIN)]
    ends = [i for i, line in enumerate(lines) if line.strip() == README_END]
    if len(begins) != 1 or len(ends) != 1 or ends[0] < begins[0]:
        raise CosimError(
            f"{source}: expected exactly one line starting with {README_BEGIN!r} followed by one line "
            f"{README_END!r}; found {len(begins)} and {len(ends)}"
        )
    body = block if block.endswith("\n") else block + "\n"
    return "".join(lines[: begins[0] + 1]) + body + "".join(lines[ends[0] :])


def readme_block(markdown: str, *, figure: str, command: str) -> str:
    """The generated README section: how to regenerate it, the tables and one overlay figure."""
    return (
        "\n"
        "Every method run on the same plant FMU, scenarios and metric code "
        "(`cosim/metrics.py`, defined in `shared/spec/scenarios.md`), regenerated by\n\n"
        f"```sh\n{command}\n```\n\n"
        "Each cell comes from one run folder (`timeseries.csv`, `metadata.json`, `summary.json`); "
        "`comparison.csv` holds the full-precision numbers and every method's gains.\n\n"
        f"![tracking errors of every method]({figure})\n\n"
        f"{markdown}\n"
    )


# --------------------------------------------------------------------------- the study


@dataclass(frozen=True)
class ComparisonResult:
    """What :func:`run_comparison` produced."""

    out_dir: Path
    records: tuple[RunRecord, ...]
    rows: tuple[dict, ...]
    files: tuple[Path, ...]
    markdown: str


def _write_text(path: Path, text: str) -> Path:
    with atomic_open(path, "w") as handle:
        handle.write(text)
    return path


def run_comparison(
    scenarios: Sequence[Scenario],
    out_dir: str | os.PathLike,
    *,
    methods: Sequence[ComparisonMethod] | None = None,
    jobs: int = 1,
    figures: bool = True,
    log: TextIO | None = None,
    isolation: bool = True,
    timeout: float | None = None,
    stall_timeout: float | None = None,
) -> ComparisonResult:
    """Run every method on every scenario and write the comparison files.

    Parameters
    ----------
    scenarios : sequence of Scenario
        From :func:`cosim.scenario.load_scenario`; their names must differ.
    out_dir : path-like
        Folder of the study; run folders go to ``out_dir/<scenario>/<method>/``.
    methods : sequence of ComparisonMethod, optional
        Default :data:`COMPARISON_METHODS`.
    jobs : int
        Number of worker processes (>= 1); 1 runs in this process.
    figures : bool
        Write the overlay figures (the run folders follow each scenario's ``[output].figures``).
    log : text stream, optional
        One line per finished run; ``sys.stderr`` by default.
    isolation : bool
        Run each cell in a child process of a pool of ``jobs`` isolated runners
        (:mod:`cosim.compare_isolated`; default): a crash or hang is a failed row.
        False: the in-process path (``jobs`` = 1) or a ``ProcessPoolExecutor``.
    timeout, stall_timeout : float, optional
        Per cell, with isolation: total wall time and time without progress (s)
        after which the cell's child is killed (see :mod:`cosim.runner`).

    Notes
    -----
    With ``jobs > 1`` the workers are started with ``spawn``, which re-imports the
    caller's main module: a script calling this must do so under
    ``if __name__ == "__main__":`` (and cannot be fed through stdin).

    Returns
    -------
    ComparisonResult

    Raises
    ------
    cosim.errors.ScenarioError
        No scenario, two scenarios with the same name, no method.
    cosim.errors.UsageError
        ``jobs`` is not an integer >= 1.
    cosim.errors.OutputError
        ``out_dir`` is a file, or cannot be created or written (checked before any run).
    """
    methods = tuple(methods) if methods is not None else COMPARISON_METHODS
    if not scenarios:
        raise ScenarioError("no scenario given; expected one or more scenario TOML files")
    if not methods:
        raise ScenarioError("no method selected; expected some of: " + ", ".join(METHOD_IDS))
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise UsageError(f"--jobs {jobs!r}: expected an integer >= 1")
    names = [s.name for s in scenarios]
    for name in names:
        if names.count(name) > 1:
            files = [s.info.file or "?" for s in scenarios if s.name == name]
            raise ScenarioError(
                f"two scenarios are named {name!r} ({', '.join(files)}); their run folders would collide"
            )
        if any(c in name for c in "/\\") or name in (".", ".."):
            raise ScenarioError(f"[scenario].name = {name!r}: cannot be used as a folder name")
    log = sys.stderr if log is None else log
    from cosim.run import prepare_output_dir  # imported here, like run_scenario in run_one

    out = prepare_output_dir(out_dir)  # before any run: a study whose files cannot be kept is not started
    tasks = [
        RunTask(scenario.name, method.id, method_scenario(scenario, method), str(out / scenario.name / method.id))
        for scenario in scenarios
        for method in methods
    ]  # fmt: skip
    by_key: dict[tuple[str, str], RunRecord] = {}

    def done(record: RunRecord) -> None:
        by_key[(record.scenario_name, record.method_id)] = record
        extra = "" if record.failure is None else f": {record.failure}"
        print(
            f"[{len(by_key)}/{len(tasks)}] {record.scenario_name} / {record.method_id}: "
            f"{record.status} in {record.wall_time_s:.1f} s{extra}",
            file=log,
            flush=True,
        )

    if isolation:  # a pool of isolated runners: one crashing cell is one failed row
        from cosim.compare_isolated import run_tasks_isolated
        from cosim.runner import STALL_TIMEOUT

        for record in run_tasks_isolated(tasks, jobs=jobs, timeout=timeout,
                                         stall_timeout=STALL_TIMEOUT if stall_timeout is None else stall_timeout):
            done(record)
    elif jobs == 1:
        for task in tasks:
            done(run_one(task))
    else:
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=context) as pool:
            futures = {pool.submit(run_one, task): task for task in tasks}
            for future in concurrent.futures.as_completed(futures):
                task = futures[future]
                try:
                    record = future.result()
                except Exception as exc:  # the worker itself died: still a row
                    record = RunRecord(
                        task.scenario_name, task.method_id, "failed", f"worker process failed: {type(exc).__name__}: {exc}",
                        {name: None for name in METRIC_NAMES}, {}, task.run_dir, 0.0,
                    )  # fmt: skip
                done(record)
    records = tuple(by_key[(t.scenario_name, t.method_id)] for t in tasks)
    method_by_id = {m.id: m for m in methods}
    rows = tuple(csv_row(r, method_by_id[r.method_id], base_dir=out) for r in records)

    files = [_write_text(out / "comparison.csv", _csv_text(rows))]
    markdown = markdown_tables(
        records,
        methods,
        scenario_descriptions={s.name: s.info.description for s in scenarios},
        metric_options={s.name: dataclasses.asdict(s.metrics) for s in scenarios},
    )
    files.append(_write_text(out / "comparison.md", markdown))
    if figures:
        for name in names:
            files.extend(overlay_figures(name, records, out / name))
    files.append(
        write_json(
            out / "comparison.json",
            {
                "scenarios": {s.name: s.info.file for s in scenarios},
                "methods": [
                    {"id": m.id, "controller": m.controller_table(), "description": m.description, "group": m.group}
                    for m in methods
                ],
                "jobs": jobs,
            },
        )
    )
    from cosim.report import write_report  # issue 12: the study's report.html

    files.append(write_report(out, figures=figures))
    return ComparisonResult(out_dir=out, records=records, rows=rows, files=tuple(files), markdown=markdown)


def copy_atomic(source: Path, target: Path) -> Path:
    """Copy ``source`` to ``target`` atomically."""
    with open(source, "rb") as src, atomic_open(target, "wb") as dst:
        shutil.copyfileobj(src, dst)
    return target


def update_readme(
    readme: str | os.PathLike,
    result: ComparisonResult,
    *,
    command: str,
    figure_path: str | os.PathLike | None = None,
) -> Path:
    """Regenerate the README's results block and copy the first scenario's overlay figure next to it.

    Parameters
    ----------
    readme : path-like
        The README holding the results markers.
    result : ComparisonResult
    command : str
        The command line that regenerates the block (shown in it).
    figure_path : path-like, optional
        Where the figure goes; default ``docs/comparison-<first scenario>.png`` next to the README.
    """
    readme = Path(readme)
    try:
        text = readme.read_text(encoding="utf-8")
    except OSError as exc:
        raise CosimError(f"--readme {str(readme)!r}: cannot read it: {exc}") from None
    first = result.records[0].scenario_name
    source_figure = result.out_dir / first / "overlay_errors.png"
    if not source_figure.is_file():
        raise CosimError(f"{source_figure}: missing; the README block needs the overlay figure (figures disabled?)")
    target = Path(figure_path) if figure_path is not None else readme.parent / "docs" / f"comparison-{first}.png"
    copy_atomic(source_figure, target)
    try:
        link = os.path.relpath(target.resolve(), readme.parent.resolve())
    except ValueError:
        link = str(target.resolve())
    new_text = replace_readme_block(
        text, readme_block(result.markdown, figure=Path(link).as_posix(), command=command), source=str(readme)
    )
    return _write_text(readme, new_text)
