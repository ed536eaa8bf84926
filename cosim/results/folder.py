"""Truthful result folders: a run writes into a staging folder and takes the target's place at its end.

The rules (README "Result folders"):

- A run writes everything into ``DIR/.partial-<pid>-<id>/`` (the *staging folder*),
  its ``metadata.json`` first, with ``"status": "running"``, and its rows streamed
  into ``timeseries.csv`` as it goes.
- A run that fails **before stepping** (set-up, a refused parameter, a failed
  initialisation: exit code 2) removes its staging folder: ``DIR`` is left exactly
  as it was (a ``DIR`` the run created is removed again if it is still empty).
- A run that **ends** (completed, failed midway, crashed, interrupted) is
  *published*: ``DIR/metadata.json`` is removed first (so that for a moment the
  folder claims nothing rather than something false), the run's files replace
  ``DIR``'s result files one by one (``os.replace``; result files the run did not
  write are removed), and its ``metadata.json`` comes last. So the files in ``DIR``
  and its ``metadata.json`` always belong to the same run.
- When a run that did **not complete** is published over a ``DIR`` holding a
  *completed* result, that result is first moved to ``DIR/previous/`` (replacing an
  older one): a complete result is never lost to a later run that fails or crashes.
  A later completed run removes ``DIR/previous/``. A ``previous/`` without a
  ``metadata.json`` is the user's own: never removed; a run that would have to put a
  complete result there is not published (``FileExistsError``, ``DIR`` as it was).
- A run killed with its parent (``kill -9``, power cut) leaves its staging folder
  with ``"status": "running"`` in its metadata.json and the rows up to the last
  block: readable, and never taken for a completed result.

Only the result files (:data:`RESULT_FILES`) and ``previous/`` are touched in
``DIR``; anything else a user keeps there is left alone.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

#: The paper's Figures 1-5 as a run writes them (PNG by default).
FIGURE_FILES: tuple[str, ...] = (
    "fig1_tracking_errors.png",
    "fig2_trajectory.png",
    "fig3_sliding_variable.png",
    "fig4_weight_estimates.png",
    "fig5_control_input.png",
)
#: File stems of the paper's Figures 1-5 (the suffix is the format).
FIGURE_STEMS: tuple[str, ...] = tuple(name.rsplit(".", 1)[0] for name in FIGURE_FILES)


#: The files a run may write into its folder; metadata.json is published last.
RESULT_FILES: tuple[str, ...] = (
    "timeseries.csv",
    "timeseries.parquet",
    "timeseries.mat",
    "summary.json",
    "scenario.toml",
    "report.html",
    *(f"{stem}.{fmt}" for stem in FIGURE_STEMS for fmt in ("png", "pdf", "svg")),
    "metadata.json",
)
PREVIOUS = "previous"
STAGING_PREFIX = ".partial-"


def read_status(folder: str | os.PathLike) -> str | None:
    """The ``status`` in ``folder/metadata.json``, or None if there is none (or it does not parse)."""
    try:
        with open(Path(folder) / "metadata.json", encoding="utf-8") as handle:
            return json.load(handle).get("status")
    except (OSError, ValueError, AttributeError):
        return None


def find_staging(target: str | os.PathLike, pid: int) -> Path | None:
    """The newest staging folder that process ``pid`` created in ``target``, if any."""
    candidates = sorted(Path(target).glob(f"{STAGING_PREFIX}{pid}-*"), key=lambda p: p.name)
    return candidates[-1] if candidates else None


class ResultFolder:
    """A result folder ``target`` and the staging folder of the run being written into it.

    Use :meth:`begin`, write into :attr:`staging`, then :meth:`publish` or
    :meth:`discard` (see the module docstring for the rules).
    """

    def __init__(self, target: Path, staging: Path, *, created_target: bool) -> None:
        self.target = target
        self.staging = staging
        self.created_target = created_target

    @classmethod
    def begin(cls, target: str | os.PathLike) -> ResultFolder:
        """Create ``target`` if needed and a fresh staging folder inside it."""
        target = Path(target)
        created = not target.exists()
        target.mkdir(parents=True, exist_ok=True)
        staging = target / f"{STAGING_PREFIX}{os.getpid()}-{time.time_ns():x}"
        staging.mkdir()
        return cls(target, staging, created_target=created)

    @classmethod
    def adopt(cls, staging: str | os.PathLike) -> ResultFolder:
        """The folder of an existing staging folder (e.g. one a crashed child left)."""
        staging = Path(staging)
        return cls(staging.parent, staging, created_target=False)

    def discard(self) -> None:
        """Remove the staging folder: the target is as it was before :meth:`begin`."""
        shutil.rmtree(self.staging, ignore_errors=True)
        if self.created_target:
            try:
                self.target.rmdir()  # only if still empty
            except OSError:
                pass

    def publish(self, *, complete: bool) -> None:
        """Make the staged run the target's result (see the module docstring)."""
        target, staging = self.target, self.staging
        if not (staging / "metadata.json").is_file():
            raise FileNotFoundError(f"{staging}: no metadata.json to publish")
        previous = target / PREVIOUS
        keep_previous = not complete and read_status(target) == "completed"
        if keep_previous and previous.exists() and not _set_aside_by_us(previous):
            # the user's own folder named previous/: not replaced, so the complete result cannot go there
            raise FileExistsError(
                f"{previous} is not a result this tool set aside (no metadata.json in it); the complete "
                f"result in {target} would have to replace it: rename it ({target} is as it was)"
            )
        if keep_previous:
            keep = target / f".previous-{os.getpid()}-{time.time_ns():x}"
            keep.mkdir()
            for name in RESULT_FILES[::-1]:  # metadata.json first: the claim goes before the files
                if (target / name).exists():
                    os.replace(target / name, keep / name)
            shutil.rmtree(previous, ignore_errors=True)
            os.replace(keep, previous)
        else:
            _unlink(target / "metadata.json")
        staged = set(os.listdir(staging))  # two listings, not a stat and an unlink per possible file
        there = set(os.listdir(target))
        for name in RESULT_FILES[:-1]:
            if name in staged:
                os.replace(staging / name, target / name)
            elif name in there:
                _unlink(target / name)
        if complete and _set_aside_by_us(previous):  # a folder of the user's own named previous/ stays
            shutil.rmtree(previous, ignore_errors=True)
        os.replace(staging / "metadata.json", target / "metadata.json")
        shutil.rmtree(staging, ignore_errors=True)


def _set_aside_by_us(previous: Path) -> bool:
    return previous.is_dir() and (previous / "metadata.json").is_file()


def _unlink(path: Path) -> None:
    try:
        path.unlink()
    except FileNotFoundError:
        pass
