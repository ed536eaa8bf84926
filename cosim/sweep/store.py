"""A sweep's folder: what is there, what is missing, and the summary rebuilt from the journal.

Layout of ``DIR``
-----------------
``sweep.json``
    The campaign's identity (spec, seed, sampler, base scenario, FMU SHA-256), the
    sample count, package and FMU versions. A later command into the same ``DIR``
    must have the same identity, else it is refused with what differs.
``samples.csv``
    ``index, key`` and the value of each swept key, one row per sample.
``runs/<key>/``
    ``metadata.json``, ``summary.json`` and, as ``--timeseries`` says,
    ``timeseries.csv`` of each finished sample, published by one rename.
``journal.jsonl``
    One JSON line per finished sample (completed or failed), appended, flushed and
    fsynced after its run folder is published: the record of what is done. A torn
    last line (``kill -9`` while writing) is ignored, so its sample runs again.
``summary.csv``, ``summary.parquet``
    One row per sample in index order: its parameters, status, failure details and
    every metric; rebuilt from the journal (atomically: written aside, renamed).

A sample's key is the SHA-256 (first 16 hex digits) of the canonical JSON of its
resolved scenario (``Scenario.to_dict()`` without the file paths, which differ between
machines) together with the FMU's SHA-256: a changed scenario or FMU is a new sample,
never a reused folder.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cosim.errors import CosimError, OutputError

JOURNAL = "journal.jsonl"
FORMAT_VERSION = 1


class SweepDirError(CosimError):
    """``DIR`` holds a sweep of another campaign (bad input: exit 2)."""


def canonical_json(data: Any) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def key_scenario(scenario_dict: Mapping[str, Any]) -> dict[str, Any]:
    """The scenario as it enters the key: paths that depend on where it was run removed."""
    data = json.loads(json.dumps(scenario_dict))
    data["scenario"]["file"] = None
    data["plant"]["fmu"] = None
    data["plant"]["mapping_file"] = None
    # the time series settings at their defaults leave the key as it was before they existed,
    # so that a campaign's earlier folder is the same campaign (its samples are not run again)
    output = data.get("output") or {}
    for name, default in (("format", "csv"), ("interval", 1), ("variables", None)):
        if name in output and output[name] == default:
            del output[name]
    return data


def sample_key(scenario_dict: Mapping[str, Any], fmu_sha256: str) -> str:
    text = canonical_json({"scenario": key_scenario(scenario_dict), "fmu_sha256": fmu_sha256})
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:16]


def _differences(old: Any, new: Any, path: str = "") -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        out: list[str] = []
        for key in sorted(set(old) | set(new)):
            where = f"{path}.{key}" if path else key
            if key not in old:
                out.append(f"{where}: not in the existing sweep, now {json.dumps(new[key])[:120]}")
            elif key not in new:
                out.append(f"{where}: was {json.dumps(old[key])[:120]}, now absent")
            else:
                out.extend(_differences(old[key], new[key], where))
        return out
    if old != new:
        return [f"{path}: was {json.dumps(old)[:120]}, now {json.dumps(new)[:120]}"]
    return []


def _atomic_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


class SweepStore:
    """The folder ``DIR`` of one campaign (see the module docstring)."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)
        self.runs = self.root / "runs"

    # ------------------------------------------------------------ identity

    def open(self, document: Mapping[str, Any]) -> None:
        """Create ``DIR`` with ``sweep.json``, or check that the existing one is the same campaign."""
        try:
            self.runs.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{self.root}: cannot create the sweep folder ({exc})") from None
        path = self.root / "sweep.json"
        if path.exists():
            try:
                old = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise SweepDirError(f"{path}: unreadable ({exc}); not a sweep folder, or a damaged one") from None
            differences = _differences(old.get("identity"), document["identity"])
            if differences:
                raise SweepDirError(
                    f"{self.root} holds a sweep of a different campaign; differences:\n- "
                    + "\n- ".join(differences[:20])
                    + "\nuse another -o DIR, or remove this one"
                )
            document = {**document, "created_utc": old.get("created_utc", document.get("created_utc"))}
        _atomic_bytes(path, (json.dumps(document, indent=2) + "\n").encode("utf-8"))

    # ------------------------------------------------------------ samples and journal

    def write_samples(self, rows: list[dict[str, Any]]) -> None:
        import pandas as pd

        _atomic_bytes(self.root / "samples.csv", pd.DataFrame(rows).to_csv(index=False).encode("utf-8"))

    def journal(self) -> dict[str, dict[str, Any]]:
        """The last journal record of each key whose run folder is there (or had nothing to keep)."""
        records: dict[str, dict[str, Any]] = {}
        path = self.root / JOURNAL
        if not path.exists():
            return records
        with open(path, encoding="utf-8") as handle:
            for line in handle:
                try:
                    record = json.loads(line)
                except ValueError:
                    continue  # a torn last line: that sample runs again
                if not isinstance(record, dict) or "key" not in record:
                    continue
                if record.get("files") and not (self.runs / record["key"]).is_dir():
                    continue
                records[record["key"]] = record
        return records

    def record(self, record: Mapping[str, Any]) -> dict[str, Any]:
        """Publish a finished sample's run folder, then append its journal line; return that line."""
        key = record["key"]
        files: Mapping[str, bytes] = record.get("files") or {}
        if files:
            staging = self.runs / f".staging-{key}-{os.getpid()}"
            shutil.rmtree(staging, ignore_errors=True)
            staging.mkdir()
            for name, data in files.items():
                with open(staging / name, "wb") as handle:
                    handle.write(data)
                    handle.flush()
                    os.fsync(handle.fileno())
            target = self.runs / key
            if target.exists():  # --retry-failed: the failed run's folder is replaced
                aside = self.runs / f".replaced-{key}-{os.getpid()}"
                os.replace(target, aside)
                os.replace(staging, target)
                shutil.rmtree(aside, ignore_errors=True)
            else:
                os.replace(staging, target)
        summary: dict[str, Any] = {}
        if "summary.json" in files:
            summary = json.loads(files["summary.json"])
        line = {key_: value for key_, value in record.items() if key_ != "files"}
        line["files"] = sorted(files)
        line["run_status"] = summary.get("status")
        line["metrics"] = {name: summary.get(name) for name in _metric_names()}
        line["finished_utc"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        with open(self.root / JOURNAL, "a", encoding="utf-8") as handle:
            handle.write(json.dumps(line, allow_nan=False, default=str) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        return line

    # ------------------------------------------------------------ the summary

    def rebuild_summary(self, samples: list[dict[str, Any]]) -> Any:
        """Write summary.csv and summary.parquet (one row per sample, index order); return the frame."""
        import pandas as pd

        records = self.journal()
        rows = []
        for sample in samples:
            record = records.get(sample["key"])
            row = dict(sample)
            if record is None:
                row.update(status="missing")
            else:
                failure = record.get("failure") or {}
                row["status"] = record["status"]
                row["run_status"] = record.get("run_status")
                for name in ("kind", "stage", "signal", "signal_number", "last_time", "message"):
                    row[f"failure_{name}"] = failure.get(name)
                row["failure_log_tail"] = "\n".join(failure.get("log_tail") or []) or None
                row.update(record.get("metrics") or {})
            rows.append(row)
        frame = pd.DataFrame(rows)
        for name in (
            "failure_kind",
            "failure_stage",
            "failure_signal",
            "failure_message",
            "failure_log_tail",
            "run_status",
        ):
            if name in frame:
                frame[name] = frame[name].astype("string")
        for name in ("failure_signal_number", "failure_last_time", *_metric_names()):
            if name in frame:
                frame[name] = pd.to_numeric(frame[name], errors="coerce").astype("float64")
        _atomic_bytes(self.root / "summary.csv", frame.to_csv(index=False).encode("utf-8"))
        tmp = self.root / f".summary.parquet.{os.getpid()}.tmp"
        frame.to_parquet(tmp, index=False)
        os.replace(tmp, self.root / "summary.parquet")
        return frame


def _metric_names() -> tuple[str, ...]:
    from cosim.metrics import METRIC_NAMES

    return tuple(METRIC_NAMES)
