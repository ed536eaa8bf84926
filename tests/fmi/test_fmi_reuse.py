"""What a run (and a sweep's child, sample after sample) no longer repeats: the archive
checks, the extraction, fmpy's prototype inspection; and that it still sees a changed file.

References: the extraction and description a process keeps are compared with a fresh,
private extraction of the same file; fmpy's own function prototypes are the reference
for :func:`cosim.fmi.calls.fmpy_class`.
"""

from __future__ import annotations

import gc
import re
import shutil
import zipfile

import pytest
from fmpy import fmi2, fmi3

from cosim.errors import FmuError
from cosim.fmi import FmuPlant, describe_fmu, extract_fmu
from cosim.fmi.extraction import forget_shared_extraction
from cosim.fmi.fmpy_loading import fmpy_class


def _copy_with_description(source, target, edit):
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit(data)
            zout.writestr(item, data)
    return target


def test_shared_extraction_is_one_folder_kept_after_cleanup(fmu2_path, tmp_path):
    fmu = shutil.copy(fmu2_path, tmp_path / "plant.fmu")
    first = extract_fmu(fmu, shared=True)
    second = extract_fmu(fmu, shared=True)
    assert first.shared and second.shared
    assert first.directory == second.directory
    first.cleanup()
    second.cleanup()
    assert (second.directory / "modelDescription.xml").is_file()  # kept for the next caller
    private = extract_fmu(fmu)
    assert not private.shared and private.directory != first.directory
    # the same files as a private extraction of the same archive
    shared_files = sorted(p.relative_to(first.directory) for p in first.directory.rglob("*") if p.is_file())
    private_files = sorted(p.relative_to(private.directory) for p in private.directory.rglob("*") if p.is_file())
    assert shared_files == private_files
    private.cleanup()
    assert not private.directory.exists()


def test_a_file_rewritten_in_place_is_checked_and_unpacked_again(fmu2_path, vendor_fmu_path, tmp_path):
    path = tmp_path / "plant.fmu"
    shutil.copy(fmu2_path, path)
    info, _ = describe_fmu(path)
    folder = extract_fmu(path, shared=True).directory
    shutil.copy(vendor_fmu_path, path)  # another FMU under the same name
    info_after, description = describe_fmu(path)
    assert info_after.sha256 != info.sha256 and description.modelName != info.model_name
    again = extract_fmu(path, shared=True)
    assert again.directory != folder and again.info.sha256 == info_after.sha256
    path.write_bytes(b"not a zip archive")  # and a broken one is refused, not served from memory
    with pytest.raises(FmuError, match="is not a zip archive"):
        describe_fmu(path)
    with pytest.raises(FmuError, match="is not a zip archive"):
        extract_fmu(path, shared=True)


def test_an_fmu_instantiable_once_per_process_gets_private_folders(fmu2_path, tmp_path):
    def only_once(xml: bytes) -> bytes:
        edited = re.sub(rb"<CoSimulation\b", b'<CoSimulation canBeInstantiatedOnlyOncePerProcess="true"', xml)
        assert edited != xml
        return edited

    fmu = _copy_with_description(fmu2_path, tmp_path / "once.fmu", only_once)
    first = extract_fmu(fmu, shared=True)
    second = extract_fmu(fmu, shared=True)
    assert not first.shared and first.directory != second.directory  # each instance its own library copy
    first.cleanup()
    assert not first.directory.exists()
    second.cleanup()


def test_a_retired_folder_goes_once_its_last_user_lets_go(fmu2_path, tmp_path):
    fmu = shutil.copy(fmu2_path, tmp_path / "plant.fmu")
    held = extract_fmu(fmu, shared=True)
    forget_shared_extraction(fmu)
    fresh = extract_fmu(fmu, shared=True)
    assert fresh.directory != held.directory
    assert held.directory.is_dir()  # still in use
    folder = held.directory
    held.cleanup()
    del held
    gc.collect()
    assert not folder.exists()
    fresh.cleanup()


def test_a_plant_that_could_not_be_freed_retires_the_shared_folder(fmu2_path, tmp_path):
    fmu = shutil.copy(fmu2_path, tmp_path / "plant.fmu")
    plant = FmuPlant(fmu, shared_extraction=True)
    folder = plant.extraction_dir
    plant.initialize(0.0)
    fmi = plant._fmi
    free = fmi.free

    def failing_free():
        free()  # the instance is freed; the plant is told it was not
        raise RuntimeError("fmi2FreeInstance failed")

    fmi.free = failing_free
    plant.close()
    with FmuPlant(fmu, shared_extraction=True) as next_plant:
        assert next_plant.extraction_dir != folder  # its library is never loaded again in this process
    with FmuPlant(fmu, shared_extraction=True) as healthy:
        shared = healthy.extraction_dir
    with FmuPlant(fmu, shared_extraction=True) as after_healthy:
        assert after_healthy.extraction_dir == shared


@pytest.mark.parametrize(
    "version, cls",
    [(2, fmi2.FMU2Slave), (2, fmi2.FMU2Model), (3, fmi3.FMU3Slave), (3, fmi3.FMU3Model)],
    ids=["fmi2-cs", "fmi2-me", "fmi3-cs", "fmi3-me"],
)
def test_prototypes_worked_out_once_equal_fmpys_own(version, cls, fmu2_path, fmu3_path):
    path = fmu2_path if version == 2 else fmu3_path
    with extract_fmu(path) as extracted:
        description = extracted.model_description
        interface = description.coSimulation if cls in (fmi2.FMU2Slave, fmi3.FMU3Slave) else description.modelExchange
        kwargs = dict(
            guid=description.guid, unzipDirectory=str(extracted.directory), modelIdentifier=interface.modelIdentifier
        )
        reference = cls(**kwargs)
        loads = [fmpy_class(cls)(**kwargs) for _ in range(2)]  # the first asks fmpy, the second reuses
        assert fmpy_class(cls) is type(loads[0]) and type(loads[0]).__name__ == cls.__name__
        expected = {n: (f.argnames, f.argtypes, f.restype) for n, f in reference._functions.items()}
        assert len(expected) > 20
        for fmu in loads:
            assert {n: (f.argnames, f.argtypes, f.restype) for n, f in fmu._functions.items()} == expected
        for fmu in (reference, *loads):
            fmu.freeLibrary()


def test_a_file_changed_within_a_tick_of_the_file_systems_clock_is_seen_by_its_sha256(
    fmu2_path, vendor_fmu_path, tmp_path, monkeypatch
):
    import cosim.fmi.file_cache as file_cache

    path = tmp_path / "plant.fmu"
    shutil.copy(fmu2_path, path)
    frozen = file_cache.file_signature(path)
    # a coarse clock: the rewrite below leaves the times (and here the size) as they were
    monkeypatch.setattr(file_cache, "file_signature", lambda p: frozen)
    first, _ = describe_fmu(path)
    folder = extract_fmu(path, shared=True).directory
    shutil.copy(vendor_fmu_path, path)
    after, description = describe_fmu(path)
    assert after.sha256 != first.sha256 and description.modelName != first.model_name
    again = extract_fmu(path, shared=True)
    assert again.directory != folder and again.model_description.modelName == description.modelName


def test_a_racy_answer_verified_after_the_window_is_trusted_again(fmu2_path, tmp_path, monkeypatch):
    import cosim.fmi.archive as archive

    path = tmp_path / "plant.fmu"
    shutil.copy(fmu2_path, path)
    describe_fmu(path)  # read just after the copy: racy
    hashed = []
    real = archive.sha256_of_file
    monkeypatch.setattr(archive, "sha256_of_file", lambda p: hashed.append(p) or real(p))
    now = archive.time.time_ns()
    monkeypatch.setattr(archive.time, "time_ns", lambda: now + 3 * archive.RACY_NS)  # later
    describe_fmu(path)
    assert len(hashed) == 1  # verified once, past the window
    describe_fmu(path)
    describe_fmu(path)
    assert len(hashed) == 1  # then trusted by its stat signature (a sweep: every sample)


def test_the_file_cache_keeps_its_last_answers_and_misses_a_rewritten_or_missing_file(tmp_path):
    import os

    from cosim.fmi.file_cache import FileCache

    cache = FileCache(size=2)
    files = [tmp_path / f"f{i}" for i in range(3)]
    for i, path in enumerate(files):
        path.write_bytes(b"x" * (i + 1))
        cache.store(cache.key(path, "option"), i)
    assert [cache.get(cache.key(path, "option")) for path in files] == [None, 1, 2]  # the oldest went first
    assert cache.get(cache.key(files[2], "other option")) is None
    os.utime(files[2], ns=(1_000_000_000, 1_000_000_000))  # rewritten: another signature
    assert cache.get(cache.key(files[2], "option")) is None
    assert cache.key(tmp_path / "missing", "option") is None
    cache.store(None, 3)  # nothing kept for a file that cannot be stat'ed
    cache.store(cache.key(files[1], "other option"), 4)
    cache.forget_path(str(files[1]))
    assert cache.get(cache.key(files[1], "option")) is None and cache.get(cache.key(files[1], "other option")) is None
