"""A falsification's set-up: the box, the requirement and the optimiser checked before anything runs.

:func:`prepare_falsification` refuses bad input before anything runs (exit 2): the
scenario and its ``--set``/``--unset``, the requirement (``--requirement NAME``, or the
scenario's only one), the box (``--param KEY=uniform(a, b)``: each key checked as
``cosim sweep`` checks it, the box's lowest and highest corners validated and checked
against the FMU's declared limits), the optimiser and its options.

:func:`cosim.falsify.trials.run_falsification` then runs the trials.

Layout of ``DIR``
-----------------
``falsify.json`` (the identity: requirement, box, optimiser, seed, population, base
scenario, FMU), ``samples.csv`` (one row per evaluation: trial, evaluation, generation,
key, the searched values), ``runs/<key>/``, ``journal.jsonl``, ``summary.csv`` and
``summary.parquet`` as a sweep's (:mod:`cosim.sweep.store`), then
``falsification.json`` and ``falsification.md`` (each trial's outcome and ARCH-COMP's
figures), ``scenarios/trial-<t>-counterexample.toml`` for each trial that falsified
(``trial-<t>-least-robust.toml`` for one that did not: its least robust evaluation),
``figures/search.png`` and ``report.html``.
"""

from __future__ import annotations

import copy
import datetime as _dt
import hashlib
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.errors import CosimError, ScenarioError
from cosim.falsify.search import DEFAULT_SIGMA0, OPTIMISERS
from cosim.sweep.campaign import LEAN_OUTPUT, campaign_plausibility, check_key, plausibility_inputs, set_path
from cosim.sweep.spec import SweepSpec, build_spec
from cosim.sweep.store import canonical_json, key_scenario, sample_key

if TYPE_CHECKING:
    from cosim.scenario import Scenario
    from cosim.scenario.requirements import Requirement

FALSIFY_FILE = "falsify.json"
FORMAT = 1


@dataclass(frozen=True)
class Candidate:
    """One point of the box as a scenario: its values by key, resolved tables and key."""

    values: dict[str, Any]
    scenario: dict[str, Any] | None  # None: the scenario refused these values (``refusal`` says why)
    key: str
    covered: bool = False  # by the search's plausibility record
    refusal: str | None = None


@dataclass
class PreparedFalsification:
    """Everything a falsification needs, checked (module docstring)."""

    source: str
    spec: SweepSpec
    requirement: Requirement
    optimiser: str
    seed: int
    budget: int
    trials: int
    population: int | None
    sigma0: float
    tables: dict[str, Any]
    overridden: list[tuple[str, ...]]
    base: dict[str, Any]
    base_scenario: Scenario
    output: dict[str, Any]  # the scenario's own [output], for the counterexample files
    fmu_path: Path
    fmu_sha256: str
    fmu_bytes: bytes = field(repr=False, default=b"")
    model_description: Any = field(repr=False, default=None)
    plausibility: dict[str, Any] | None = None

    def candidate(self, point: Sequence[float] | np.ndarray) -> Candidate:
        """The scenario at ``point`` of the unit box; a value the scenario or FMU refuses gives a refusal."""
        from cosim.fmi import resolve_mapping
        from cosim.run.assemble import plant_mapping
        from cosim.scenario import validate_scenario

        values = {key: dist.value(float(u)) for (key, dist), u in zip(self.spec.parameters, point, strict=True)}
        tables = copy.deepcopy(self.tables)
        for key, value in values.items():
            set_path(tables, key, value)
        try:
            scenario = validate_scenario(tables, source=self.source, overridden=self.overridden)
            resolve_mapping(self.model_description, plant_mapping(scenario), fmu_name=self.fmu_path.name)
        except CosimError as exc:
            text = canonical_json({"refused": {k: repr(v) for k, v in values.items()}, "fmu": self.fmu_sha256})
            return Candidate(values, None, hashlib.sha256(text.encode()).hexdigest()[:16], refusal=str(exc))
        resolved = scenario.to_dict()
        covered = self.plausibility is not None and plausibility_inputs(resolved) == plausibility_inputs(self.base)
        return Candidate(values, resolved, sample_key(resolved, self.fmu_sha256), covered)


def _choose_requirement(scenario: Scenario, name: str | None, source: str) -> Requirement:
    names = [r.name for r in scenario.requirements]
    if not names:
        raise ScenarioError(
            f"{source}: no [requirements] to falsify; add one to the file or with "
            "--set 'requirements.NAME=\"always (abs(u_tilde) <= 30)\"'"
        )
    if name is None:
        if len(names) > 1:
            raise ScenarioError(
                f"{source}: --requirement: the scenario has {len(names)}; name one of {', '.join(names)}"
            )
        return scenario.requirements[0]
    for requirement in scenario.requirements:
        if requirement.name == name:
            return requirement
    from cosim.scenario.checks import closest

    raise ScenarioError(
        f"{source}: --requirement {name}: no such requirement; the scenario has {', '.join(names)}"
        + closest(name, names)
    )


def prepare_falsification(
    path: str | os.PathLike,
    *,
    params: Sequence[str],
    requirement: str | None = None,
    overrides: Sequence[str] = (),
    unset: Sequence[str] = (),
    optimiser: str = "cmaes",
    budget: int = 100,
    seed: int = 0,
    trials: int = 1,
    population: int | None = None,
    sigma0: float = DEFAULT_SIGMA0,
) -> PreparedFalsification:
    """Read and check a falsification (module docstring); nothing runs.

    Raises
    ------
    cosim.errors.CosimError
        Exit code 2: naming the file, the option or key, the value and what was expected.
    """
    from fmpy import read_model_description

    from cosim.run.assemble import fmu_path as scenario_fmu_path
    from cosim.scenario import apply_overrides, read_scenario_tables, validate_scenario

    source = os.fspath(path)
    if optimiser not in OPTIMISERS:
        raise ScenarioError(f"--optimizer {optimiser}: expected one of {', '.join(OPTIMISERS)}")
    for option, value, least in (("--budget", budget, 1), ("--trials", trials, 1), ("--seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise ScenarioError(f"{option} {value!r}: expected an integer >= {least}")
    if population is not None and (isinstance(population, bool) or not isinstance(population, int) or population < 2):
        raise ScenarioError(f"--population {population!r}: expected an integer >= 2")
    if not (isinstance(sigma0, (int, float)) and 0 < sigma0 <= 1):
        raise ScenarioError(f"--sigma0 {sigma0!r}: expected a number in (0, 1] (a share of the box's side)")
    raw = read_scenario_tables(source)
    sweep_table = raw.pop("sweep", None)
    own, _ = apply_overrides(copy.deepcopy(raw), list(overrides), unset=list(unset), source=source)
    output = raw.setdefault("output", {})
    for name, value in LEAN_OUTPUT.items():
        output.setdefault(name, value)
    data, overridden = apply_overrides(raw, list(overrides), unset=list(unset), source=source)
    base_scenario = validate_scenario(data, source=source, overridden=overridden)
    user_output = validate_scenario(own, source=source, overridden=overridden).to_dict()["output"]
    chosen = _choose_requirement(base_scenario, requirement, source)
    table = {"parameters": (sweep_table or {}).get("parameters", {})} if sweep_table else None
    spec = build_spec(table, params=list(params), samples=None, design=None, seed=seed, source=source)
    not_box = [f"{key}={dist.text}" for key, dist in spec.parameters if dist.kind != "uniform"]
    if not_box:
        raise ScenarioError(
            f"--param {', '.join(not_box)}: a falsification searches a box; give every key as uniform(a, b)"
        )
    base = base_scenario.to_dict()
    for key in spec.keys:
        check_key(key, base, source)
    fmu = scenario_fmu_path(base_scenario)
    fmu_bytes = fmu.read_bytes()
    prepared = PreparedFalsification(
        source=source,
        spec=spec,
        requirement=chosen,
        optimiser=optimiser,
        seed=seed,
        budget=budget,
        trials=trials,
        population=population,
        sigma0=float(sigma0),
        tables=data,
        overridden=list(overridden),
        base=base,
        base_scenario=base_scenario,
        output=user_output,
        fmu_path=fmu,
        fmu_sha256=hashlib.sha256(fmu_bytes).hexdigest(),
        fmu_bytes=fmu_bytes,
        model_description=read_model_description(str(fmu)),
    )
    d = len(spec.parameters)
    for corner, point in (("lowest", np.zeros(d)), ("highest", np.ones(d))):
        candidate = prepared.candidate(point)
        if candidate.refusal is not None:
            where = ", ".join(f"{k} = {v!r}" for k, v in candidate.values.items())
            raise ScenarioError(f"--param: the box's {corner} corner ({where}) would be refused: {candidate.refusal}")
    prepared.plausibility = campaign_plausibility(base_scenario, fmu)
    return prepared


def falsify_document(prepared: PreparedFalsification, *, package_versions: Mapping[str, Any]) -> dict[str, Any]:
    """The content of falsify.json: what must match to resume, and what the search was."""
    spec = prepared.spec
    identity: dict[str, Any] = {
        "requirement": {"name": prepared.requirement.name, "formula": prepared.requirement.formula},
        "parameters": [[k, d.text] for k, d in spec.parameters],
        "optimiser": prepared.optimiser,
        "seed": prepared.seed,
        "population": _population(prepared),
        "scenario": key_scenario(prepared.base),
        "fmu_sha256": prepared.fmu_sha256,
    }
    if prepared.optimiser == "cmaes":
        identity["sigma0"] = prepared.sigma0
    return {
        "format": FORMAT,
        "identity": identity,
        "search": {"budget": prepared.budget, "trials": prepared.trials, "trial_seeds": "seed + t"},
        "requirement": {
            "name": prepared.requirement.name,
            "formula": prepared.requirement.formula,
            "unit": prepared.requirement.unit,
        },
        "scenario_file": prepared.source,
        "fmu": {"path": str(prepared.fmu_path), "sha256": prepared.fmu_sha256, "bytes": len(prepared.fmu_bytes)},
        "packages": dict(package_versions),
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


def _population(prepared: PreparedFalsification) -> int:
    """Points per generation: ``--population``, else the optimiser's default (without importing pycma)."""
    from cosim.falsify.search import default_population

    return prepared.population or default_population(prepared.optimiser, len(prepared.spec.parameters))
