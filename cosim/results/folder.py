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
  block: readable, and never taken for a completed result. The next run into ``DIR``
  removes it, saying so (:func:`clean_left_behind`).
- One run at a time: a run holds ``DIR`` (:func:`hold_result_folder`, a ``flock`` on
  the folder, released with its process) and a second run is refused, naming the
  first's process. A ``previous`` that is a symbolic link is the user's.

Only the result files (:data:`RESULT_FILES`) and ``previous/`` are touched in
``DIR``; anything else a user keeps there is left alone.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from cosim.errors import OutputError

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
#: The hidden folder a complete result passes through on its way to ``previous/``.
PREVIOUS_PREFIX = ".previous-"


# --------------------------------------------------------------------------- one run at a time


#: Result folders this process holds, by (device, inode, thread): a nested hold is free.
_HELD: dict[tuple[int, int, int], int] = {}
_HELD_LOCK = threading.Lock()


@dataclass(frozen=True)
class LeftBehind:
    """A folder a killed run left in a result folder, found when the next run took it.

    ``kind`` is ``"staging"`` (``.partial-*``: its rows; removed) or ``"set-aside"``
    (``.previous-*``: a complete result on its way to ``previous/``; kept, for the user).
    """

    path: Path
    kind: str
    pid: int | None

    def describe(self) -> str:
        """One line for a user."""
        by = f" by process {self.pid}, which is gone" if self.pid is not None else ""
        if self.kind == "staging":
            return f"removed {self.path}, the staging folder of a run that was killed{by} (never a complete result)"
        return (
            f"{self.path} holds a complete result that a run killed while publishing{by} was setting aside: "
            f"kept; move it to {self.path.parent / PREVIOUS} or remove it"
        )


def report_left_behind(items: Iterable[LeftBehind], stream: TextIO | None = None) -> None:
    """One ``warning:`` line per folder a killed run left (on stderr by default)."""
    for item in items:
        print(f"warning: {item.describe()}", file=stream or sys.stderr)


def _pid_of(name: str, prefix: str) -> int | None:
    try:
        return int(name[len(prefix) :].split("-", 1)[0])
    except ValueError:
        return None


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


def clean_left_behind(target: str | os.PathLike) -> list[LeftBehind]:
    """Remove the staging folders of runs that were killed (``.partial-<pid>-*`` whose process
    is gone) from ``target``, and report ``.previous-*`` folders left the same way (kept).
    Call it holding ``target`` (:func:`hold_result_folder`): no other run writes there then."""
    found = []
    try:
        names = sorted(os.listdir(target))
    except OSError:
        return []
    for name in names:
        for prefix, kind in ((STAGING_PREFIX, "staging"), (PREVIOUS_PREFIX, "set-aside")):
            if not name.startswith(prefix):
                continue
            pid = _pid_of(name, prefix)
            if pid is not None and (pid == os.getpid() or _process_alive(pid)):
                continue  # this process's own, or a live one's (a pid reused since): left alone
            path = Path(target) / name
            if kind == "staging":
                shutil.rmtree(path, ignore_errors=True)
            found.append(LeftBehind(path=path, kind=kind, pid=pid))
    return found


def _lock_holder_pid(info: os.stat_result) -> int | None:
    """The process that holds the lock on the folder ``info`` describes (from ``/proc/locks``)."""
    device = f"{os.major(info.st_dev):02x}:{os.minor(info.st_dev):02x}:{info.st_ino}"
    try:
        with open("/proc/locks", encoding="ascii", errors="replace") as handle:
            lines = handle.read().splitlines()
    except OSError:
        return None
    for line in lines:
        fields = line.split()
        if len(fields) >= 6 and fields[1] == "FLOCK" and fields[5] == device:
            try:
                return int(fields[4])
            except ValueError:
                return None
    return None


def _describe_process(pid: int | None) -> str:
    if pid is None:
        return "another process"
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as handle:
            command = handle.read().replace(b"\0", b" ").decode("utf-8", "replace").strip()
    except OSError:
        command = ""
    return f"process {pid}" + (f" ({command})" if command else "")


@contextlib.contextmanager
def hold_result_folder(target: str | os.PathLike) -> Iterator[list[LeftBehind]]:
    """Hold the result folder ``target`` (it must exist) for one run: no other run may write there meanwhile.

    An exclusive ``flock`` on the folder itself (no lock file: nothing is added to it),
    released when the block ends or the process dies, ``kill -9`` included. Nested holds
    in one thread are free (``cosim run`` holds the folder, and so does the run it
    starts), and so is a hold in a process whose parent holds the folder (the child an
    isolated run's parent started for it); another thread or process is refused. On
    taking it, what killed runs left there is cleaned up (:func:`clean_left_behind`); the
    block gets that list. On a file system without locks the run goes on unlocked.

    Raises
    ------
    cosim.errors.OutputError
        Another run holds the folder: naming its process and command line (exit code 2).
    """
    import fcntl

    target = Path(target).absolute()
    fd = os.open(target, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    info = os.fstat(fd)
    key = (info.st_dev, info.st_ino, threading.get_ident())
    with _HELD_LOCK:
        nested = key in _HELD
        if nested:
            _HELD[key] += 1
    if nested:
        os.close(fd)
        try:
            yield []
        finally:
            with _HELD_LOCK:
                _HELD[key] -= 1
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        holder = _lock_holder_pid(info)
        if holder is not None and holder == os.getppid():  # the run this process was started for
            yield []
            return
        raise OutputError(
            f"result folder {target}: another run is writing into it ({_describe_process(holder)}); "
            "wait for it to end, or choose another folder"
        ) from None
    except OSError:  # no locks on this file system (some network file systems): unlocked
        pass
    with _HELD_LOCK:
        _HELD[key] = 1
    try:
        yield clean_left_behind(target)
    finally:
        with _HELD_LOCK:
            del _HELD[key]
        os.close(fd)  # releases the lock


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
        """Create ``target`` if needed and a fresh staging folder inside it (both absolute paths:
        the run's FMU may change the working directory)."""
        target = Path(target).absolute()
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
        if keep_previous and (previous.exists() or previous.is_symlink()) and not _set_aside_by_us(previous):
            # the user's own folder (or link) named previous/: not replaced, so the complete result cannot go there
            what = (
                "a symbolic link"
                if previous.is_symlink()
                else "not a result this tool set aside (no metadata.json in it)"
            )
            raise FileExistsError(
                f"{previous} is {what}; the complete "
                f"result in {target} would have to replace it: rename it ({target} is as it was)"
            )
        if keep_previous:
            _set_aside(target, previous)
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
    # a symbolic link is the user's, wherever it points: never replaced, never emptied
    return not previous.is_symlink() and previous.is_dir() and (previous / "metadata.json").is_file()


def _set_aside(target: Path, previous: Path) -> None:
    """Move ``target``'s complete result to ``previous`` (through a hidden ``.previous-*`` folder,
    so ``previous`` changes in one rename). On a failure the files go back where they were
    and the error says so; if even that fails, it names the folder that holds them."""
    keep = target / f"{PREVIOUS_PREFIX}{os.getpid()}-{time.time_ns():x}"
    keep.mkdir()
    moved: list[str] = []
    try:
        for name in RESULT_FILES[::-1]:  # metadata.json first: the claim goes before the files
            if (target / name).exists():
                os.replace(target / name, keep / name)
                moved.append(name)
        shutil.rmtree(previous, ignore_errors=True)
        os.replace(keep, previous)
    except OSError as exc:
        try:
            for name in moved[::-1]:  # metadata.json last: the claim comes back after its files
                os.replace(keep / name, target / name)
            keep.rmdir()
        except OSError:
            raise OSError(
                f"the complete result in {target} could not be set aside in {previous} ({exc}); it is in {keep}"
            ) from exc
        raise OSError(
            f"the complete result in {target} could not be set aside in {previous} ({exc}); it is as it was"
        ) from exc


def _unlink(path: Path) -> None:
    try:
        path.unlink()
    except FileNotFoundError:
        pass
