"""The study's records: a task to run, the outcome read back from its folder, the whole study."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.scenario import Scenario

__all__ = ["ComparisonResult", "RunRecord", "RunTask"]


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


@dataclass(frozen=True)
class ComparisonResult:
    """What :func:`run_comparison` produced."""

    out_dir: Path
    records: tuple[RunRecord, ...]
    rows: tuple[dict, ...]
    files: tuple[Path, ...]
    markdown: str
