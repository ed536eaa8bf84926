"""A sweep's folder: what is there, what is missing, and the summary rebuilt from the records.

Layout of ``DIR``
-----------------
``sweep.json``
    The campaign's identity (spec, seed, sampler, base scenario, FMU SHA-256), the
    sample count, package and FMU versions. A later command into the same ``DIR``
    must have the same identity, else it is refused with what differs.
``samples.csv``
    ``index, key`` and the value of each swept key, one row per sample.
``journal.jsonl``
    One JSON line per finished sample (completed or failed), appended and flushed
    (after its run folder, if any, is published): the record of what is done. A
    ``kill -9`` loses none of it; it is fsynced at least every :data:`JOURNAL_SYNC_S`
    and when the command ends, so a power cut loses at most that much. A torn last line
    (``kill -9`` while writing) is ignored, so its sample runs again.
``records/part-NNNNN.parquet``
    The same records as columns (:data:`RECORD_COLUMNS`: status, failure details,
    every metric, timings, the journal offset after the record's line), appended: each
    ``cosim sweep`` writes one part, a row group per batch of :data:`BATCH_ROWS`
    records, and publishes it (renamed into place) when it ends. A sweep that was killed
    leaves its part unpublished; the next command into ``DIR`` adds the journal's lines
    past the last part's offset as a part of their own. So the folder grows by rows, not
    by files: resume, the summary and the report read the parts (and the journal's
    lines after them), never a folder per sample.
``runs/<key>/``
    Only for a sample that keeps files: a failed one (``metadata.json``,
    ``summary.json`` and the rows up to its failure) or one whose ``timeseries.csv``
    ``--timeseries`` keeps; published by one rename. A completed lean sample has none:
    its record is all there is of it.
``provenance.json``
    What the first finished sample's run said of its FMU (its metadata.json's ``fmu``).
``summary.csv``, ``summary.parquet``
    One row per sample in index order: its parameters, status, failure details,
    every metric and, for each requirement of the scenario, ``requirement.<name>.robustness``
    (NaN where not judged) and ``requirement.<name>.verdict`` (met, violated, not
    judged); rebuilt from the records (atomically: written aside, renamed).

A folder written before the parts existed (a journal and a folder per sample) is read
the same way: its journal is read whole, and the next command into it adds it as a part.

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
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cosim.errors import CosimError, OutputError

JOURNAL = "journal.jsonl"
#: What the first finished sample said of its FMU (model name, FMI version, interface used).
PROVENANCE = "provenance.json"
FORMAT_VERSION = 1
#: summary.csv's columns of requirement NAME: ``requirement.NAME.robustness`` and ``.verdict``.
REQUIREMENT_PREFIX = "requirement."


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
    """The folder ``DIR`` of one campaign (see the module docstring).

    ``document`` names the file of the campaign's identity and ``kind`` what the folder
    holds, in messages: ``sweep.json`` and "sweep" for ``cosim sweep``; a falsification
    (:mod:`cosim.falsify`) keeps the same folder and journal under ``falsify.json``.
    """

    def __init__(self, root: str | os.PathLike, *, document: str = "sweep.json", kind: str = "sweep") -> None:
        self.root = Path(root)
        self.runs = self.root / "runs"
        self.document = document
        self.kind = kind
        self._pending: list[dict[str, Any]] = []  # records not yet in this command's part
        self._writer: Any = None  # pyarrow.parquet.ParquetWriter of this command's part
        self._part: Path | None = None
        self._journal: Any = None  # the journal, open for appending while records come
        self._synced = time.monotonic()  # when the journal was last fsynced

    # ------------------------------------------------------------ identity

    def open(self, document: Mapping[str, Any]) -> None:
        """Create ``DIR`` with ``sweep.json``, or check that the existing one is the same campaign."""
        try:
            self.runs.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{self.root}: cannot create the {self.kind} folder ({exc})") from None
        path = self.root / self.document
        if path.exists():
            try:
                old = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise SweepDirError(f"{path}: unreadable ({exc}); not a {self.kind} folder, or a damaged one") from None
            differences = _differences(old.get("identity"), document["identity"])
            if differences:
                raise SweepDirError(
                    f"{self.root} holds a {self.kind} of a different campaign; differences:\n- "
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
        """The last record of each key whose run folder is there (or that had nothing to keep):
        from the record parts, then the journal's lines past them."""
        records: dict[str, dict[str, Any]] = {}
        for record in self._all_records():
            if record.get("files") and not (self.runs / record["key"]).is_dir():
                continue
            records[record["key"]] = record
        return records

    def _all_records(self) -> list[dict[str, Any]]:
        """Every record in order: the parts' rows, then the journal's lines they do not hold."""
        frame, covered = self._read_parts()
        records = [] if frame is None else _records_of_frame(frame)
        records.extend(record for record, _ in self._journal_lines(covered))
        return records

    def _journal_lines(self, start: int = 0) -> list[tuple[dict[str, Any], int]]:
        """The journal's records from byte ``start`` on, each with the offset after its line."""
        path = self.root / JOURNAL
        out: list[tuple[dict[str, Any], int]] = []
        if not path.exists():
            return out
        with open(path, "rb") as handle:
            handle.seek(start)
            offset = start
            for raw in handle:
                offset += len(raw)
                if not raw.endswith(b"\n"):
                    break  # a torn last line: that sample runs again
                try:
                    record = json.loads(raw)
                except ValueError:
                    continue
                if isinstance(record, dict) and "key" in record:
                    out.append((record, offset))
        return out

    def _part_paths(self) -> list[Path]:
        folder = self.root / RECORDS
        return sorted(folder.glob("part-*.parquet")) if folder.is_dir() else []

    def _read_parts(self) -> tuple[Any, int]:
        """The published parts as one pandas frame (None without any) and the journal offset they cover."""
        paths = self._part_paths()
        if not paths:
            return None, 0
        import pyarrow as pa
        import pyarrow.parquet as pq

        tables = []
        for path in paths:
            try:
                tables.append(pq.read_table(path))
            except (OSError, ValueError) as exc:
                raise CosimError(f"{path}: cannot be read ({exc}); remove it, the journal holds its records") from None
        table = pa.concat_tables(tables, promote_options="default")
        frame = table.to_pandas()
        covered = int(frame["journal_end"].max()) if len(frame) else 0
        return frame, covered

    def record(self, record: Mapping[str, Any]) -> dict[str, Any]:
        """Publish a finished sample's run folder (if it keeps files), append its journal line
        and queue its row for the records part; return the line."""
        key = record["key"]
        files: Mapping[str, bytes] = record.get("files") or {}
        if files:
            self._publish_folder(key, files)
        summary: dict[str, Any] = {}
        if "summary.json" in files:
            summary = json.loads(files["summary.json"])
        fmu = record.get("fmu")
        if fmu and not (self.root / PROVENANCE).exists():  # once per campaign, not once per sample
            _atomic_bytes(self.root / PROVENANCE, (json.dumps({"fmu": fmu}, indent=2, default=str) + "\n").encode())
        line = {key_: value for key_, value in record.items() if key_ not in ("files", "summary", "fmu")}
        line["files"] = sorted(files)
        # a lean sample's summary comes with its record, not as a file (a journal line again: its metrics)
        given = record.get("summary") or {**(record.get("metrics") or {}), "status": record.get("run_status")}
        line["run_status"] = summary.get("status", given.get("status"))
        line["metrics"] = {name: summary.get(name, given.get(name)) for name in _metric_names()}
        judged = summary.get("requirements") or given.get("requirements") or record.get("requirements")
        if judged:
            line["requirements"] = {
                name: {key: entry.get(key) for key in ("robustness", "verdict", "unit")}
                for name, entry in judged.items()
            }
        line["finished_utc"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        if self._journal is None:
            self._journal = open(self.root / JOURNAL, "ab")  # open across the records, closed by close()
        handle = self._journal
        handle.write((json.dumps(line, allow_nan=False, default=str) + "\n").encode("utf-8"))
        handle.flush()  # written: a kill -9 of this process loses nothing of it
        now = time.monotonic()
        if now - self._synced >= JOURNAL_SYNC_S:  # on the disk: a power cut loses at most this long
            os.fsync(handle.fileno())
            self._synced = now
        offset = handle.tell()
        self._pending.append(_record_row(line, offset))
        if len(self._pending) >= BATCH_ROWS:
            self.flush()
        return line

    def _publish_folder(self, key: str, files: Mapping[str, bytes]) -> None:
        staging = self.runs / f".staging-{key}-{os.getpid()}"
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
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

    # ------------------------------------------------------------ the records parts

    def adopt_journal(self) -> int:
        """Add the journal's lines that no part holds (a killed sweep's, or a folder written
        before the parts existed) as a part of their own; return how many."""
        folder = self.root / RECORDS
        for stale in folder.glob(".part-*.parquet.tmp") if folder.is_dir() else ():
            stale.unlink(missing_ok=True)  # a killed sweep's unpublished part: its lines are adopted below
        _, covered = self._read_parts()
        lines = self._journal_lines(covered)
        if lines:
            self._pending.extend(_record_row(record, offset) for record, offset in lines)
            self.close()
        return len(lines)

    def flush(self) -> None:
        """Write the queued records as one row group of this command's part (not yet published)."""
        if not self._pending:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist(self._pending, schema=_record_schema())
        if self._writer is None:
            folder = self.root / RECORDS
            folder.mkdir(parents=True, exist_ok=True)
            self._part = folder / f".part-{os.getpid()}-{len(self._part_paths()):05d}.parquet.tmp"
            self._writer = pq.ParquetWriter(self._part, table.schema)
        self._writer.write_table(table, row_group_size=max(len(self._pending), 1))
        self._pending = []

    def close(self) -> None:
        """Sync the journal, write what is queued and publish this command's part
        (``records/part-NNNNN.parquet``)."""
        if self._journal is not None:
            os.fsync(self._journal.fileno())
            self._journal.close()
            self._journal = None
        self.flush()
        if self._writer is None:
            return
        self._writer.close()
        self._writer = None
        assert self._part is not None
        with open(self._part, "rb") as handle:
            os.fsync(handle.fileno())
        paths = self._part_paths()
        number = int(paths[-1].name[5:10]) + 1 if paths else 0
        os.replace(self._part, self.root / RECORDS / f"part-{number:05d}.parquet")
        self._part = None

    # ------------------------------------------------------------ the summary

    def rebuild_summary(self, samples: list[dict[str, Any]]) -> Any:
        """Write summary.csv and summary.parquet (one row per sample, index order); return the frame.

        Read as columns: the parts' rows and the journal's lines past them, the last record
        of each key (one whose run folder is missing left out), merged onto the samples.
        """
        import pandas as pd

        frame = pd.DataFrame(samples)
        done = self._summary_frame()
        if done is not None and len(done):
            frame = frame.merge(done, on="key", how="left", suffixes=("", "_record"))
            frame = frame.drop(columns=[c for c in frame.columns if c.endswith("_record")])
            frame["status"] = frame["status"].fillna("missing")
        else:
            frame["status"] = "missing"
        for column in [c for c in frame if c.startswith(REQUIREMENT_PREFIX)]:
            if column.endswith(".robustness"):
                frame[column] = pd.to_numeric(frame[column], errors="coerce").astype("float64")
            else:  # a sample that failed, or has not run, was not judged
                frame[column] = frame[column].astype("string").fillna("not judged")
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

    def _summary_frame(self) -> Any:
        """The cells of summary.csv of every key with a record (None without any), as columns."""
        import pandas as pd

        parts, covered = self._read_parts()
        tail = [_record_row(record, offset) for record, offset in self._journal_lines(covered)]
        frames = [f for f in (parts, pd.DataFrame(tail) if tail else None) if f is not None and len(f)]
        if not frames:
            return None
        records = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
        records = records.drop_duplicates("key", keep="last")
        kept = records["files"].fillna("[]") != "[]"
        if kept.any():  # a record whose run folder is not there does not count (its sample runs again)
            present = {p.name for p in self.runs.iterdir()} if self.runs.is_dir() else set()
            records = records[~kept | records["key"].isin(present)]
        failures = [json.loads(text) if isinstance(text, str) else {} for text in records["failure"]]
        cells = records[["key", "status", "run_status"]].reset_index(drop=True)
        for name in _FAILURE_FIELDS:
            cells[f"failure_{name}"] = [failure.get(name) for failure in failures]
        cells["failure_log_tail"] = ["\n".join(failure.get("log_tail") or []) or None for failure in failures]
        for name in _metric_names():
            cells[name] = records[name].to_numpy()
        texts = records["requirements"] if "requirements" in records else [None] * len(records)
        for row, text in enumerate(texts):  # each requirement's robustness and verdict, as columns
            for name, entry in (json.loads(text) if isinstance(text, str) else {}).items():
                for field in ("robustness", "verdict"):
                    column = f"{REQUIREMENT_PREFIX}{name}.{field}"
                    if column not in cells:
                        cells[column] = None
                    cells.loc[row, column] = entry.get(field)
        return cells


#: The journal is fsynced at least this often (s) while records come, and when the command
#: ends: one fsync per sample (milliseconds on a busy disk) would bound a large campaign.
JOURNAL_SYNC_S = 1.0
#: The folder of the record parts.
RECORDS = "records"
#: Records per row group of a part.
BATCH_ROWS = 512
_FAILURE_FIELDS = ("kind", "stage", "signal", "signal_number", "last_time", "message")


def _record_schema() -> Any:
    import pyarrow as pa

    fields = [
        pa.field("index", pa.int64()),
        pa.field("key", pa.string()),
        pa.field("status", pa.string()),
        pa.field("run_status", pa.string()),
        *(pa.field(name, pa.float64()) for name in _metric_names()),
        pa.field("failure", pa.string()),  # the failure record as JSON (null for none)
        pa.field("requirements", pa.string()),  # each requirement's robustness, verdict, unit as JSON
        pa.field("files", pa.string()),  # the files kept in runs/<key>/, as a JSON array
        pa.field("timing", pa.string()),  # as JSON
        pa.field("finished_utc", pa.string()),
        pa.field("journal_end", pa.int64()),  # the journal's offset after the record's line
    ]
    return pa.schema(fields)


#: The columns of a records part, in order.
RECORD_COLUMNS = (
    "index",
    "key",
    "status",
    "run_status",
    "<metrics>",
    "failure",
    "requirements",
    "files",
    "timing",
    "finished_utc",
    "journal_end",
)


def _record_row(line: Mapping[str, Any], journal_end: int) -> dict[str, Any]:
    metrics = line.get("metrics") or {}
    row: dict[str, Any] = {
        "index": line.get("index"),
        "key": line["key"],
        "status": line.get("status"),
        "run_status": line.get("run_status"),
    }
    for name in _metric_names():
        value = metrics.get(name)
        row[name] = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None
    failure = line.get("failure")
    row["failure"] = json.dumps(failure, default=str) if failure else None
    judged = line.get("requirements")
    row["requirements"] = json.dumps(judged, default=str) if judged else None
    row["files"] = json.dumps(list(line.get("files") or []))
    row["timing"] = json.dumps(line.get("timing") or {}, default=str)
    row["finished_utc"] = line.get("finished_utc")
    row["journal_end"] = int(journal_end)
    return row


def _records_of_frame(frame: Any) -> list[dict[str, Any]]:
    """A parts frame's rows as journal records: the fields resume and the summary read (the
    timings stay in the part's ``timing`` column and in the journal)."""
    names = _metric_names()
    out = []
    for row in frame.itertuples(index=False):
        values = row._asdict()
        metrics = {name: _plain_float(values[name]) for name in names}
        files = values["files"]
        out.append(
            {
                "index": None if values["index"] is None else int(values["index"]),
                "key": values["key"],
                "status": values["status"],
                "run_status": values["run_status"] if isinstance(values["run_status"], str) else None,
                "metrics": metrics,
                "failure": json.loads(values["failure"]) if isinstance(values["failure"], str) else None,
                **(
                    {"requirements": json.loads(values["requirements"])}
                    if isinstance(values.get("requirements"), str)
                    else {}
                ),
                "files": json.loads(files) if isinstance(files, str) and files != "[]" else [],
                "finished_utc": values["finished_utc"],
            }
        )
    return out


def _plain_float(value: Any) -> float | None:
    """A metric cell as JSON has it: None for a missing (NaN) value."""
    if value is None:
        return None
    number = float(value)
    return None if number != number else number


def _metric_names() -> tuple[str, ...]:
    from cosim.metrics import METRIC_NAMES

    return tuple(METRIC_NAMES)
