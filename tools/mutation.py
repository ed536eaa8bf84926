"""``make mutation``: mutation testing of the modules where a silent bug costs a user most.

mutmut (pinned in pyproject.toml's test extra; configured in its ``[tool.mutmut]``) copies
the tree into ``mutants/`` and, for each small change it makes to a function in
:data:`SCOPE` (a ``+`` for a ``-``, ``<`` for ``<=``, a constant plus one, an argument
dropped, ...), runs the fast tests that cover that function. A test that fails kills the
mutant; a mutant that every test lets pass has *survived*: a bug of that shape would
slip through.

This script runs mutmut on a fresh copy within a time budget, then writes the score and
every survivor into docs/mutation.md (between its result markers). A survivor is
accepted when ``tools/mutation_accepted.toml`` holds an entry for its function and its
mutated line, with the reason it changes no number a user sees. The exit code is 1 when
a survivor is not accepted, a mutant could not be checked in the budget, or mutmut
failed; else 0.

Usage (from the checkout's root)::

    python tools/mutation.py [--budget SECONDS] [--jobs N] [--keep]
"""

from __future__ import annotations

import argparse
import datetime as dt
import fnmatch
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "mutation.md"
ACCEPTED = ROOT / "tools" / "mutation_accepted.toml"
LOG = ROOT / "mutants" / "mutation.log"
BEGIN = "<!-- mutation results: written by tools/mutation.py (make mutation); do not edit by hand -->"
END = "<!-- end of mutation results -->"

#: Module -> the functions whose mutants count (``Class.method`` for a method).
SCOPE: dict[str, tuple[str, ...]] = {
    # every metric of summary.json
    "cosim.metrics": (
        "rmse",
        "_largest_magnitude",
        "convergence_time",
        "_applied_slice",
        "_column",
        "extract_T_max",
        "compute_metrics",
        "missing_metric_word",
        "MetricOptions.__post_init__",
    ),
    # the unit conversions of a mapping: read, resolved into arrays, applied to inputs and outputs
    "cosim.fmi.mapping": (
        "SignalMap.__post_init__",
        "SignalMap.to_si",
        "SignalMap.from_si",
        "SignalMap.parse",
        "PlantMapping.from_dict",
        "resolve_mapping",
    ),
    "cosim.fmi.buffers": ("SignalBuffers.for_mapping", "SignalBuffers.outputs_to_si"),
    "cosim.fmi.plant": ("FmuPlant.set_inputs",),
    # the loop's error and zero-order hold (the Python loop, the reference of the compiled one)
    "cosim.loop.master": ("Master._python_loop", "Master.times", "_through_hardware", "_command"),
    # a sweep's samples
    "cosim.sweep.sampling": ("_stream_seed", "_random_point", "sobol_base", "design_points", "make_samples"),
    # what a crashed, hung or timed-out run is recorded as, and its metrics
    "cosim.run.isolated": ("describe_failure", "_metrics_of_rows", "finish_abandoned_run", "error_of"),
    # the design checks: what a gain must satisfy before a run uses it
    "controller.design": ("finite_array", "as_system", "_check_physical", "closed_loop_poles", "is_hurwitz"),
    "controller.design_lmi": ("lmi_design", "_check_options", "_solve", "_checked_condition", "_checked_poles"),
    "controller.design_classical": ("lqr_gain",),
    "controller.design_fixed_time": ("fixed_time_bound",),
    "controller.saturation_design": ("lmi_saturation_design", "_problem", "_check", "_initial_errors"),
}

#: What mutmut's exit codes of a mutant's test run mean here (mutmut.stats.status_by_exit_code).
DETECTED = {"killed", "timeout", "segfault", "caught by type check"}
SURVIVED = {"survived", "no tests", "suspicious"}


def mutant_globs() -> list[str]:
    """mutmut's names of the mutants in :data:`SCOPE` (``module.x_function__mutmut_N``)."""
    globs = []
    for module, functions in SCOPE.items():
        for function in functions:
            cls, _, name = function.rpartition(".")
            mangled = f"x\u01c1{cls}\u01c1{name}" if cls else f"x_{name}"
            globs.append(f"{module}.{mangled}__mutmut_*")
    return globs


def function_of(mutant: str) -> str:
    """``cosim.metrics.x_rmse__mutmut_3`` -> ``cosim.metrics.rmse``; methods as ``Class.method``."""
    module, _, mangled = mutant.rpartition(".")
    mangled = mangled.rsplit("__mutmut_", 1)[0]
    if mangled.startswith("x\u01c1"):
        _, cls, name = mangled.split("\u01c1")
        return f"{module}.{cls}.{name}"
    return f"{module}.{mangled[2:]}"


def run_mutmut(jobs: int, budget: float, names: list[str]) -> tuple[int | None, float]:
    """Run mutmut on the mutants ``names`` (names or globs); (its exit code or None when the
    budget ran out, seconds taken)."""
    mutmut = Path(sys.executable).with_name("mutmut")
    (ROOT / "mutants").mkdir(exist_ok=True)
    # every process the tests start (isolated runs' children, sweep workers) imports the
    # mutated copy, as the tests themselves do
    env = {**os.environ, "PYTHONPATH": str(ROOT / "mutants"), "PYTHONDONTWRITEBYTECODE": "1"}
    start = time.monotonic()
    with open(LOG, "w", encoding="utf-8") as log:
        proc = subprocess.Popen(
            [str(mutmut), "run", "--max-children", str(jobs), *names],
            cwd=ROOT,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        try:
            code: int | None = proc.wait(timeout=budget)
        except subprocess.TimeoutExpired:
            # mutmut saves each mutant's result as it comes: stopping it loses only those
            # being tested (its forked workers do not end on SIGINT, so the whole group goes)
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            code = None
    return code, time.monotonic() - start


@dataclass
class Mutant:
    name: str
    source: str  # the mutated file, relative to the root
    status: str
    diff: str = ""

    @property
    def function(self) -> str:
        return function_of(self.name)

    @property
    def changed(self) -> tuple[str, str]:
        """The original and the mutated line of the diff (stripped; several joined by " / ")."""
        lines = [line for line in self.diff.splitlines() if line[:3] not in ("---", "+++")]
        old = " / ".join(line[1:].strip() for line in lines if line.startswith("-"))
        new = " / ".join(line[1:].strip() for line in lines if line.startswith("+"))
        return old, new


def read_results() -> list[Mutant]:
    """The mutants of :data:`SCOPE` with their status, from mutmut's files in mutants/."""
    from mutmut.stats import status_by_exit_code

    globs = mutant_globs()
    mutants = []
    for meta in sorted((ROOT / "mutants").rglob("*.py.meta")):
        source = str(meta.relative_to(ROOT / "mutants"))[: -len(".meta")]
        with open(meta, encoding="utf-8") as handle:
            codes = json.load(handle)["exit_code_by_key"]
        for name, code in codes.items():
            if any(fnmatch.fnmatchcase(name, pattern) for pattern in globs):
                mutants.append(Mutant(name, source, status_by_exit_code[code]))
    return mutants


def add_diffs(mutants: list[Mutant]) -> None:
    from mutmut.mutation.diff_apply import get_diff_for_mutant

    cwd = os.getcwd()
    os.chdir(ROOT)  # mutmut reads mutants/ relative to the working directory
    try:
        for mutant in mutants:
            mutant.diff = get_diff_for_mutant(mutant.name, path=mutant.source)
    finally:
        os.chdir(cwd)


def load_accepted() -> list[dict[str, str]]:
    with open(ACCEPTED, "rb") as handle:
        entries = tomllib.load(handle).get("accepted", [])
    for i, entry in enumerate(entries):
        missing = {"function", "line", "why"} - set(entry)
        if missing:
            raise SystemExit(f"{ACCEPTED}: accepted[{i}] lacks {', '.join(sorted(missing))}")
    return entries


def acceptance(mutant: Mutant, accepted: list[dict[str, str]]) -> dict[str, str] | None:
    _, new = mutant.changed
    for entry in accepted:
        if entry["function"] == mutant.function and entry["line"].strip() == new:
            return entry
    return None


def _cell(text: str) -> str:
    return "`" + text.replace("|", "\\|").replace("`", "'") + "`" if text else "(removed)"


def results_markdown(
    mutants: list[Mutant], accepted: list[dict[str, str]], *, seconds: float, budget: float, jobs: int, finished: bool
) -> tuple[str, list[Mutant]]:
    """The doc's result block, and the survivors that no entry accepts."""
    from importlib.metadata import version

    by_module: dict[str, list[Mutant]] = {}
    for mutant in mutants:
        by_module.setdefault(mutant.name.rsplit(".", 1)[0], []).append(mutant)
    lines = [
        BEGIN,
        "",
        f"Written {dt.datetime.now(dt.UTC).strftime('%Y-%m-%d %H:%M UTC')}, mutmut {version('mutmut')}, "
        + (
            f"{jobs} job(s), {seconds / 60:.1f} min of a {budget / 60:.0f} min budget"
            if seconds
            else "from the results in mutants/ (--report-only)"
        )
        + ("" if finished else " (**not every mutant was checked: those not checked count against the score**)")
        + ".",
        "",
        "| module | mutants | killed | survived (accepted) | not checked | score |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    total = {"n": 0, "killed": 0, "survived": 0, "accepted": 0, "unchecked": 0}
    survivors, open_survivors = [], []
    for module, group in by_module.items():
        killed = sum(m.status in DETECTED for m in group)
        surviving = [m for m in group if m.status in SURVIVED]
        unchecked = len(group) - killed - len(surviving)
        ok = [m for m in surviving if acceptance(m, accepted)]
        survivors += surviving
        open_survivors += [m for m in surviving if not acceptance(m, accepted)]
        score = killed / len(group) if group else 1.0
        lines.append(
            f"| `{module}` | {len(group)} | {killed} | {len(surviving)} ({len(ok)}) | {unchecked} | {score:.1%} |"
        )
        for key, value in (
            ("n", len(group)),
            ("killed", killed),
            ("survived", len(surviving)),
            ("accepted", len(ok)),
            ("unchecked", unchecked),
        ):
            total[key] += value
    score = total["killed"] / total["n"] if total["n"] else 1.0
    lines += [
        f"| **all** | {total['n']} | {total['killed']} | {total['survived']} ({total['accepted']}) | "
        f"{total['unchecked']} | **{score:.1%}** |",
        "",
        "Score: killed (a test failed, or the mutant hung or crashed its test run) over all mutants.",
        "",
    ]
    if open_survivors:
        lines += ["### Survivors not accepted", "", "| mutant | original | mutated | status |", "|---|---|---|---|"]
        for m in open_survivors:
            old, new = m.changed
            lines.append(f"| `{m.name}` | {_cell(old)} | {_cell(new)} | {m.status} |")
        lines.append("")
    lines += ["### Survivors accepted on purpose", ""]
    accepted_survivors = [m for m in survivors if acceptance(m, accepted)]
    if accepted_survivors:
        lines += ["| function | original | mutated | why it is accepted |", "|---|---|---|---|"]
        for m in accepted_survivors:
            old, new = m.changed
            entry = acceptance(m, accepted)
            assert entry is not None
            lines.append(f"| `{m.function}` | {_cell(old)} | {_cell(new)} | {entry['why']} |")
    else:
        lines.append("None.")
    lines += ["", END]
    return "\n".join(lines), open_survivors


def write_doc(block: str) -> None:
    text = DOC.read_text(encoding="utf-8")
    head, sep, rest = text.partition(BEGIN)
    if not sep:
        raise SystemExit(f"{DOC}: no result marker {BEGIN!r}")
    _, sep, tail = rest.partition(END)
    if not sep:
        raise SystemExit(f"{DOC}: no end marker {END!r}")
    tmp = DOC.with_suffix(".md.tmp")
    tmp.write_text(head + block + tail, encoding="utf-8")
    os.replace(tmp, DOC)  # whole or not at all


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--budget", type=float, default=2400.0, help="seconds for mutmut (default 2400)")
    parser.add_argument("--jobs", type=int, default=2, help="mutants tested at once (default 2)")
    parser.add_argument(
        "--keep",
        action="store_true",
        help="reuse mutants/ and run only the mutants not killed there (default: a fresh copy, every mutant)",
    )
    parser.add_argument(
        "--survivors", action="store_true", help="with --keep: run only the survivors (not the mutants not checked)"
    )
    parser.add_argument("--report-only", action="store_true", help="write the doc from mutants/ without running")
    args = parser.parse_args(argv)
    accepted = load_accepted()
    seconds, code = 0.0, 0
    if not args.report_only:
        names = mutant_globs()
        if args.keep:
            # mutmut runs again every mutant named on its command line, and only those
            wanted = SURVIVED if args.survivors else SURVIVED | {"not checked", "check was interrupted by user"}
            names = [m.name for m in read_results() if m.status in wanted]
        else:
            shutil.rmtree(ROOT / "mutants", ignore_errors=True)
        code, seconds = run_mutmut(args.jobs, args.budget, names) if names else (0, 0.0)
    mutants = read_results()
    if not mutants:
        print(f"mutation: no results in mutants/ (mutmut's output: {LOG})", file=sys.stderr)
        return 1
    add_diffs([m for m in mutants if m.status in SURVIVED])
    finished = code is not None and not any(m.status == "not checked" for m in mutants)
    block, open_survivors = results_markdown(
        mutants, accepted, seconds=seconds, budget=args.budget, jobs=args.jobs, finished=finished
    )
    write_doc(block)
    killed = sum(m.status in DETECTED for m in mutants)
    print(
        f"mutation: {killed} of {len(mutants)} mutants killed ({killed / len(mutants):.1%}) in {seconds:.0f} s; "
        f"{len(open_survivors)} survivor(s) not accepted; results in {DOC.relative_to(ROOT)}"
    )
    for m in open_survivors:
        old, new = m.changed
        print(f"  {m.name} ({m.status}): {old}  ->  {new}")
    if code not in (0, None):
        print(f"mutation: mutmut ended with exit code {code}; its output: {LOG}", file=sys.stderr)
        return 1
    if not finished:
        unchecked = sum(m.status not in DETECTED | SURVIVED for m in mutants)
        why = "the budget ran out" if code is None else "an earlier run stopped early (rerun with --keep)"
        print(f"mutation: {unchecked} mutant(s) not checked: {why}", file=sys.stderr)
        return 1
    return 1 if open_survivors else 0


if __name__ == "__main__":
    sys.exit(main())
