"""What a falsification shows: falsification.json and .md, the search figure, and report.html.

``falsification.json``
    The requirement (name, formula, unit), the box, the optimiser, seed, population,
    budget; each trial's outcome (falsified, simulations used, failed evaluations, the
    least robustness with its evaluation and parameters, its scenario file); and
    ARCH-COMP's figures over the trials: how many falsified, the falsification rate,
    and the mean and median number of simulations of the trials that falsified.
``figures/search.png``
    The robustness of each evaluation against its number in the trial (one colour per
    trial, a cross for a failed evaluation, drawn at the top), the least robustness so
    far as a step line, and the zero line: below it, violated.
``report.html``
    One self-contained page (the report kit of :mod:`cosim.report.page_kit`): the search's
    set-up, ARCH-COMP's figures, the trials, the figure, and the parameters of each
    counterexample (or least robust evaluation) with its scenario file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.falsify.campaign import PreparedFalsification
from cosim.falsify.trials import FalsificationOutcome, Trial, write_scenario_files
from cosim.report.labels import typeset_unit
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

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def falsification_table(prepared: PreparedFalsification, outcome: FalsificationOutcome) -> dict[str, Any]:
    """The content of falsification.json (module docstring)."""
    requirement = prepared.requirement
    return {
        "requirement": {"name": requirement.name, "formula": requirement.formula, "unit": requirement.unit},
        "box": {key: dist.text for key, dist in prepared.spec.parameters},
        "optimiser": prepared.optimiser,
        "seed": prepared.seed,
        "population": outcome.document["identity"]["population"],
        **({"sigma0": prepared.sigma0} if prepared.optimiser == "cmaes" else {}),
        "budget": prepared.budget,
        "arch_comp": outcome.arch_comp(),
        "trials": [trial.to_dict() for trial in outcome.trials],
        "simulations_run_now": outcome.ran,
    }


def _number(value: Any, unit: str = "") -> str:
    if value is None:
        return "n/a"
    return f"{value:.4g}{(' ' + unit) if unit else ''}"


def format_falsification(table: Mapping[str, Any]) -> str:
    """falsification.json as Markdown."""
    requirement, arch = table["requirement"], table["arch_comp"]
    unit = requirement.get("unit") or ""
    rate = arch["falsification_rate"]
    lines = [
        f"Requirement `{requirement['name']}`: `{requirement['formula']}` (robustness in {unit or 'its unit'})",
        "",
        f"Search: {table['optimiser']}, seed {table['seed']}, population {table['population']}, "
        f"budget {table['budget']} simulations per trial; box: "
        + ", ".join(f"{k} = {v}" for k, v in table["box"].items()),
        "",
        "| trials | falsified | falsification rate | mean simulations | median simulations |",
        "|---:|---:|---:|---:|---:|",
        f"| {arch['trials']} | {arch['falsified']} | {'n/a' if rate is None else f'{100 * rate:.0f} %'} | "
        f"{_number(arch['mean_simulations'])} | {_number(arch['median_simulations'])} |",
        "",
        "(mean and median over the trials that falsified, as ARCH-COMP reports them)",
        "",
        "| trial | seed | falsified | simulations | failed | least robustness | parameters | scenario file |",
        "|---:|---:|---|---:|---:|---:|---|---|",
    ]
    for trial in table["trials"]:
        least = trial["least"] or {}
        params = ", ".join(
            f"{k.split('.')[-1]} = {v:.6g}" if isinstance(v, float) else f"{k.split('.')[-1]} = {v}"
            for k, v in (least.get("parameters") or {}).items()
        )
        lines.append(
            f"| {trial['trial']} | {trial['seed']} | {'yes' if trial['falsified'] else 'no'} | "
            f"{trial['simulations']} | {trial['failed_evaluations']} | {_number(trial['least_robustness'], unit)} | "
            f"{params or 'n/a'} | {trial['scenario_file'] or 'n/a'} |"
        )
    return "\n".join(lines) + "\n"


def search_figure(trials: Sequence[Trial], requirement: str, unit: str) -> Figure:
    """Robustness against evaluation, per trial, with the least so far and the zero line."""
    from cosim.report.plot import new_figure

    fig, axes = new_figure(1, 1, width=7.0, height=3.8, title=f"search for a violation of {requirement}")
    ax = axes[0][0]
    finite = [e.robustness for t in trials for e in t.evaluations if e.robustness is not None]
    top = max(finite) if finite else 1.0
    for trial in trials:
        xs = [e.evaluation for e in trial.evaluations if e.robustness is not None]
        ys = [e.robustness for e in trial.evaluations if e.robustness is not None]
        (dots,) = ax.plot(
            xs, ys, "o", ms=3.5, label=f"trial {trial.trial}" + (" (falsified)" if trial.falsified else "")
        )
        best, running = [], math.inf
        for y in ys:
            running = min(running, float(y))
            best.append(running)
        if xs:
            ax.step(xs, best, where="post", color=dots.get_color(), lw=1.0, alpha=0.8)
        failed = [e.evaluation for e in trial.evaluations if e.robustness is None]
        if failed:
            ax.plot(failed, [top] * len(failed), "x", color=dots.get_color(), ms=6)
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel("evaluation (simulation) within the trial")
    ax.set_ylabel(f"robustness ({typeset_unit(unit)})" if typeset_unit(unit) else "robustness")
    ax.grid(alpha=0.3)
    if len(trials) <= 10:
        ax.legend(fontsize=7)
    return fig


def _page(
    prepared: PreparedFalsification, outcome: FalsificationOutcome, table: Mapping[str, Any], figure: Figure
) -> str:
    requirement, arch = table["requirement"], table["arch_comp"]
    unit = requirement.get("unit") or ""
    name = prepared.base_scenario.name
    falsified = arch["falsified"]
    verdict = (
        f"falsified in {falsified} of {arch['trials']} trial(s)"
        if falsified
        else f"not falsified in {arch['trials']} trial(s) of {table['budget']} simulations"
    )
    body = [
        f"<h1>Falsification of {escape(requirement['name'])} on {escape(name)}</h1>",
        f"<p>Status: {status_badge('failed' if falsified else 'completed', verdict)}</p>",
        f"<p>Requirement: <code>{escape(requirement['formula'])}</code> (robustness in "
        f"{escape(typeset_unit(unit) or 'its unit')}; &lt; 0: violated).</p>",
        "<h2>Search</h2>",
        kv_table(
            [
                ("optimiser", table["optimiser"]),
                ("seed (trial t: seed + t)", table["seed"]),
                ("population (points per generation)", table["population"]),
                ("CMA-ES initial step (box units)", table.get("sigma0")),
                ("budget (simulations per trial)", table["budget"]),
                ("scenario file", Path(prepared.source).name),
            ]
        ),
        "<table><tr><th>searched key</th><th>box</th></tr>"
        + "".join(
            f"<tr><td><code>{escape(k)}</code></td><td><code>{escape(v)}</code></td></tr>"
            for k, v in table["box"].items()
        )
        + "</table>",
        "<h2>ARCH-COMP figures</h2>",
        kv_table(
            [
                ("trials", arch["trials"]),
                ("falsified", arch["falsified"]),
                (
                    "falsification rate",
                    None if arch["falsification_rate"] is None else f"{100 * arch['falsification_rate']:.0f} %",
                ),
                ("mean simulations (falsified trials)", _number(arch["mean_simulations"])),
                ("median simulations (falsified trials)", _number(arch["median_simulations"])),
            ]
        ),
        "<h2>The search</h2>",
        f"<figure>{svg_img(figure, ident='falsify-search', alt='robustness against evaluation')}"
        "<figcaption>search: each evaluation's robustness (a cross at the top: a failed evaluation), "
        "the least so far (step line), zero (below it: violated)</figcaption></figure>",
        "<h2>Trials</h2>",
    ]
    body.append(_trials_table(table["trials"]))
    body.append("<h2>Counterexamples</h2>")
    body += _counterexamples(table["trials"], unit)
    body += _failed_evaluations(outcome)
    body.append(
        '<p class="note">Every evaluation (parameters, status, metrics, robustness): <code>summary.csv</code>; '
        "its files: <code>runs/&lt;key&gt;/</code>.</p>"
    )
    body.append(json_details("base scenario (resolved; each evaluation sets the searched keys)", prepared.base))
    return html_page(f"cosim report: falsification {requirement['name']}", "\n".join(body))


def _trials_table(trials: list[dict[str, Any]]) -> str:
    """The table of the trials: one row each."""
    rows = [
        "<table><tr><th>trial</th><th>seed</th><th>falsified</th><th>simulations</th><th>failed</th>"
        "<th>least robustness</th><th>at evaluation</th><th>scenario file</th></tr>"
    ]
    for trial in trials:
        least = trial["least"] or {}
        rows.append(
            f'<tr><td class="num">{trial["trial"]}</td><td class="num">{trial["seed"]}</td>'
            f'<td>{"yes" if trial["falsified"] else "no"}</td><td class="num">{trial["simulations"]}</td>'
            f'<td class="num">{trial["failed_evaluations"]}</td>'
            f'<td class="num">{escape(format_value(trial["least_robustness"]))}</td>'
            f'<td class="num">{escape(least.get("evaluation", ""))}</td>'
            f"<td><code>{escape(trial['scenario_file'] or '')}</code></td></tr>"
        )
    rows.append("</table>")
    return "".join(rows)


def _counterexamples(trials: list[dict[str, Any]], unit: str) -> list[str]:
    """Each trial's least robust evaluation (its counterexample when falsified) and its replay."""
    body = []
    shown = False
    for trial in trials:
        least = trial["least"]
        if not least:
            continue
        shown = True
        title = "counterexample" if trial["falsified"] else "least robust evaluation (no violation found)"
        body.append(
            f"<h3>Trial {trial['trial']}: {escape(title)}, robustness {escape(format_value(least['robustness']))} "
            f"{escape(typeset_unit(unit))}</h3>"
        )
        body.append(kv_table(list(least["parameters"].items())))
        if trial["scenario_file"]:
            body.append(
                f'<p class="note"><code>cosim run {escape(trial["scenario_file"])} -o DIR</code> replays it.</p>'
            )
    if not shown:
        body.append('<p class="note">No evaluation was judged (every one failed).</p>')
    return body


def _failed_evaluations(outcome: FalsificationOutcome) -> list[str]:
    """The section of the evaluations that did not complete (the first 100), none when all did."""
    failures = [e for t in outcome.trials for e in t.evaluations if e.status != "completed"]
    if not failures:
        return []
    return [
        "<h2>Failed evaluations</h2>",
        "<table><tr><th>trial</th><th>evaluation</th><th>key</th><th>message</th></tr>"
        + "".join(
            f'<tr><td class="num">{e.trial}</td><td class="num">{e.evaluation}</td>'
            f"<td><code>{escape(e.key)}</code></td>"
            f"<td>{escape((e.failure or '')[:400])}</td></tr>"
            for e in failures[:100]
        )
        + "</table>",
    ]


def write_falsification_report(
    prepared: PreparedFalsification, outcome: FalsificationOutcome, out_dir: str | Path
) -> list[Path]:
    """Write falsification.json and .md, the counterexample scenario files, figures/search.png
    and report.html into ``out_dir``; return the files."""
    out = Path(out_dir)
    files = write_scenario_files(prepared, outcome, out)
    table = falsification_table(prepared, outcome)
    files += [
        write_json(out / "falsification.json", table),
        write_text(out / "falsification.md", format_falsification(table)),
    ]
    figure = search_figure(outcome.trials, prepared.requirement.name, prepared.requirement.unit)
    (out / "figures").mkdir(exist_ok=True)
    files.append(save_figure_as(figure, out / "figures" / "search.png", dpi=100))
    target = out / REPORT_NAME
    with atomic_open(target, "w") as handle:
        handle.write(_page(prepared, outcome, table, figure))
    files.append(target)
    return files
