"""The zip archive of an FMU file checked before anything in it is read or extracted.

:func:`open_fmu_archive` opens it (or says why it is not a readable zip); the checks
refuse entries that would land outside the extraction folder, links, backslashes, names
that differ only in letter case, entries repeated with different contents, a CRC error
and an archive over the caps of :class:`ArchiveLimits` (zip-bomb guard). Where each
problem goes (raised, or a warning while listing) is :class:`_Checks`' choice; see the
module docstring of :mod:`cosim.fmi.archive`, which reads and checks the model description.
"""

from __future__ import annotations

import re
import stat
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from cosim.errors import FmuError

__all__ = ["ArchiveLimits", "open_fmu_archive"]

_ZIP_LOCAL_HEADER_MAGIC = b"PK\x03\x04"
_DRIVE_LETTER = re.compile(r"^[A-Za-z]:")
_MIB = 1 << 20
#: Entries smaller than this are not held to the ratio cap: a few KiB of zeros or of
#: a repetitive table legitimately compress more than 200:1, and cannot fill a disk.
_RATIO_MIN_BYTES = _MIB


@dataclass(frozen=True)
class ArchiveLimits:
    """Caps an FMU archive must respect before it is extracted (zip-bomb guard).

    The defaults are generous for real FMUs and far below what hurts a machine: the
    largest FMUs seen in practice (Modelica models with lookup tables, FMUs with
    embedded solvers or neural-network weights) are a few hundred MiB unpacked and hold
    a few thousand files; a deflate stream of ordinary binaries, XML and C sources
    compresses by 2-20:1, rarely over 100:1, while zip bombs rely on ratios of 1000:1
    and more.

    Parameters
    ----------
    max_uncompressed_bytes : int
        Cap on the sum of the entries' uncompressed sizes (default 2 GiB).
    max_entries : int
        Cap on the number of entries (default 10 000).
    max_compression_ratio : float
        Cap on uncompressed / compressed size, for each entry of at least 1 MiB
        uncompressed and for the archive as a whole once it exceeds 1 MiB
        (default 200).

    Notes
    -----
    The sizes checked are those the zip's central directory declares; Python's
    :mod:`zipfile` never extracts more than an entry declares (it stops and checks
    the CRC), so a lying header cannot extract more than the cap.
    """

    max_uncompressed_bytes: int = 2 << 30
    max_entries: int = 10_000
    max_compression_ratio: float = 200.0

    def __post_init__(self) -> None:
        for name in ("max_uncompressed_bytes", "max_entries", "max_compression_ratio"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise ValueError(f"ArchiveLimits.{name} must be a positive number, got {value!r}")


def _size(n: int) -> str:
    return f"{n} bytes ({n / _MIB:.1f} MiB)" if n >= _MIB else f"{n} bytes"


def _unsafe_entry_reason(name: str) -> str | None:
    normalised = name.replace("\\", "/")
    if normalised.startswith("/"):
        return "is an absolute path"
    if _DRIVE_LETTER.match(normalised):
        return "starts with a drive letter"
    if any(part == ".." for part in PurePosixPath(normalised).parts):
        return "contains a '..' component"
    return None


def open_fmu_archive(path: Path) -> zipfile.ZipFile:
    """``zipfile.ZipFile(path)``, or an FmuError that says why the file is not a readable zip
    (missing, not a file, not a zip, truncated or corrupted, unreadable)."""
    if not path.exists():
        raise FmuError(f"FMU file {path} does not exist")
    if not path.is_file():
        raise FmuError(f"FMU path {path} is not a file")
    try:
        return zipfile.ZipFile(path)
    except zipfile.BadZipFile as exc:
        with open(path, "rb") as stream:
            head = stream.read(4)
        if head == _ZIP_LOCAL_HEADER_MAGIC:
            raise FmuError(
                f"FMU file {path} is a truncated or corrupted zip archive "
                f"(it starts like a zip but {exc}); copy or download it again"
            ) from exc
        raise FmuError(f"FMU file {path} is not a zip archive ({exc}); an .fmu must be a zip file") from exc
    except OSError as exc:
        raise FmuError(f"FMU file {path} cannot be read: {exc}") from exc


_MODEL_DESCRIPTION = "modelDescription.xml"


class _Checks:
    """Where the archive's problems go: raised at once (:class:`cosim.errors.FmuError`),
    or, when the archive is only listed, kept as warnings unless the listing needs what
    is wrong (see "Listing is lenient" in the module docstring)."""

    def __init__(self, *, listing: bool) -> None:
        self.listing = listing
        self.warnings: list[str] = []

    def refuse(self, message: str, *, also_listing: bool = False) -> None:
        """A problem: raised, or kept as a warning while listing (unless ``also_listing``)."""
        if also_listing or not self.listing:
            raise FmuError(message)
        self.warnings.append(message.replace(" is refused:", ":", 1) + " (it would be refused for running)")

    def warn(self, message: str) -> None:
        """A benign defect: a warning in every mode."""
        self.warnings.append(message)


def _check_entry_names(path: Path, archive: zipfile.ZipFile, checks: _Checks) -> list[tuple[zipfile.ZipInfo, ...]]:
    """Check each entry's name; return the entries whose name repeats (each group in
    archive order), whose contents :func:`_check_repeats` compares once the caps hold."""
    seen: dict[str, list[zipfile.ZipInfo]] = {}
    folded: dict[str, str] = {}
    for member in archive.infolist():
        name = member.filename
        reason = _unsafe_entry_reason(name)
        if reason is not None:
            checks.refuse(
                f"FMU file {path} is refused: zip entry {name!r} {reason} and would be "
                "extracted outside the extraction folder"
            )
        if "\\" in name:
            checks.refuse(
                f"FMU file {path} is refused: zip entry {name!r} has a backslash in its name; "
                "zip entry names use '/' as the separator (a backslash is a file-name "
                "character on Linux and a separator on Windows)"
            )
        if stat.S_ISLNK(member.external_attr >> 16):
            checks.refuse(
                f"FMU file {path} is refused: zip entry {name!r} is a symbolic link; "
                "an FMU must hold regular files only"
            )
        seen.setdefault(name, []).append(member)
        key = name.rstrip("/").casefold()
        if key in folded and folded[key] != name.rstrip("/"):
            checks.refuse(
                f"FMU file {path} is refused: zip entries {folded[key]!r} and {name!r} differ "
                "only in letter case; one would overwrite the other on a case-insensitive "
                "file system"
            )
        folded.setdefault(key, name.rstrip("/"))
    return [tuple(group) for group in seen.values() if len(group) > 1]


def _check_repeats(
    path: Path, archive: zipfile.ZipFile, repeats: list[tuple[zipfile.ZipInfo, ...]], checks: _Checks
) -> None:
    """An entry repeated with identical bytes is a warning; with different bytes it is refused
    (which copy a tool reads is undefined). Called once the caps hold: the copies are read."""
    identical = []
    for group in repeats:
        name = group[0].filename
        first = _entry_bytes(path, archive, group[0])
        if any(m.file_size != group[0].file_size or _entry_bytes(path, archive, m) != first for m in group[1:]):
            checks.refuse(
                f"FMU file {path} is refused: zip entry {name!r} appears more than once ({len(group)} "
                "times) with different contents; which copy a tool reads is undefined",
                also_listing=name == _MODEL_DESCRIPTION,
            )
        else:
            identical.append(f"{name!r} ({len(group)} times)")
    if identical:
        shown = ", ".join(identical[:5]) + (f" and {len(identical) - 5} more" if len(identical) > 5 else "")
        checks.warn(
            f"FMU file {path}: zip entries repeat with identical contents: {shown}; "
            "each is used once (a benign defect of the tool that packed the FMU)"
        )


def _entry_bytes(path: Path, archive: zipfile.ZipFile, member: zipfile.ZipInfo) -> bytes:
    try:
        return archive.read(member)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError) as exc:
        raise FmuError(f"FMU file {path} is a corrupted zip archive: entry {member.filename!r}: {exc}") from exc


def _check_limits(path: Path, archive: zipfile.ZipFile, limits: ArchiveLimits, checks: _Checks) -> bool:
    """Check the caps; True if the archive is within all of them."""
    members = archive.infolist()
    within = True

    def over(message: str, *, also_listing: bool = False) -> None:
        nonlocal within
        within = False
        checks.refuse(message, also_listing=also_listing)

    if len(members) > limits.max_entries:
        over(
            f"FMU file {path} is refused: it has {len(members)} zip entries, more than the "
            f"cap of {limits.max_entries} (ArchiveLimits.max_entries)"
        )
    total = sum(m.file_size for m in members)
    if total > limits.max_uncompressed_bytes:
        over(
            f"FMU file {path} is refused: it would extract to {_size(total)}, more than the "
            f"cap of {_size(int(limits.max_uncompressed_bytes))} (ArchiveLimits.max_uncompressed_bytes)"
        )
    cap = limits.max_compression_ratio
    for member in members:
        # a listing reads modelDescription.xml into memory: it keeps to the caps also then
        description = member.filename == _MODEL_DESCRIPTION
        if description and member.file_size > limits.max_uncompressed_bytes:
            over(
                f"FMU file {path} is refused: zip entry {member.filename!r} is {_size(member.file_size)}, "
                f"more than the cap of {_size(int(limits.max_uncompressed_bytes))} "
                "(ArchiveLimits.max_uncompressed_bytes)",
                also_listing=True,
            )
        if member.file_size >= _RATIO_MIN_BYTES:
            ratio = member.file_size / max(member.compress_size, 1)
            if ratio > cap:
                over(
                    f"FMU file {path} is refused: zip entry {member.filename!r} expands "
                    f"{ratio:.0f}:1 ({_size(member.compress_size)} to {_size(member.file_size)}), "
                    f"more than the cap of {cap:g}:1 (ArchiveLimits.max_compression_ratio)",
                    also_listing=description,
                )
    packed = sum(m.compress_size for m in members)
    if total >= _RATIO_MIN_BYTES and total / max(packed, 1) > cap:
        over(
            f"FMU file {path} is refused: its entries expand {total / max(packed, 1):.0f}:1 in all "
            f"({_size(packed)} to {_size(total)}), more than the cap of {cap:g}:1 "
            "(ArchiveLimits.max_compression_ratio)"
        )
    return within


def _check_entries(path: Path, archive: zipfile.ZipFile, limits: ArchiveLimits, checks: _Checks) -> list[str]:
    repeats = _check_entry_names(path, archive, checks)
    if not _check_limits(path, archive, limits, checks):
        # listing an archive over the caps: nothing but modelDescription.xml is read
        checks.warn(f"FMU file {path}: its entries were not read to check their CRCs (the archive is over the caps)")
        return archive.namelist()
    _check_repeats(path, archive, repeats, checks)
    names = archive.namelist()
    try:
        bad_entry = archive.testzip()
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError) as exc:
        raise FmuError(f"FMU file {path} is a corrupted zip archive: {exc}") from exc
    if bad_entry is not None:
        checks.refuse(
            f"FMU file {path} is a corrupted zip archive: entry {bad_entry!r} fails its CRC check",
            also_listing=bad_entry == _MODEL_DESCRIPTION,
        )
    return names
