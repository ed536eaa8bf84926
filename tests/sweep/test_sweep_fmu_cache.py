"""The sweep's FMU cache is private and every file in it is checked by its SHA-256 before it runs.

Before: a worker reused any ``TMPDIR/cosim-sweep-fmus-<uid>/<sha256>.fmu`` of the right size
without hashing it, in a folder whoever had made it: a planted FMU of the same size ran its
own code in the sweep while sweep.json recorded the genuine SHA-256. Here the planted file is
the faulty test FMU in mode ``error`` padded (a zip comment) to the size of the healthy one.
"""

from __future__ import annotations

import hashlib
import os
import stat
import tempfile
import zipfile
from pathlib import Path

import pytest

from cosim.errors import CosimError
from cosim.sweep import engine
from cosim.sweep.engine import FmuCacheError, fmu_cache_folder, local_fmu


@pytest.fixture
def tmpdir_here(tmp_path, monkeypatch) -> Path:
    """This test's TMPDIR (tempfile's, which the cache follows), and this process's checks forgotten."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.setattr(engine, "_VERIFIED", {})
    monkeypatch.setattr(engine, "_BYTES_CHECKED", {})
    return folder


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
    import json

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
        for runner in list(engine._RUNNERS.values()):
            runner.close()
        engine._RUNNERS.clear()
    assert record["status"] == "completed", record["failure"]
    assert json.loads(record["files"]["metadata.json"])["fmu"]["sha256"] == sha


def test_a_sample_on_a_worker_whose_cache_is_not_private_fails_saying_why(tmpdir_here):
    folder = _cache(tmpdir_here)
    folder.mkdir()
    os.chmod(folder, 0o777)
    genuine = b"fmu bytes"
    task = {"index": 3, "key": "k3", "scenario": {"plant": {}}, "fmu_sha256": hashlib.sha256(genuine).hexdigest()}
    record = engine.run_sample_task(task, genuine)
    assert record["status"] == "failed" and record["failure"]["kind"] == "error"
    assert "is writable by others" in record["failure"]["message"]


def test_cosim_sweep_refuses_a_cache_writable_by_others_with_exit_2_before_anything_runs(
    tmpdir_here, faulty_fmu_path, faulty_scenario, tmp_path, capsys
):
    from cosim.cli.parser import main

    folder = _cache(tmpdir_here)
    folder.mkdir()
    os.chmod(folder, 0o777)
    out = tmp_path / "sweep"
    scenario = faulty_scenario(faulty_fmu_path, stop=0.2, step=0.01)
    code = main(["sweep", str(scenario), "-o", str(out), "--param", "controller.R=[0.5, 2.0]", "-q"])
    assert code == 2
    assert f"the sweep's FMU cache {folder} is writable by others" in capsys.readouterr().err
    assert not out.exists()
