"""Open and check an FMU file before anything runs; extract it safely.

Every check raises :class:`cosim.errors.FmuError` with a message naming the file and
the problem, so a user can fix the input without reading the code:

* the path does not exist or is not a file;
* the file is not a zip archive, or is a truncated / corrupted one (bad CRC);
* a zip entry would land outside the extraction folder (absolute path, drive letter,
  ``..`` component): such archives are refused, not "sanitised";
* ``modelDescription.xml`` is missing, not well-formed XML, or invalid against the
  FMI schema (fmpy's validation, whose problems are quoted);
* the FMI version is not supported (only 2.0 and 3.x are; FMI 1.0 is refused);
* there is no binary for this platform for any interface the FMU declares (the error
  lists the platforms that are there, and says whether C sources are included).

:func:`inspect_fmu` checks and describes a file (:class:`FmuInfo`, including the
file's SHA-256), :func:`describe_fmu` also returns fmpy's parsed model description;
:func:`extract_fmu` additionally unpacks it into a private temporary
folder that :meth:`ExtractedFmu.cleanup` (or leaving the ``with`` block) removes.
"""

from __future__ import annotations

import hashlib
import re
import shutil
import tempfile
import weakref
import xml.etree.ElementTree as ET
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

import fmpy
from fmpy.model_description import ModelDescription, ValidationError, read_model_description

from cosim.errors import FmuError

__all__ = ["FmuInfo", "ExtractedFmu", "inspect_fmu", "describe_fmu", "extract_fmu",
           "sha256_of_file", "binary_platform_dir"]

_SHARED_LIBRARY_EXTENSION = fmpy.sharedLibraryExtension
_ZIP_LOCAL_HEADER_MAGIC = b"PK\x03\x04"
_DRIVE_LETTER = re.compile(r"^[A-Za-z]:")


@dataclass(frozen=True)
class FmuInfo:
    """What a checked FMU file is.

    Attributes
    ----------
    path : Path
        Absolute path of the ``.fmu`` file.
    sha256 : str
        SHA-256 of the file (hex), for run metadata.
    model_name : str
        ``modelName`` of the model description.
    fmi_version : str
        ``fmiVersion`` attribute, ``"2.0"`` or ``"3.x"``.
    guid : str
        FMI 2 ``guid`` / FMI 3 ``instantiationToken``.
    has_cs, has_me : bool
        The model description declares Co-Simulation / Model Exchange.
    cs_binary, me_binary : bool
        That interface has a binary for this platform in the archive.
    platforms : tuple of str
        Platform folders present under ``binaries/`` (sorted).
    has_sources : bool
        The archive ships C sources (``sources/``).
    generation_tool : str or None
        ``generationTool`` of the model description.
    number_of_states : int
        Number of continuous states (from ``ModelStructure/Derivatives``).
    number_of_event_indicators : int
        Number of event indicators (state events) the FMU declares.
    """

    path: Path
    sha256: str
    model_name: str
    fmi_version: str
    guid: str
    has_cs: bool
    has_me: bool
    cs_binary: bool
    me_binary: bool
    platforms: tuple[str, ...]
    has_sources: bool
    generation_tool: str | None
    number_of_states: int
    number_of_event_indicators: int

    @property
    def fmi_major(self) -> int:
        """2 or 3."""
        return int(self.fmi_version.split(".")[0])


def sha256_of_file(path: Path) -> str:
    """Return the SHA-256 (hex) of the file at ``path``, read in 1 MiB chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for chunk in iter(lambda: stream.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def binary_platform_dir(fmi_version: str) -> str:
    """Name of this platform's folder under ``binaries/`` for the given FMI version.

    FMI 2.0 uses ``linux64`` / ``win64`` / ``darwin64``; FMI 3.0 uses platform tuples
    such as ``x86_64-linux``.
    """
    return fmpy.platform if fmi_version == "2.0" else fmpy.platform_tuple


def _unsafe_entry_reason(name: str) -> str | None:
    normalised = name.replace("\\", "/")
    if normalised.startswith("/"):
        return "is an absolute path"
    if _DRIVE_LETTER.match(normalised):
        return "starts with a drive letter"
    if any(part == ".." for part in PurePosixPath(normalised).parts):
        return "contains a '..' component"
    return None


def _open_zip(path: Path) -> zipfile.ZipFile:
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
        raise FmuError(
            f"FMU file {path} is not a zip archive ({exc}); an .fmu must be a zip file"
        ) from exc
    except OSError as exc:
        raise FmuError(f"FMU file {path} cannot be read: {exc}") from exc


def _check_entries(path: Path, archive: zipfile.ZipFile) -> list[str]:
    names = archive.namelist()
    for name in names:
        reason = _unsafe_entry_reason(name)
        if reason is not None:
            raise FmuError(
                f"FMU file {path} is refused: zip entry {name!r} {reason} and would be "
                "extracted outside the extraction folder"
            )
    try:
        bad_entry = archive.testzip()
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError) as exc:
        raise FmuError(f"FMU file {path} is a corrupted zip archive: {exc}") from exc
    if bad_entry is not None:
        raise FmuError(
            f"FMU file {path} is a corrupted zip archive: entry {bad_entry!r} fails its CRC check"
        )
    return names


def _check_fmi_version(path: Path, xml_bytes: bytes) -> str:
    try:
        root = ET.fromstring(xml_bytes)
    except ET.ParseError as exc:
        raise FmuError(
            f"FMU file {path}: modelDescription.xml is not well-formed XML ({exc})"
        ) from exc
    if root.tag != "fmiModelDescription":
        raise FmuError(
            f"FMU file {path}: modelDescription.xml has root element <{root.tag}>, "
            "expected <fmiModelDescription>"
        )
    version = root.get("fmiVersion")
    if version is None:
        raise FmuError(
            f"FMU file {path}: modelDescription.xml has no fmiVersion attribute"
        )
    if version == "2.0" or re.fullmatch(r"3\.\d+(\.\d+)?(-.+)?", version):
        return version
    if version.startswith("1."):
        raise FmuError(
            f"FMU file {path}: FMI version {version} (FMI 1.0) is not supported; "
            "export the model as FMI 2.0 or 3.0"
        )
    raise FmuError(
        f"FMU file {path}: FMI version {version!r} is not supported; expected 2.0 or 3.x"
    )


def _read_description(path: Path, archive: zipfile.ZipFile, names: list[str], *,
                      validate: bool = True) -> ModelDescription:
    if "modelDescription.xml" not in names:
        raise FmuError(
            f"FMU file {path} has no modelDescription.xml at the top level of the archive"
        )
    xml_bytes = archive.read("modelDescription.xml")
    _check_fmi_version(path, xml_bytes)
    try:
        return read_model_description(str(path), validate=validate)
    except ValidationError as exc:
        problems = "; ".join(str(p) for p in exc.problems[:8])
        raise FmuError(f"FMU file {path}: modelDescription.xml is invalid: {problems}") from exc
    except Exception as exc:  # lxml / fmpy raise various types for schema problems
        raise FmuError(f"FMU file {path}: modelDescription.xml is invalid: {exc}") from exc


def _binary_entry(description: ModelDescription, model_identifier: str) -> str:
    folder = binary_platform_dir(description.fmiVersion)
    return f"binaries/{folder}/{model_identifier}{_SHARED_LIBRARY_EXTENSION}"


def _describe(path: Path, archive: zipfile.ZipFile, *, require_binary: bool,
              validate: bool = True) -> tuple[FmuInfo, ModelDescription]:
    names = _check_entries(path, archive)
    description = _read_description(path, archive, names, validate=validate)
    name_set = set(names)
    platforms = sorted({
        PurePosixPath(n).parts[1]
        for n in names
        if n.startswith("binaries/") and len(PurePosixPath(n).parts) >= 3
    })
    cs = description.coSimulation
    me = description.modelExchange
    if require_binary and cs is None and me is None:  # nothing this toolkit could run
        raise FmuError(
            f"FMU file {path}: modelDescription.xml declares neither CoSimulation "
            "nor ModelExchange"
        )
    cs_binary = cs is not None and _binary_entry(description, cs.modelIdentifier) in name_set
    me_binary = me is not None and _binary_entry(description, me.modelIdentifier) in name_set
    has_sources = any(n.startswith("sources/") and not n.endswith("/") for n in names)
    if require_binary and not (cs_binary or me_binary):
        wanted = binary_platform_dir(description.fmiVersion)
        identifiers = sorted({i.modelIdentifier for i in (cs, me) if i is not None})
        there = ", ".join(platforms) if platforms else "none"
        hint = (" It ships C sources, so it can be rebuilt for this platform."
                if has_sources else "")
        raise FmuError(
            f"FMU file {path} has no binary for this platform: expected "
            f"binaries/{wanted}/{' or '.join(i + _SHARED_LIBRARY_EXTENSION for i in identifiers)};"
            f" platforms in the archive: {there}.{hint}"
        )
    info = FmuInfo(
        path=path,
        sha256=sha256_of_file(path),
        model_name=description.modelName,
        fmi_version=description.fmiVersion,
        guid=description.guid,
        has_cs=cs is not None,
        has_me=me is not None,
        cs_binary=cs_binary,
        me_binary=me_binary,
        platforms=tuple(platforms),
        has_sources=has_sources,
        generation_tool=description.generationTool,
        number_of_states=len(description.derivatives),
        number_of_event_indicators=int(description.numberOfEventIndicators or 0),
    )
    return info, description


def inspect_fmu(fmu_path: str | Path, *, require_binary: bool = True) -> FmuInfo:
    """Check an FMU file and describe it, without extracting it.

    Parameters
    ----------
    fmu_path : str or Path
        The ``.fmu`` file.
    require_binary : bool, keyword-only
        Raise if the FMU cannot run here (default): it declares neither Co-Simulation
        nor Model Exchange, or no declared interface has a binary for this platform.

    Returns
    -------
    FmuInfo

    Raises
    ------
    cosim.errors.FmuError
        For each problem listed in the module docstring.
    """
    return describe_fmu(fmu_path, require_binary=require_binary)[0]


def describe_fmu(fmu_path: str | Path, *, require_binary: bool = True, validate: bool = True
                 ) -> tuple[FmuInfo, ModelDescription]:
    """Check an FMU file like :func:`inspect_fmu`; also return its parsed model description.

    Parameters
    ----------
    fmu_path : str or Path
        The ``.fmu`` file.
    require_binary : bool, keyword-only
        As for :func:`inspect_fmu`.
    validate : bool, keyword-only
        Check ``modelDescription.xml`` against the FMI schema with fmpy (default). With
        False it must still be well-formed XML of a supported FMI version that fmpy can
        read: for listing a vendor FMU whose description strays from the schema.

    Returns
    -------
    info : FmuInfo
    model_description : fmpy.model_description.ModelDescription
        As read (and validated) by fmpy, for callers that list the variables.

    Raises
    ------
    cosim.errors.FmuError
        For each problem listed in the module docstring.
    """
    path = Path(fmu_path).expanduser().resolve()
    with _open_zip(path) as archive:
        return _describe(path, archive, require_binary=require_binary, validate=validate)


class ExtractedFmu:
    """A checked FMU unpacked into a private temporary folder.

    Use as a context manager or call :meth:`cleanup`; cleanup is idempotent.

    Attributes
    ----------
    info : FmuInfo
    model_description : fmpy.model_description.ModelDescription
    directory : Path
        The extraction folder (deleted by :meth:`cleanup`).
    """

    def __init__(self, info: FmuInfo, model_description: ModelDescription, directory: Path):
        self.info = info
        self.model_description = model_description
        self.directory = directory
        # Removed also when the object is garbage-collected or the interpreter exits.
        self._finalizer = weakref.finalize(self, shutil.rmtree, str(directory), ignore_errors=True)

    def cleanup(self) -> None:
        """Delete the extraction folder; safe to call more than once."""
        self._finalizer()

    def __enter__(self) -> "ExtractedFmu":
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.cleanup()


def extract_fmu(fmu_path: str | Path, *, require_binary: bool = True) -> ExtractedFmu:
    """Check an FMU file (see :func:`inspect_fmu`) and extract it into a temporary folder.

    Parameters
    ----------
    fmu_path : str or Path
        The ``.fmu`` file.
    require_binary : bool, keyword-only
        Raise if no declared interface has a binary for this platform (default).

    Returns
    -------
    ExtractedFmu
        Remove the folder with :meth:`ExtractedFmu.cleanup` or a ``with`` block.

    Raises
    ------
    cosim.errors.FmuError
        For each problem listed in the module docstring, and if extraction fails.
    """
    path = Path(fmu_path).expanduser().resolve()
    with _open_zip(path) as archive:
        info, description = _describe(path, archive, require_binary=require_binary)
        directory = Path(tempfile.mkdtemp(prefix=f"cosim-fmu-{info.model_name}-"))
        try:
            root = directory.resolve()
            for member in archive.infolist():
                target = (root / member.filename.replace("\\", "/")).resolve()
                # Second line of defence after _check_entries: never write outside root.
                if root != target and root not in target.parents:
                    raise FmuError(
                        f"FMU file {path} is refused: zip entry {member.filename!r} would be "
                        "extracted outside the extraction folder"
                    )
                archive.extract(member, root)
        except FmuError:
            shutil.rmtree(directory, ignore_errors=True)
            raise
        except (OSError, zipfile.BadZipFile, zlib.error) as exc:
            shutil.rmtree(directory, ignore_errors=True)
            raise FmuError(f"FMU file {path} could not be extracted: {exc}") from exc
    return ExtractedFmu(info, description, directory)
