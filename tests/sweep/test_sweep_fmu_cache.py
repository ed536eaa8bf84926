"""The sweep's FMU cache is private and every file in it is checked by its SHA-256 before it runs.

Before: a worker reused any ``TMPDIR/cosim-sweep-fmus-<uid>/<sha256>.fmu`` of the right size
without hashing it, in a folder whoever had made it: a planted FMU of the same size ran its
own code in the sweep while sweep.json recorded the genuine SHA-256. Here the planted file is
the faulty test FMU in mode ``error`` padded (a zip comment) to the size of the healthy one.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from cosim.errors import CosimError
from cosim.sweep import engine
from cosim.sweep.engine import FmuCacheError, fmu_cache_folder, local_fmu


@pytest.fixture
def tmpdir_here(monkeypatch) -> Iterator[Path]:
    """This test's TMPDIR (tempfile's, which the cache follows), and this process's checks forgotten.

    A short folder of the system's: the workers' multiprocessing puts its sockets below it,
    and an AF_UNIX path holds at most 107 bytes (pytest's tmp_path under xdist is too deep)."""
    folder = Path(tempfile.mkdtemp(prefix="cst-", dir="/tmp"))
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.setattr(engine, "_VERIFIED", {})
    monkeypatch.setattr(engine, "_BYTES_CHECKED", {})
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def _cache(tmpdir: Path) -> Path:
    return tmpdir / f"cosim-sweep-fmus-{os.getuid()}"


def _padded_to(fmu: Path, size: int, out: Path) -> Path:
    """A copy of the archive ``fmu`` with a zip comment that makes it ``size`` bytes long."""
    data = fmu.read_bytes()
    assert len(data) <= size - 2, (len(data), size)
    out.write_bytes(data)
    with zipfile.ZipFile(out, "a") as archive:
        archive.comment = b"#" * (size - len(data))
    # the comment replaces the end record's empty one: trim or pad to the exact size
    extra = out.stat().st_size - size
    if extra:
        with zipfile.ZipFile(out, "a") as archive:
            archive.comment = b"#" * (size - len(data) - extra)
    assert out.stat().st_size == size
    return out


def test_the_folder_is_created_private(tmpdir_here):
    old = os.umask(0)  # even with a umask that keeps nothing back
    try:
        folder = fmu_cache_folder()
    finally:
        os.umask(old)
    assert folder == _cache(tmpdir_here)
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700


def test_a_folder_only_readable_by_others_is_made_private(tmpdir_here):
    folder = _cache(tmpdir_here)
    folder.mkdir(mode=0o755)
    os.chmod(folder, 0o755)
    assert fmu_cache_folder() == folder and stat.S_IMODE(folder.stat().st_mode) == 0o700


def test_a_folder_writable_by_others_is_refused(tmpdir_here):
    folder = _cache(tmpdir_here)
    folder.mkdir()
    os.chmod(folder, 0o777)
    with pytest.raises(FmuCacheError, match=r"is writable by others \(mode 0777\): refusing to run FMUs from it"):
        fmu_cache_folder()


@pytest.mark.skipif(os.getuid() != 0, reason="giving a folder to another user needs root")
def test_a_folder_of_another_user_is_refused(tmpdir_here):
    folder = _cache(tmpdir_here)
    folder.mkdir(mode=0o700)
    os.chown(folder, 4321, 4321)
    with pytest.raises(FmuCacheError, match=rf"belongs to user id 4321, not to you \({os.getuid()}\)"):
        fmu_cache_folder()


def test_a_symbolic_link_in_its_place_is_refused(tmpdir_here, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir(mode=0o700)
    _cache(tmpdir_here).symlink_to(elsewhere)
    with pytest.raises(FmuCacheError, match="is not a folder \\(a symbolic link\\)"):
        fmu_cache_folder()


def _genuine_and_planted(faulty_fmu, tmp_path: Path) -> tuple[Path, Path]:
    """The healthy FMU and the failing one, both padded to one size."""
    healthy, failing = faulty_fmu("none"), faulty_fmu("error", fault_time=0.05)
    size = max(healthy.stat().st_size, failing.stat().st_size) + 64
    return _padded_to(healthy, size, tmp_path / "genuine.fmu"), _padded_to(failing, size, tmp_path / "planted.fmu")


def test_a_planted_file_of_the_same_size_is_replaced_by_the_genuine_fmu(tmpdir_here, faulty_fmu, tmp_path):
    genuine_path, planted = _genuine_and_planted(faulty_fmu, tmp_path)
    genuine = genuine_path.read_bytes()
    sha = hashlib.sha256(genuine).hexdigest()
    folder = fmu_cache_folder()
    (folder / f"{sha}.fmu").write_bytes(planted.read_bytes())
    path = local_fmu(genuine, sha)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == sha
    # planted after this process checked it: its changed inode and times are seen, it is hashed again
    (folder / f"{sha}.fmu").unlink()
    (folder / f"{sha}.fmu").write_bytes(planted.read_bytes())
    assert hashlib.sha256(local_fmu(genuine, sha).read_bytes()).hexdigest() == sha


def test_bytes_that_do_not_match_their_sha256_are_refused(tmpdir_here):
    with pytest.raises(CosimError, match="does not match its SHA-256"):
        local_fmu(b"not the fmu", "0" * 64)


def test_a_sample_runs_the_genuine_fmu_not_the_planted_one(tmpdir_here, faulty_fmu, faulty_scenario, tmp_path):
    """The whole sample on a worker (its isolated child included): completed, and its
    metadata.json's FMU SHA-256 is the campaign's (the planted FMU fails at t = 0.05 s)."""

    from cosim.scenario import load_scenario

    genuine_path, planted = _genuine_and_planted(faulty_fmu, tmp_path)
    genuine = genuine_path.read_bytes()
    sha = hashlib.sha256(genuine).hexdigest()
    (fmu_cache_folder() / f"{sha}.fmu").write_bytes(planted.read_bytes())
    scenario = load_scenario(faulty_scenario(genuine_path, stop=0.2, step=0.01)).to_dict()
    task = {"index": 0, "key": "k", "scenario": scenario, "fmu_sha256": sha, "timeseries": "none"}
    try:
        record = engine.run_sample_task(task, genuine)
    finally:
        engine.close_runners()
    assert record["status"] == "completed", record["failure"]
    assert record["fmu"]["sha256"] == sha  # what the sample's run said of the FMU it loaded


def test_a_sample_on_a_worker_whose_cache_is_not_private_fails_saying_why(tmpdir_here):
    folder = _cache(tmpdir_here)
    folder.mkdir()
    os.chmod(folder, 0o777)
    genuine = b"fmu bytes"
    task = {"index": 3, "key": "k3", "scenario": {"plant": {}}, "fmu_sha256": hashlib.sha256(genuine).hexdigest()}
    record = engine.run_sample_task(task, genuine)
    assert record["status"] == "failed" and record["failure"]["kind"] == "error"
    assert "is writable by others" in record["failure"]["message"]


def _dead_pid() -> int:
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    return int(done.stdout)


def test_a_local_clusters_workers_keep_their_temporary_files_in_one_private_folder(tmpdir_here):
    """What a worker writes (pymp-*, the samples' folders, the FMU cache) is inside one 0700
    folder of the sweep, removed when its cluster closes; one a killed sweep left is removed
    by the next sweep's cluster."""
    stale = tmpdir_here / f"{engine.WORKERS_TMPDIR_PREFIX}{_dead_pid()}-abc"
    (stale / "pymp-xyz").mkdir(parents=True)
    client = engine.open_client(jobs=1, scheduler=None)
    try:
        [worker_tmp] = set(client.run(tempfile.gettempdir).values())
        folder = Path(worker_tmp)
        assert folder.parent == tmpdir_here and folder.name.startswith(f"{engine.WORKERS_TMPDIR_PREFIX}{os.getpid()}-")
        assert stat.S_IMODE(folder.stat().st_mode) == 0o700
        assert not stale.exists()
    finally:
        engine.close_client(client)
    assert not folder.exists()


def test_a_sample_folder_a_killed_worker_left_is_removed_by_the_next_worker(tmpdir_here):
    dead, alive = _dead_pid(), os.getpid()
    left = tmpdir_here / f"{engine.SAMPLE_DIR_PREFIX}{dead}-abc"
    (left / "run" / ".partial-1-2").mkdir(parents=True)
    mine = tmpdir_here / f"{engine.SAMPLE_DIR_PREFIX}{alive}-def"
    mine.mkdir()
    other = tmpdir_here / "cosim-sweep-sample-notapid"
    other.mkdir()
    assert engine.remove_stale_folders(tmpdir_here, engine.SAMPLE_DIR_PREFIX) == [left]
    assert not left.exists() and mine.exists() and other.exists()
