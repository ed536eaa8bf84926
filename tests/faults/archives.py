"""Hand-made hostile or broken FMU archives for the archive-limit tests (issue 14, item 5).

Each kind but ``not_a_zip`` starts from a valid FMU (by default the healthy FaultyPlant,
mode ``none``) and adds or replaces one thing, so the only reason to refuse the
archive is the defect it is named after. Sizes are parameters so the tests stay small:
a test sets the tool's cap below the archive's size, not the archive above a
production cap.

Kinds (see :data:`ARCHIVE_KINDS`):

``zip_bomb``
    ``entries`` (default 8) entries ``resources/zeros_<i>.bin`` of ``entry_size``
    (default 1 MiB) zero bytes, deflated: about 1 KiB each on disk, ``entries *
    entry_size`` uncompressed (a large total *and* a high ratio).
``high_ratio``
    one entry ``resources/zeros.bin`` of ``entry_size`` zero bytes: a ratio near 1000:1
    with a modest total.
``large_total``
    one *stored* entry ``resources/noise.bin`` of ``entry_size`` pseudo-random bytes:
    a large total with a ratio of 1 (a size cap alone must catch it).
``many_entries``
    ``entries`` (default 5000) one-byte entries ``resources/many/<i>.txt``.
``symlink``
    ``resources/link`` a Unix symbolic-link entry (mode 0o120777) pointing at
    ``/etc/passwd``.
``duplicate_names``
    two ``modelDescription.xml`` entries; the second has another GUID (so a tool that
    silently takes the second one fails later, at instantiation, with "wrong GUID").
``case_collision``
    ``resources/Note.txt`` and ``resources/note.txt``.
``backslash_name``
    ``resources\\note.txt`` (a backslash inside the name).
``path_traversal``
    ``../outside.txt`` (a name that leaves the extraction folder).
``not_a_zip``
    a text file named ``.fmu``.
``garbage_binary``
    the FMU with its shared library replaced by bytes that are not ELF (so the loader
    fails with "invalid ELF header").
"""

from __future__ import annotations

import os
import random
import warnings
import zipfile
from pathlib import Path

#: kind -> what is wrong with it (one line, for README tables and test ids).
ARCHIVE_KINDS: dict[str, str] = {
    "zip_bomb": "entries of zeros whose total expands far beyond the archive's size",
    "high_ratio": "one entry with a compression ratio near 1000:1",
    "large_total": "one stored (ratio 1) entry: a large total uncompressed size only",
    "many_entries": "thousands of tiny entries",
    "symlink": "a symbolic-link entry resources/link -> /etc/passwd",
    "duplicate_names": "two modelDescription.xml entries (the second with another GUID)",
    "case_collision": "resources/Note.txt and resources/note.txt",
    "backslash_name": "an entry named resources\\note.txt",
    "path_traversal": "an entry named ../outside.txt",
    "not_a_zip": "a text file with the .fmu extension",
    "garbage_binary": "a valid FMU whose shared library is not ELF (invalid ELF header)",
}

MIB = 1 << 20
GARBAGE_LIBRARY = b"this is not a shared library, it has no ELF header\n" * 64
SECOND_GUID = "{00000000-0000-4000-8000-00000000dead}"


class ArchiveKindError(ValueError):
    """An unknown archive kind or a bad size."""


def _copy_base(base_fmu: Path, archive: zipfile.ZipFile, *, replace: dict[str, bytes] | None = None) -> None:
    replace = replace or {}
    with zipfile.ZipFile(base_fmu) as base:
        for item in base.infolist():
            data = replace.get(item.filename, base.read(item.filename))
            archive.writestr(item, data)


def _shared_library_name(base_fmu: Path) -> str:
    with zipfile.ZipFile(base_fmu) as base:
        names = [n for n in base.namelist() if n.startswith("binaries/") and n.endswith(".so")]
    if not names:
        raise ArchiveKindError(f"{base_fmu}: no binaries/*/*.so entry to replace")
    return names[0]


def make_archive(
    kind: str, out_dir: Path, *, base_fmu: Path, entry_size: int = MIB, entries: int | None = None
) -> Path:
    """Write the archive ``kind`` to ``out_dir/<kind>.fmu`` and return its path.

    Parameters
    ----------
    kind : str
        One of :data:`ARCHIVE_KINDS`.
    out_dir : Path
        Destination folder (created if missing).
    base_fmu : Path
        The valid FMU the archive starts from (ignored by ``not_a_zip``).
    entry_size : int
        Bytes per entry of ``zip_bomb``, ``high_ratio`` and ``large_total`` [1 MiB].
    entries : int, optional
        Entry count of ``zip_bomb`` [8] and ``many_entries`` [5000].

    Raises
    ------
    ArchiveKindError
        On an unknown kind or a size < 1.
    """
    if kind not in ARCHIVE_KINDS:
        raise ArchiveKindError(f"kind = {kind!r}: expected one of {', '.join(ARCHIVE_KINDS)}")
    if entry_size < 1 or (entries is not None and entries < 1):
        raise ArchiveKindError(f"entry_size = {entry_size}, entries = {entries}: expected >= 1")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{kind}.fmu"
    partial = out_dir / f".{kind}.fmu.{os.getpid()}.partial"
    if kind == "not_a_zip":
        partial.write_bytes(b"This is not a zip archive, although its name ends in .fmu.\n")
        os.replace(partial, target)
        return target
    base_fmu = Path(base_fmu)
    replace = {}
    if kind == "garbage_binary":
        replace[_shared_library_name(base_fmu)] = GARBAGE_LIBRARY
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        _copy_base(base_fmu, archive, replace=replace)
        if kind == "zip_bomb":
            zeros = bytes(entry_size)
            for index in range(8 if entries is None else entries):
                archive.writestr(f"resources/zeros_{index}.bin", zeros, compresslevel=9)
        elif kind == "high_ratio":
            archive.writestr("resources/zeros.bin", bytes(entry_size), compresslevel=9)
        elif kind == "large_total":
            noise = random.Random(14).randbytes(entry_size)
            archive.writestr("resources/noise.bin", noise, compress_type=zipfile.ZIP_STORED)
        elif kind == "many_entries":
            for index in range(5000 if entries is None else entries):
                archive.writestr(f"resources/many/{index:05d}.txt", b"x")
        elif kind == "symlink":
            link = zipfile.ZipInfo("resources/link")
            link.create_system = 3  # Unix, so external_attr holds a st_mode
            link.external_attr = 0o120777 << 16
            archive.writestr(link, "/etc/passwd", compress_type=zipfile.ZIP_STORED)
        elif kind == "duplicate_names":
            with zipfile.ZipFile(base_fmu) as base:
                description = base.read("modelDescription.xml").decode("utf-8")
            first_guid = description.split('guid="', 1)[1].split('"', 1)[0]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # zipfile: "Duplicate name"
                archive.writestr("modelDescription.xml", description.replace(first_guid, SECOND_GUID))
        elif kind == "case_collision":
            archive.writestr("resources/Note.txt", b"upper case N\n")
            archive.writestr("resources/note.txt", b"lower case n\n")
        elif kind == "backslash_name":
            archive.writestr("resources\\note.txt", b"a backslash in the entry name\n")
        elif kind == "path_traversal":
            archive.writestr("../outside.txt", b"written outside the extraction folder\n")
    os.replace(partial, target)
    return target
