"""A campaign from start to end: check every sample, run the missing ones, keep the record.

:func:`prepare_sweep` does everything that can refuse bad input, before anything
runs: it reads the scenario and its ``[sweep]`` table, applies ``--unset``/``--set``,
checks each ``--param`` key, draws the samples, validates every sample's scenario
(:func:`cosim.scenario.validate_scenario`) and checks every FMU parameter against the
FMU's declared min/max (:func:`cosim.fmi.resolve_mapping`), and checks the mapping's
plausibility once, on the nominal scenario (:func:`campaign_plausibility`). :func:`run_sweep` then
opens the folder (:class:`~cosim.sweep.store.SweepStore`), runs the samples that are
missing (and the failed ones with ``retry_failed``) on Dask, and rebuilds the summary.
"""

from __future__ import annotations

import copy
import datetime as _dt
import difflib
import hashlib
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.errors import CosimError, ScenarioError
from cosim.plant import MASTER_OUTPUTS
from cosim.sweep.sampling import Sample, make_samples
from cosim.sweep.spec import SweepSpec, build_spec
from cosim.sweep.store import SweepStore, key_scenario, sample_key

#: Defaults a sweep sample gets unless ``--set`` says otherwise: lean samples.
LEAN_OUTPUT = {"figures": False, "report": False}


@dataclass
class PreparedSweep:
    """Everything a sweep needs to run, checked: the samples' resolved scenarios and their keys."""

    source: str
    spec: SweepSpec
    base: dict[str, Any]  # the resolved base scenario (to_dict)
    samples: list[Sample]
    scenarios: list[dict[str, Any]]
    keys: list[str]
    fmu_path: Path
    fmu_sha256: str
    fmu_bytes: bytes = field(repr=False, default=b"")
    #: The campaign's plausibility record (None: each sample checks its own), and
    #: for each sample whether it is covered by it (see :func:`campaign_plausibility`).
    plausibility: dict[str, Any] | None = None
    plausibility_covers: list[bool] = field(default_factory=list)
    #: The scenario's requirements: name -> {"formula", "unit"} (sweep.json records them).
    requirements: dict[str, dict[str, str]] = field(default_factory=dict)

    def sample_rows(self) -> list[dict[str, Any]]:
        return [{"index": s.index, "key": k, **s.values} for s, k in zip(self.samples, self.keys, strict=True)]


def _flat_keys(data: Mapping[str, Any], prefix: str = "") -> list[str]:
    keys = []
    for name, value in data.items():
        path = f"{prefix}{name}"
        keys.append(path)
        if isinstance(value, Mapping):
            keys.extend(_flat_keys(value, path + "."))
    return keys


def check_key(key: str, base: Mapping[str, Any], source: str) -> None:
    """A swept key must be a scenario key (defaults included), a plant parameter (checked
    against the FMU), a state of the initial state (``plant.initial_state.theta``: 0 when
    the scenario leaves it out), or an option of the scenario's controller method
    (``controller.mu``, given in the file or left at its default)."""
    if key.startswith("plant.parameters.") and key.count(".") == 2:
        return
    if key in {f"plant.initial_state.{state}" for state in MASTER_OUTPUTS}:
        return
    known = _flat_keys(base)
    method = (base.get("controller") or {}).get("method")
    if isinstance(method, str):
        from controller import method_options

        known = known + [f"controller.{name}" for name in method_options(method) if f"controller.{name}" not in known]
    if key in known:
        return
    close = difflib.get_close_matches(key, known, n=3, cutoff=0.6)
    hint = f"; closest matches: {', '.join(close)}" if close else ""
    raise ScenarioError(f"{source}: --param {key}: no such scenario key{hint}")


def set_path(data: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted ``key`` (``plant.parameters.Mc``) in ``data``, making the tables on the way."""
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ScenarioError(f"--param {key}: {part} is not a table")
    node[parts[-1]] = value


def prepare_sweep(
    path: str | os.PathLike,
    *,
    params: Sequence[str],
    overrides: Sequence[str] = (),
    unset: Sequence[str] = (),
    samples: int | None = None,
    design: str | None = None,
    seed: int | None = None,
) -> PreparedSweep:
    """Read, sample and check a campaign (see the module docstring); nothing runs.

    Raises
    ------
    cosim.errors.CosimError
        Exit code 2: an unknown key (closest matches), a distribution that does not
        parse, a sample that the scenario or the FMU would refuse (its index, values
        and the reason).
    """
    from cosim.fmi import resolve_mapping
    from cosim.run.assemble import fmu_path as scenario_fmu_path
    from cosim.run.assemble import plant_mapping
    from cosim.scenario import apply_overrides, read_scenario_tables, validate_scenario

    source = os.fspath(path)
    raw = read_scenario_tables(source)
    sweep_table = raw.pop("sweep", None)
    output = raw.setdefault("output", {})
    for name, value in LEAN_OUTPUT.items():
        output.setdefault(name, value)
    data, overridden = apply_overrides(raw, list(overrides), unset=list(unset), source=source)
    base_scenario = validate_scenario(data, source=source, overridden=overridden)
    base = base_scenario.to_dict()
    spec = build_spec(sweep_table, params=list(params), samples=samples, design=design, seed=seed, source=source)
    for key in spec.keys:
        check_key(key, base, source)

    fmu = scenario_fmu_path(base_scenario)
    fmu_bytes = fmu.read_bytes()
    fmu_sha = hashlib.sha256(fmu_bytes).hexdigest()
    from fmpy import read_model_description

    model_description = read_model_description(str(fmu))
    drawn = make_samples(spec)
    scenarios, keys = [], []
    covered: list[bool] = []
    for sample in drawn:
        tables = copy.deepcopy(data)
        for key, value in sample.values.items():
            set_path(tables, key, value)
        what = f"sample {sample.index} (" + ", ".join(f"{k} = {v!r}" for k, v in sample.values.items()) + ")"
        try:
            scenario = validate_scenario(tables, source=source, overridden=overridden)
            if scenario.plant.fmu != base_scenario.plant.fmu or scenario.plant.fmi != base_scenario.plant.fmi:
                raise ScenarioError("a sweep runs one FMU: plant.fmu and plant.fmi cannot be swept")
            resolve_mapping(model_description, plant_mapping(scenario), fmu_name=fmu.name)
        except CosimError as exc:
            raise ScenarioError(f"--param: {what} would be refused, nothing was run: {exc}") from None
        resolved = scenario.to_dict()
        scenarios.append(resolved)
        keys.append(sample_key(resolved, fmu_sha))
        covered.append(plausibility_inputs(resolved) == plausibility_inputs(base))
    plausibility = campaign_plausibility(base_scenario, fmu) if any(covered) else None
    return PreparedSweep(
        source=source,
        spec=spec,
        base=base,
        samples=drawn,
        scenarios=scenarios,
        keys=keys,
        fmu_path=fmu,
        fmu_sha256=fmu_sha,
        fmu_bytes=fmu_bytes,
        plausibility=plausibility,
        plausibility_covers=covered if plausibility is not None else [False] * len(covered),
        requirements=requirement_table(base_scenario),
    )


def requirement_table(scenario: Any) -> dict[str, dict[str, str]]:
    """A scenario's requirements as sweep.json records them: name -> {"formula", "unit"}."""
    return {r.name: {"formula": r.formula, "unit": r.unit} for r in scenario.requirements}


def plausibility_inputs(resolved: Mapping[str, Any]) -> Any:
    """What the mapping's plausibility check depends on, but the plant's parameter values."""
    plant = {k: v for k, v in resolved["plant"].items() if k != "parameters"}
    return plant, resolved["design"]


def campaign_plausibility(base_scenario: Any, fmu: Path) -> dict[str, Any] | None:
    """Check the mapping's plausibility (:mod:`cosim.run.plausibility`) once for the campaign,
    on its nominal scenario; None when it is not done here.

    The check asks whether the mapping (signs, scales, units) connects the FMU the
    way the controller's design model expects. A sweep varies the plant's parameters
    around the design model on purpose, so checking every sample would compare each
    deliberate difference again (and could refuse a wide spread as a "mapping error")
    while the mapping stays the same. So the samples that differ from the nominal
    scenario only in ``plant.parameters`` (and outside ``[plant]`` and ``[design]``)
    take this record; any other sample checks itself, as ``cosim run`` would. A
    refusal is bad input (exit 2) before anything runs, in every sample's stead.

    Not done here (None: every sample checks itself) when ``plausibility = "off"``, or
    when the FMU has Model Exchange but no binary of it for this machine (a client
    on another platform than its workers): the check here would be weaker than theirs.
    """
    from cosim.fmi import inspect_fmu
    from cosim.fmi.extraction import forget_shared_extraction
    from cosim.run.assemble import design_model, plant_mapping
    from cosim.run.plausibility import check_plausibility, initial_operating_point

    if base_scenario.plant.plausibility == "off":
        return None
    info = inspect_fmu(fmu)
    if info.has_me and not info.me_binary:
        return None
    mapping = plant_mapping(base_scenario)
    try:
        A, B = design_model(base_scenario, fmu=fmu, mapping=mapping)
        record = check_plausibility(
            fmu,
            mapping,
            A,
            B,
            mode=base_scenario.plant.plausibility,
            operating_point=initial_operating_point(base_scenario.plant.initial_state),
            source=f"{base_scenario.info.file or base_scenario.name} (the sweep's nominal scenario)",
            design_is_fmu=base_scenario.design.source == "linearize",
            step=base_scenario.simulation.step,
            start_time=base_scenario.simulation.start,
            interface=base_scenario.plant.interface,
        )
    finally:
        forget_shared_extraction(fmu)  # no plant follows in this process: the folder goes now
    record["checked_for"] = (
        "the sweep's nominal scenario, once for every sample that differs from it only in "
        "plant.parameters: the mapping is the same, and the sampled plant differs from the "
        "design model on purpose (fmu_linearisation is the nominal plant's)"
    )
    return record


def sweep_document(prepared: PreparedSweep, *, package_versions: Mapping[str, Any]) -> dict[str, Any]:
    """The content of sweep.json."""
    spec = prepared.spec
    return {
        "format": 1,
        "identity": {**spec.identity(), "scenario": key_scenario(prepared.base), "fmu_sha256": prepared.fmu_sha256},
        "spec": {
            "parameters": {k: d.text for k, d in spec.parameters},
            "design": spec.design,
            "seed": spec.seed,
            "samples": spec.samples,
            "runs": len(prepared.samples),
        },
        "sampler": {
            "design": spec.design,
            "seed_sequence": "numpy.random.SeedSequence(seed, spawn_key=(i,))",
            "see": "cosim.sweep.sampling",
        },
        "scenario_file": prepared.source,
        "fmu": {"path": str(prepared.fmu_path), "sha256": prepared.fmu_sha256, "bytes": len(prepared.fmu_bytes)},
        **({"requirements": prepared.requirements} if prepared.requirements else {}),
        "packages": dict(package_versions),
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


@dataclass
class SweepOutcome:
    ran: int
    completed: int
    failed: int
    missing: int
    frame: Any

    @property
    def exit_code(self) -> int:
        return 0 if self.failed == 0 and self.missing == 0 else 3


def run_sweep(
    prepared: PreparedSweep,
    out_dir: str | os.PathLike,
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    timeout: float | None = None,
    stall_timeout: float | None = None,
    timeseries: str = "none",
    retry_failed: bool = False,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    on_client: Callable[[Any], None] | None = None,
    on_plan: Callable[[int], None] | None = None,
) -> SweepOutcome:
    """Run the missing samples of ``prepared`` into ``out_dir``; rebuild the summary; return the counts.

    ``on_plan(n)`` is called with the number of samples to run now, before any runs;
    ``on_client(client)`` once the Dask client is up, ``on_record(line)`` after each
    sample's journal line is written (all in this thread).
    """
    from cosim.run.files import package_versions
    from cosim.sweep.engine import close_client, open_client, run_tasks

    # a scheduler that does not answer is bad input: refused before DIR is touched
    client = open_client(jobs=jobs, scheduler=scheduler) if scheduler else None
    store = SweepStore(out_dir)
    try:
        store.open(sweep_document(prepared, package_versions=package_versions()))
    except BaseException:
        if client is not None:
            close_client(client)
        raise
    store.write_samples(prepared.sample_rows())
    store.adopt_journal()  # a killed sweep's records, or a folder of the journal alone, into a part
    done = store.journal()
    tasks, queued = [], set()
    covers = prepared.plausibility_covers or [False] * len(prepared.samples)
    for sample, key, scenario, covered in zip(prepared.samples, prepared.keys, prepared.scenarios, covers, strict=True):
        record = done.get(key)
        if key in queued or (record is not None and (record["status"] == "completed" or not retry_failed)):
            continue  # done, or the same resolved scenario as an earlier sample (the same run: one folder)
        queued.add(key)
        tasks.append(
            {
                "index": sample.index,
                "key": key,
                "scenario": scenario,
                "fmu_sha256": prepared.fmu_sha256,
                "timeout": timeout,
                "stall_timeout": stall_timeout,
                "timeseries": timeseries,
                "plausibility": prepared.plausibility if covered else None,
            }
        )
    ran = 0
    frame = None
    if on_plan is not None:
        on_plan(len(tasks))
    if tasks:
        client = client or open_client(jobs=jobs, scheduler=None)
        try:
            if on_client is not None:
                on_client(client)

            def keep(record: dict[str, Any]) -> None:
                nonlocal ran
                line = store.record(record)
                ran += 1
                if on_record is not None:
                    on_record(line)

            run_tasks(client, tasks, prepared.fmu_bytes, keep)
        finally:  # an interrupted sweep's summary holds what finished, too
            store.close()
            frame = store.rebuild_summary(prepared.sample_rows())
            close_client(client)
    elif client is not None:
        close_client(client)
    if frame is None:
        frame = store.rebuild_summary(prepared.sample_rows())
    counts = frame["status"].value_counts()
    return SweepOutcome(
        ran=ran,
        completed=int(counts.get("completed", 0)),
        failed=int(counts.get("failed", 0)),
        missing=int(counts.get("missing", 0)),
        frame=frame,
    )
