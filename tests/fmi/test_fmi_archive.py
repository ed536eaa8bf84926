"""cosim.fmi.archive: caps on size, entry count and ratio; unsafe entry names; the
working directory after a failed load.

The bad archives are built here from our FMI 2.0 FMU with :mod:`zipfile`; each must be
refused before anything is extracted, with a message naming the file, the entry and
(for the caps) the sizes and the cap.
"""

from __future__ import annotations

import json
import os
import stat
import warnings
import zipfile
from pathlib import Path

import pytest

from cosim.cli.parser import main
from cosim.errors import FmuError
from cosim.fmi import ArchiveLimits, FmuPlant, extract_fmu, inspect_fmu

ROOT = Path(__file__).resolve().parents[2]
PAPER_S1 = str(ROOT / "scenarios" / "paper-s1.toml")
SHORT = ["--set", "simulation.stop=0.05", "--set", "output.figures=false", "-q"]
MIB = 1 << 20


def _rebuilt(source: Path, target: Path, *, extra=(), replace=None, drop=()) -> Path:
    """``source`` copied entry by entry into ``target``, plus ``extra`` (ZipInfo or name, bytes)."""
    replace = replace or {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # zipfile warns on duplicate names
        with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                if item.filename in drop:
                    continue
                zout.writestr(item, replace.get(item.filename, zin.read(item.filename)))
            for info, data in extra:
                zout.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
    return target


def _refused(path: Path, *fragments: str, limits: ArchiveLimits | None = None) -> str:
    with pytest.raises(FmuError) as caught:
        inspect_fmu(path, limits=limits)
    message = str(caught.value)
    assert path.name in message
    for fragment in fragments:
        assert fragment in message, message
    # the runner refuses it the same way, before extracting
    with pytest.raises(FmuError):
        FmuPlant(path, archive_limits=limits)
    return message


def test_our_fmu_passes_the_default_caps(fmu2_path, fmu3_path):
    for path in (fmu2_path, fmu3_path):
        with extract_fmu(path) as extracted:
            assert (extracted.directory / "modelDescription.xml").is_file()


def test_highly_compressed_entry_is_refused_with_ratio_sizes_and_cap(fmu2_path, tmp_path):
    bomb = _rebuilt(fmu2_path, tmp_path / "bomb.fmu", extra=[("resources/zeros.bin", bytes(8 * MIB))])
    packed = zipfile.ZipFile(bomb).getinfo("resources/zeros.bin").compress_size
    ratio = 8 * MIB / packed
    assert ratio > 200  # deflate packs zeros about 1000:1
    message = _refused(
        bomb, "'resources/zeros.bin'", f"{ratio:.0f}:1", f"{8 * MIB} bytes (8.0 MiB)", f"{packed} bytes", "cap of 200:1"
    )
    assert "max_compression_ratio" in message
    # keyword-overridable: a caller who trusts the file raises the cap
    with extract_fmu(bomb, limits=ArchiveLimits(max_compression_ratio=1e6)) as extracted:
        assert (extracted.directory / "resources" / "zeros.bin").stat().st_size == 8 * MIB


def test_whole_archive_ratio_counts_many_small_entries(fmu2_path, tmp_path):
    # 600 entries of 64 KiB zeros: each below the 1 MiB per-entry threshold, 37.5 MiB in all
    extra = [(f"resources/part{i:03d}.bin", bytes(64 * 1024)) for i in range(600)]
    bomb = _rebuilt(fmu2_path, tmp_path / "many.fmu", extra=extra)
    _refused(bomb, "its entries expand", "in all", "cap of 200:1")


def test_total_uncompressed_size_cap(fmu2_path, tmp_path):
    with zipfile.ZipFile(fmu2_path) as archive:
        total = sum(m.file_size for m in archive.infolist())
    cap = total - 1
    message = _refused(
        fmu2_path,
        f"would extract to {total} bytes",
        f"cap of {cap} bytes",
        "max_uncompressed_bytes",
        limits=ArchiveLimits(max_uncompressed_bytes=cap),
    )
    assert "refused" in message


def test_entry_count_cap_default(fmu2_path, tmp_path):
    with zipfile.ZipFile(fmu2_path) as archive:
        n = len(archive.infolist())
    extra = [(f"resources/e{i:05d}", b"") for i in range(10_001 - n)]
    crowded = _rebuilt(fmu2_path, tmp_path / "crowded.fmu", extra=extra)
    _refused(crowded, "10001 zip entries", "cap of 10000", "max_entries")
    # at the cap exactly it is accepted
    fits = _rebuilt(fmu2_path, tmp_path / "fits.fmu", extra=extra[:-1])
    assert inspect_fmu(fits).model_name == "CartPendulum"


def test_symlink_entry_is_refused(fmu2_path, tmp_path):
    link = zipfile.ZipInfo("resources/passwd")
    link.external_attr = (stat.S_IFLNK | 0o777) << 16
    bad = _rebuilt(fmu2_path, tmp_path / "link.fmu", extra=[(link, b"/etc/passwd")])
    _refused(bad, "'resources/passwd'", "symbolic link")


def test_duplicate_model_description_is_refused(fmu2_path, tmp_path):
    with zipfile.ZipFile(fmu2_path) as archive:
        xml = archive.read("modelDescription.xml")
    bad = _rebuilt(
        fmu2_path, tmp_path / "dup.fmu", extra=[("modelDescription.xml", xml.replace(b"CartPendulum", b"Other"))]
    )
    _refused(bad, "'modelDescription.xml'", "more than once")


def test_entries_repeated_with_identical_bytes_are_a_warning(fmu3_path, tmp_path, capsys):
    """As the Reference FMU Roberts.fmu (FMI 3) repeats its extra/ entries: fmpy reads such an
    archive, so inspect and run do too, with a warning naming the entries; each file is
    extracted once, with the bytes both copies hold."""
    from faults.archives import EXTRA_README, EXTRA_TABLE, make_archive

    roberts_like = make_archive("repeated_identical", tmp_path / "archives", base_fmu=fmu3_path)
    info = inspect_fmu(roberts_like)
    (warning,) = info.warnings
    assert "zip entries repeat with identical contents: 'extra/readme.txt' (2 times)" in warning
    assert "'extra/data/table.csv' (2 times)" in warning and str(roberts_like) in warning
    with extract_fmu(roberts_like) as extracted:
        assert (extracted.directory / "extra/readme.txt").read_bytes() == EXTRA_README
        assert (extracted.directory / "extra/data/table.csv").read_bytes() == EXTRA_TABLE

    assert main(["inspect", str(roberts_like)]) == 0
    captured = capsys.readouterr()
    assert "model 'CartPendulum', FMI 3.0" in captured.out
    assert "warning: " in captured.err and "'extra/readme.txt' (2 times)" in captured.err

    out = tmp_path / "out"
    code = main(["run", PAPER_S1, "--set", f"plant.fmu={roberts_like}", "-o", str(out), "--no-isolation", *SHORT])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "warning: FMU file" in err and "'extra/readme.txt' (2 times)" in err
    metadata = json.loads((out / "metadata.json").read_text())
    assert metadata["status"] == "completed" and metadata["fmu"]["fmi_version"] == "3.0"
    assert metadata["fmu"]["warnings"] == [warning]


def test_entries_repeated_with_different_bytes_are_refused(fmu3_path, tmp_path, capsys):
    from faults.archives import make_archive

    bad = make_archive("repeated_different", tmp_path / "archives", base_fmu=fmu3_path)
    _refused(bad, "zip entry 'extra/readme.txt' appears more than once (2 times) with different contents")
    code = main(["run", PAPER_S1, "--set", f"plant.fmu={bad}", "-o", str(tmp_path / "out"), "--no-isolation", *SHORT])
    assert code == 2 and "with different contents" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_case_colliding_names_are_refused(fmu2_path, tmp_path):
    bad = _rebuilt(fmu2_path, tmp_path / "case.fmu", extra=[("resources/Note.txt", b"a"), ("resources/note.txt", b"b")])
    _refused(bad, "'resources/Note.txt'", "'resources/note.txt'", "letter case")


def test_backslash_in_a_name_is_refused(fmu2_path, tmp_path):
    bad = _rebuilt(fmu2_path, tmp_path / "backslash.fmu", extra=[("resources\\note.txt", b"x")])
    _refused(bad, "'resources\\\\note.txt'", "backslash")


def test_bad_archive_through_cosim_run_is_exit_2(fmu2_path, tmp_path, capsys):
    bad = _rebuilt(fmu2_path, tmp_path / "backslash.fmu", extra=[("resources\\note.txt", b"x")])
    code = main(["run", PAPER_S1, "--set", f"plant.fmu={bad}", "-o", str(tmp_path / "out"), *SHORT])
    assert code == 2
    assert "backslash.fmu is refused" in capsys.readouterr().err


def test_limits_are_checked(fmu2_path):
    for bad in ({"max_entries": 0}, {"max_uncompressed_bytes": -1}, {"max_compression_ratio": True}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            ArchiveLimits(**bad)


# ------------------------------------------------------------ the working directory


def _garbage_binary(fmu2_path: Path, tmp_path: Path) -> Path:
    with zipfile.ZipFile(fmu2_path) as archive:
        library = next(n for n in archive.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so"))
    return _rebuilt(fmu2_path, tmp_path / "garbage.fmu", replace={library: b"this is not a shared library\n" * 64})


def test_failed_load_restores_the_working_directory(fmu2_path, tmp_path, monkeypatch):
    garbage = _garbage_binary(fmu2_path, tmp_path)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FmuError, match=r"invalid ELF header|file too short|not a dynamic"):
        FmuPlant(garbage)
    assert Path(os.getcwd()) == tmp_path


def test_garbage_library_with_relative_output_gives_the_loaders_message(fmu2_path, tmp_path, monkeypatch, capsys):
    """README form `-o out`: the loader's own message and exit 2, not FileNotFoundError: 'out'."""
    garbage = _garbage_binary(fmu2_path, tmp_path)
    monkeypatch.chdir(tmp_path)
    code = main(["run", PAPER_S1, "--set", f"plant.fmu={garbage}", "-o", "out", *SHORT])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "invalid ELF header" in err
    assert "garbage.fmu" in err and "FileNotFoundError" not in err
    assert Path(os.getcwd()) == tmp_path
