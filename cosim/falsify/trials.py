"""A falsification's trials: search, evaluate on the sweep's engine, keep every evaluation.

:func:`run_falsification` runs each trial (trial t searches with seed ``seed + t``):
the optimiser asks for a generation of points, each point becomes a scenario (the
base with the swept keys set), and the evaluations not in the folder's journal yet run
as isolated samples on the sweep's Dask engine (:func:`cosim.sweep.engine.run_tasks`:
one child process per worker, a crash, hang or timeout a failed evaluation with its
cause). The store is the sweep's (:class:`cosim.sweep.store.SweepStore`, under
``falsify.json``): an evaluation's key is its resolved scenario's hash with the FMU's,
and its run folder and journal line are written when it ends. A trial stops at its
first violation (the first evaluation, in the order the optimiser asked for them,
whose verdict is "violated") or when it has used its budget of simulations.

Since the optimisers are deterministic given their seed and the robustness told to
them, the same command into the same folder replays the search from the journal and
runs only what is missing: a falsification killed midway resumes where it was, and one
that has ended is reported again without a simulation. ``--budget`` and ``--trials``
are not part of the search's identity: a larger budget continues the trials that ended
at the budget, more trials add trials.

The folder's layout is :mod:`cosim.falsify.campaign`'s.
"""

from __future__ import annotations

import copy
import os
import statistics
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.falsify.campaign import FALSIFY_FILE, Candidate, PreparedFalsification, falsify_document
from cosim.falsify.search import make_optimiser
from cosim.sweep.store import SweepStore


@dataclass
class Evaluation:
    """One simulation of a trial, in the order its optimiser asked for it."""

    trial: int
    evaluation: int  # 1, 2, ... within the trial
    generation: int
    key: str
    values: dict[str, Any]
    status: str  # completed, failed
    robustness: float | None
    verdict: str  # met, violated, not judged
    failure: str | None = None
    scenario: dict[str, Any] | None = field(default=None, repr=False)  # the resolved tables it ran

    def row(self, index: int) -> dict[str, Any]:
        return {
            "index": index,
            "trial": self.trial,
            "evaluation": self.evaluation,
            "generation": self.generation,
            "key": self.key,
            **self.values,
        }


@dataclass
class Trial:
    """One trial's search and what it found."""

    trial: int
    seed: int
    evaluations: list[Evaluation] = field(default_factory=list)
    falsified: bool = False
    scenario_file: str | None = None

    @property
    def simulations(self) -> int:
        """Simulations used: to the first violation included, else the budget's."""
        return len(self.evaluations)

    @property
    def least(self) -> Evaluation | None:
        judged = [e for e in self.evaluations if e.robustness is not None]
        return min(judged, key=lambda e: e.robustness if e.robustness is not None else np.inf) if judged else None

    def to_dict(self) -> dict[str, Any]:
        least = self.least
        return {
            "trial": self.trial,
            "seed": self.seed,
            "falsified": self.falsified,
            "simulations": self.simulations,
            "failed_evaluations": sum(1 for e in self.evaluations if e.status != "completed"),
            "least_robustness": None if least is None else least.robustness,
            "least": None
            if least is None
            else {
                "evaluation": least.evaluation,
                "key": least.key,
                "robustness": least.robustness,
                "verdict": least.verdict,
                "parameters": dict(least.values),
            },
            "scenario_file": self.scenario_file,
        }


@dataclass
class FalsificationOutcome:
    """What :func:`run_falsification` did: the trials, the summary frame, the ran count, the figures."""

    trials: list[Trial]
    frame: Any
    ran: int
    document: dict[str, Any]

    def arch_comp(self) -> dict[str, Any]:
        """ARCH-COMP's figures: trials falsified, falsification rate, simulations needed (mean, median)
        over the trials that falsified."""
        needed = [t.simulations for t in self.trials if t.falsified]
        return {
            "trials": len(self.trials),
            "falsified": len(needed),
            "falsification_rate": len(needed) / len(self.trials) if self.trials else None,
            "mean_simulations": statistics.fmean(needed) if needed else None,
            "median_simulations": float(statistics.median(needed)) if needed else None,
        }


def _judgement(line: Mapping[str, Any] | None, requirement: str) -> tuple[str, float | None, str, str | None]:
    """(status, robustness, verdict, failure message) of a journal line."""
    if line is None:
        return "missing", None, "not judged", None
    entry = (line.get("requirements") or {}).get(requirement) or {}
    failure = line.get("failure") or {}
    message = failure.get("message") if failure else None
    return str(line.get("status")), entry.get("robustness"), str(entry.get("verdict") or "not judged"), message


def run_falsification(
    prepared: PreparedFalsification,
    out_dir: str | os.PathLike,
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    timeout: float | None = None,
    stall_timeout: float | None = None,
    on_evaluation: Callable[[Evaluation, bool], None] | None = None,
) -> FalsificationOutcome:
    """Run (or resume) every trial of ``prepared`` into ``out_dir`` (module docstring).

    ``on_evaluation(evaluation, ran_now)`` is called for each evaluation of a trial once
    its generation is done, in the optimiser's order.
    """
    from cosim.run.files import package_versions
    from cosim.sweep.engine import close_client, open_client, run_tasks

    client = open_client(jobs=jobs, scheduler=scheduler) if scheduler else None
    held: Any = None  # the FMU's bytes scattered to the workers, kept for the whole search
    store = SweepStore(out_dir, document=FALSIFY_FILE, kind="falsification")
    document = falsify_document(prepared, package_versions=package_versions())
    try:
        store.open(document)
    except BaseException:
        if client is not None:
            close_client(client)
        raise
    done = store.journal()
    name = prepared.requirement.name
    d = len(prepared.spec.parameters)
    trials: list[Trial] = []
    ran = 0
    rows: list[dict[str, Any]] = []

    def keep(record: dict[str, Any]) -> None:
        nonlocal ran
        done[record["key"]] = store.record(record)
        ran += 1

    try:
        for t in range(prepared.trials):
            trial = Trial(trial=t, seed=prepared.seed + t)
            trials.append(trial)
            optimiser = make_optimiser(
                prepared.optimiser, d, trial.seed, population=prepared.population, sigma0=prepared.sigma0
            )
            generation = 0
            while trial.simulations < prepared.budget and not trial.falsified:
                points = optimiser.ask()
                asked = len(points)
                points = points[: prepared.budget - trial.simulations]
                candidates = [prepared.candidate(point) for point in points]
                before = set(done)
                tasks = _tasks(prepared, candidates, done, keep, trial, timeout, stall_timeout)
                if tasks:
                    if client is None:
                        client = open_client(jobs=jobs, scheduler=None)
                    if held is None:
                        # run_tasks scatters the FMU (by its hash) for its call and lets go of it at
                        # its end; held here under the same key, the workers keep their copy from
                        # one generation to the next instead of dropping it and receiving it again
                        held = client.scatter(prepared.fmu_bytes, broadcast=True, hash=True)
                    run_tasks(client, tasks, prepared.fmu_bytes, keep)
                values = _judge(candidates, done, name, trial, generation, rows, on_evaluation, before)
                if not trial.falsified and len(points) == asked:
                    optimiser.tell(points, values)
                generation += 1
    finally:  # an interrupted falsification's summary holds what finished, too
        store.write_samples(rows)
        frame = store.rebuild_summary(rows)
        if client is not None:
            if held is not None:
                held.release()
            close_client(client)
    return FalsificationOutcome(trials=trials, frame=frame, ran=ran, document=document)


def _tasks(
    prepared: PreparedFalsification,
    candidates: list[Candidate],
    done: dict[str, Any],
    keep: Callable[[dict[str, Any]], None],
    trial: Trial,
    timeout: float | None,
    stall_timeout: float | None,
) -> list[dict[str, Any]]:
    """The sweep tasks of a generation's candidates not yet done (each key once); the values
    the scenario or the FMU refused are recorded through ``keep`` as failed, not run."""
    tasks: list[dict[str, Any]] = []
    queued: set[str] = set()
    for candidate in candidates:
        if candidate.key in done or candidate.key in queued:
            continue
        queued.add(candidate.key)
        if candidate.scenario is None:
            keep(_refused_record(candidate))
            continue
        tasks.append(
            {
                "index": f"{trial.trial}-{trial.simulations + len(tasks) + 1}",
                "key": candidate.key,
                "scenario": candidate.scenario,
                "fmu_sha256": prepared.fmu_sha256,
                "timeout": timeout,
                "stall_timeout": stall_timeout,
                "timeseries": "none",
                "plausibility": prepared.plausibility if candidate.covered else None,
            }
        )
    return tasks


def _judge(
    candidates: list[Candidate],
    done: dict[str, Any],
    name: str,
    trial: Trial,
    generation: int,
    rows: list[dict[str, Any]],
    on_evaluation: Callable[[Evaluation, bool], None] | None,
    before: set[str],
) -> list[float | None]:
    """Judge a generation's candidates against requirement ``name``: each one's robustness (for
    the optimiser), counted into ``trial`` and ``rows`` up to the first violation."""
    values: list[float | None] = []
    for candidate in candidates:
        status, rho, verdict, failure = _judgement(done.get(candidate.key), name)
        evaluation = Evaluation(
            trial=trial.trial,
            evaluation=trial.simulations + 1,
            generation=generation,
            key=candidate.key,
            values=candidate.values,
            status=status,
            robustness=rho,
            verdict=verdict,
            failure=failure or candidate.refusal,
            scenario=candidate.scenario,
        )
        values.append(rho)
        if not trial.falsified:  # evaluations after the first violation ran, but are not counted
            trial.evaluations.append(evaluation)
            rows.append(evaluation.row(len(rows)))
            if on_evaluation is not None:
                on_evaluation(evaluation, candidate.key not in before)
            trial.falsified = verdict == "violated"
    return values


def _refused_record(candidate: Candidate) -> dict[str, Any]:
    """The failed evaluation of values the scenario or the FMU refused (inside the box's checked corners)."""
    return {
        "index": None,
        "key": candidate.key,
        "status": "failed",
        "timing": {},
        "files": {},
        "failure": {"kind": "refused", "stage": "setup", "message": candidate.refusal, "log_tail": []},
    }


def write_scenario_files(prepared: PreparedFalsification, outcome: FalsificationOutcome, out_dir: Path) -> list[Path]:
    """Each trial's counterexample (or least robust evaluation) as a scenario file ``cosim run`` replays."""
    from cosim.results.writes import write_text
    from cosim.scenario import validate_scenario

    folder = Path(out_dir) / "scenarios"
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    requirement = prepared.requirement
    for trial in outcome.trials:
        least = trial.least
        if least is None:
            continue
        if least.scenario is None:
            continue  # refused values have no robustness: never the least robust
        tables = copy.deepcopy(least.scenario)
        tables["output"] = dict(prepared.output)
        what = "counterexample" if trial.falsified else "least-robust"
        info = dict(tables["scenario"])
        info["name"] = f"{info.get('name') or 'scenario'}-{what}-trial-{trial.trial}"
        info["description"] = (
            f"{'Counterexample' if trial.falsified else 'Least robust evaluation'} of requirement "
            f"{requirement.name} found by cosim falsify (trial {trial.trial}, evaluation {least.evaluation}): "
            f"robustness {least.robustness!r} {requirement.unit}".rstrip()
        )
        tables["scenario"] = info
        scenario = validate_scenario(tables)
        header = "\n".join(
            [
                f"{'A counterexample' if trial.falsified else 'The least robust evaluation'} of requirement "
                f"{requirement.name}: {requirement.formula}",
                f"found by cosim falsify ({prepared.optimiser}, trial {trial.trial}, seed {trial.seed}, "
                f"evaluation {least.evaluation}): robustness {least.robustness!r} {requirement.unit}".rstrip(),
                *[f"  {key} = {value!r}" for key, value in least.values.items()],
                "cosim run this file -o DIR replays it to the same robustness.",
            ]
        )
        path = folder / f"trial-{trial.trial}-{what}.toml"
        files.append(write_text(path, scenario.to_toml(header=header)))
        trial.scenario_file = str(path.relative_to(out_dir))
    return files
