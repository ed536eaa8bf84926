"""Open and check an FMU file before anything runs; extract it safely.

Every check raises :class:`cosim.errors.FmuError` with a message naming the file and
the problem, so a user can fix the input without reading the code:

* the path does not exist or is not a file;
* the file is not a zip archive, or is a truncated / corrupted one (bad CRC);
* a zip entry would land outside the extraction folder (absolute path, drive letter,
  ``..`` component): such archives are refused, not "sanitised";
* a zip entry is a symbolic link, has a backslash in its name, appears twice with
  different contents, or differs from another only in letter case (it would
  overwrite it on a case-insensitive file system): refused, naming the entry. An
  entry repeated with identical bytes (as the Reference FMU ``Roberts.fmu`` repeats
  its ``extra/`` files) is benign: a warning (:attr:`FmuInfo.warnings`), the
  archive is accepted and each file extracted once;
* the archive exceeds the caps of :class:`ArchiveLimits` (total uncompressed size,
  number of entries, compression ratio): refused before anything is extracted, with
  the sizes and the cap in the message;
* ``modelDescription.xml`` is missing, not well-formed XML, or invalid against the
  FMI schema (fmpy's validation, whose problems are quoted);
* the FMI version is not supported (only 2.0 and 3.x are; FMI 1.0 is refused);
* there is no binary for this platform for any interface the FMU declares (the error
  lists the platforms that are there, and says whether C sources are included).

:func:`inspect_fmu` checks and describes a file (:class:`FmuInfo`, including the
file's SHA-256), :func:`describe_fmu` also returns fmpy's parsed model description;
:func:`cosim.fmi.extraction.extract_fmu` additionally unpacks it.

Listing is lenient
------------------
``describe_fmu(..., listing=True)`` (``cosim inspect``) reads the model description
only, so what matters only for extracting or running the FMU is a warning there
(:attr:`FmuInfo.warnings`), not a refusal: unsafe, linked, case-colliding or
repeated entries other than ``modelDescription.xml``, the caps on the other
entries, a CRC error in another entry, a missing binary, an invalid schema, FMI
1.0. What stops the listing itself still refuses: a file that is not a readable
zip, no (or an ambiguous, or an oversized) ``modelDescription.xml``, one that is
not well-formed XML or that fmpy cannot read.

Checked once per process
------------------------
A run asks about its FMU several times (the plant, the mapping's plausibility check,
its linearisation), and a sweep's child runs hundreds of samples of one FMU. So the
checks and the parsed description are kept per process, keyed by the file's path and
its ``stat`` signature (device, inode, size, modification and change times, to the
nanosecond: the signature git's index trusts), and by the options; a file replaced or
rewritten in place is checked again. As in git, an answer read within 2 s of the
file's last change is trusted only while the file's SHA-256 is the same (a rewrite
within one tick of the file system's coarse clock keeps the times). Errors are never
kept: a bad file is refused every time, with its message.

"""

from __future__ import annotations

import hashlib
import re
import time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

import fmpy
from fmpy.model_description import ModelDescription, ValidationError, read_model_description

from cosim.errors import FmuError
from cosim.fmi.file_cache import FileCache
from cosim.fmi.zip_checks import (
    _MODEL_DESCRIPTION,
    ArchiveLimits,
    _check_entries,
    _Checks,
    _entry_bytes,
    _size,
    open_fmu_archive,
)

__all__ = [
    "ArchiveLimits",
    "Finding",
    "FmuInfo",
    "FmuValidation",
    "binary_platform_dir",
    "describe_fmu",
    "inspect_fmu",
    "sha256_of_file",
    "validate_fmu",
]

_SHARED_LIBRARY_EXTENSION = fmpy.sharedLibraryExtension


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
    warnings : tuple of str
        What is odd about the archive but does not stop it (entries repeated with
        identical bytes; while listing, also what would refuse a run), each naming
        the file: for the user to read (``cosim inspect`` and ``cosim run`` print them
        on stderr; a run's ``metadata.json`` keeps them with the FMU's provenance).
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
    warnings: tuple[str, ...] = ()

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


def _check_fmi_version(path: Path, xml_bytes: bytes, checks: _Checks) -> str:
    try:
        root = ET.fromstring(xml_bytes)
    except ET.ParseError as exc:
        raise FmuError(f"FMU file {path}: modelDescription.xml is not well-formed XML ({exc})") from exc
    if root.tag != "fmiModelDescription":
        raise FmuError(
            f"FMU file {path}: modelDescription.xml has root element <{root.tag}>, expected <fmiModelDescription>"
        )
    version = root.get("fmiVersion")
    if version is None:
        raise FmuError(f"FMU file {path}: modelDescription.xml has no fmiVersion attribute")
    if version == "2.0" or re.fullmatch(r"3\.\d+(\.\d+)?(-.+)?", version):
        return version
    if version.startswith("1."):
        # fmpy reads FMI 1.0 descriptions: a listing shows them, a run cannot use them
        checks.refuse(
            f"FMU file {path}: FMI version {version} (FMI 1.0) is not supported; export the model as FMI 2.0 or 3.0"
        )
        return version
    raise FmuError(f"FMU file {path}: FMI version {version!r} is not supported; expected 2.0 or 3.x")


def _ordinal(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"


def _check_model_structure(path: Path, xml_bytes: bytes) -> None:
    """Every variable ``<ModelStructure>`` names exists: FMI 2 by its 1-based ``index`` among the
    ScalarVariables, FMI 3 by its ``valueReference``, in the element's attribute and in its
    ``dependencies``. fmpy indexes its variable list with them, and a bad one surfaced as
    "list index out of range" with no element named."""
    root = ET.fromstring(xml_bytes)  # well-formed: checked by _check_fmi_version
    variables = root.find("ModelVariables")
    structure = root.find("ModelStructure")
    if variables is None or structure is None:
        return
    fmi2 = root.get("fmiVersion") == "2.0"
    if fmi2:
        n = len(variables.findall("ScalarVariable"))
        attribute, known = "index", {str(i) for i in range(1, n + 1)}
        expected = f"an index of one of the {n} ScalarVariables (1 to {n})"
    else:
        attribute = "valueReference"
        known = {v.get("valueReference", "") for v in variables}
        expected = f"the value reference of one of the {len(variables)} ModelVariables"
    for group in structure if fmi2 else [structure]:
        for position, element in enumerate(group, start=1):
            words = [(attribute, element.get(attribute, ""))]
            words += [("dependencies", word) for word in (element.get("dependencies") or "").split()]
            for name, value in words:
                if value not in known:
                    where = (
                        f'<{group.tag}><{element.tag} {attribute}="{element.get(attribute)}">'
                        if fmi2
                        else (f'<{element.tag} {attribute}="{element.get(attribute)}">')
                    )
                    of = (
                        f"the {_ordinal(position)} element of <{group.tag}>"
                        if fmi2
                        else f"its {_ordinal(position)} element"
                    )
                    raise FmuError(
                        f"FMU file {path}: modelDescription.xml: <ModelStructure>{where} ({of}): "
                        f"{name} {value!r} is not {expected}"
                    )


def _read_description(
    path: Path, archive: zipfile.ZipFile, names: list[str], checks: _Checks, *, validate: bool = True
) -> ModelDescription:
    if _MODEL_DESCRIPTION not in names:
        raise FmuError(f"FMU file {path} has no modelDescription.xml at the top level of the archive")
    xml_bytes = _entry_bytes(path, archive, archive.getinfo(_MODEL_DESCRIPTION))
    _check_fmi_version(path, xml_bytes, checks)
    # fmpy cannot read such a description, listed or run: refused in both
    _check_model_structure(path, xml_bytes)
    try:
        return read_model_description(str(path), validate=validate and not checks.listing)
    except ValidationError as exc:
        problems = "; ".join(str(p) for p in exc.problems[:8])
        raise FmuError(f"FMU file {path}: modelDescription.xml is invalid: {problems}") from exc
    except Exception as exc:  # lxml / fmpy raise various types for schema problems
        raise FmuError(f"FMU file {path}: modelDescription.xml is invalid: {exc}") from exc


def _binary_entry(description: ModelDescription, model_identifier: str) -> str:
    folder = binary_platform_dir(description.fmiVersion)
    return f"binaries/{folder}/{model_identifier}{_SHARED_LIBRARY_EXTENSION}"


def _describe(
    path: Path,
    archive: zipfile.ZipFile,
    *,
    require_binary: bool,
    validate: bool = True,
    limits: ArchiveLimits | None = None,
    listing: bool = False,
) -> tuple[FmuInfo, ModelDescription]:
    checks = _Checks(listing=listing)
    names = _check_entries(path, archive, limits or ArchiveLimits(), checks)
    description = _read_description(path, archive, names, checks, validate=validate)
    name_set = set(names)
    platforms = sorted(
        {PurePosixPath(n).parts[1] for n in names if n.startswith("binaries/") and len(PurePosixPath(n).parts) >= 3}
    )
    cs = description.coSimulation
    me = description.modelExchange
    if require_binary and cs is None and me is None:  # nothing this toolkit could run
        checks.refuse(f"FMU file {path}: modelDescription.xml declares neither CoSimulation nor ModelExchange")
    cs_binary = cs is not None and _binary_entry(description, cs.modelIdentifier) in name_set
    me_binary = me is not None and _binary_entry(description, me.modelIdentifier) in name_set
    has_sources = any(n.startswith("sources/") and not n.endswith("/") for n in names)
    if require_binary and (cs is not None or me is not None) and not (cs_binary or me_binary):
        wanted = binary_platform_dir(description.fmiVersion)
        identifiers = sorted({i.modelIdentifier for i in (cs, me) if i is not None})
        there = ", ".join(platforms) if platforms else "none"
        hint = " It ships C sources, so it can be rebuilt for this platform." if has_sources else ""
        checks.refuse(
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
        warnings=tuple(checks.warnings),
    )
    return info, description


def inspect_fmu(fmu_path: str | Path, *, require_binary: bool = True, limits: ArchiveLimits | None = None) -> FmuInfo:
    """Check an FMU file and describe it, without extracting it.

    Parameters
    ----------
    fmu_path : str or Path
        The ``.fmu`` file.
    require_binary : bool, keyword-only
        Raise if the FMU cannot run here (default): it declares neither Co-Simulation
        nor Model Exchange, or no declared interface has a binary for this platform.
    limits : ArchiveLimits, optional, keyword-only
        Size, entry-count and ratio caps (default ``ArchiveLimits()``).

    Returns
    -------
    FmuInfo

    Raises
    ------
    cosim.errors.FmuError
        For each problem listed in the module docstring.
    """
    return describe_fmu(fmu_path, require_binary=require_binary, limits=limits)[0]


def describe_fmu(
    fmu_path: str | Path,
    *,
    require_binary: bool = True,
    validate: bool = True,
    limits: ArchiveLimits | None = None,
    listing: bool = False,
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
    limits : ArchiveLimits, optional, keyword-only
        Size, entry-count and ratio caps (default ``ArchiveLimits()``).
    listing : bool, keyword-only
        Only the model description is wanted (``cosim inspect``): what would matter
        only for extracting or running the FMU is a warning in
        :attr:`FmuInfo.warnings`, not an error (see "Listing is lenient" in the module
        docstring); the schema is not validated. Never use such an answer to run it.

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
    return _described(Path(fmu_path).expanduser().resolve(), require_binary, validate, limits, listing)


def _described(
    path: Path, require_binary: bool, validate: bool, limits: ArchiveLimits | None, listing: bool = False
) -> tuple[FmuInfo, ModelDescription]:
    """:func:`describe_fmu` of an already resolved ``path``."""
    key = _DESCRIPTIONS.key(path, require_binary, validate, limits, listing)
    known = _DESCRIPTIONS.get(key)
    if known is not None and key is not None:
        described, read_ns = known
        signature = key[1]
        # a file changed within one tick of the file system's coarse clock keeps its
        # times: one read soon after a change is trusted only as far as its SHA-256
        if read_ns - max(signature[3], signature[4]) > RACY_NS:
            return described
        verified_ns = time.time_ns()
        if sha256_of_file(path) == described[0].sha256:
            # verified now: once now is 2 s past the change, the times suffice
            _DESCRIPTIONS.store(key, (described, verified_ns))
            return described
    read_ns = time.time_ns()
    with open_fmu_archive(path) as archive:
        described = _describe(
            path, archive, require_binary=require_binary, validate=validate, limits=limits, listing=listing
        )
    _DESCRIPTIONS.store(key, (described, read_ns))
    return described


#: A file read less than this long (ns) after its last change is verified by its
#: SHA-256 at each later use, not by its stat signature alone ("racy git" entries).
RACY_NS = 2_000_000_000
#: ``(FmuInfo, ModelDescription)`` and the time (ns) they were read or last verified.
_DESCRIPTIONS = FileCache()


def choose_interface(info: FmuInfo, model_description: Any, interface: str) -> tuple[str, str]:
    """The interface a plant uses, ``("cs" | "me", model identifier)``, for ``interface``
    "auto" (Co-Simulation when it has a binary here, else Model Exchange), "cs" or "me".

    Raises
    ------
    cosim.errors.FmuError
        The FMU lacks that interface or its binary for this platform, or (Model
        Exchange) declares event indicators, whose state events are not located.
    """
    info_name = info.path.name
    md = model_description
    if interface == "auto":
        interface = "cs" if info.cs_binary else "me"
    if interface == "cs":
        if not info.has_cs:
            raise FmuError(
                f"FMU file {info_name} has no Co-Simulation interface "
                f"(it has {'Model Exchange' if info.has_me else 'none'}); use interface='me'"
            )
        if not info.cs_binary:
            raise FmuError(f"FMU file {info_name} has no Co-Simulation binary for this platform")
        return "cs", md.coSimulation.modelIdentifier
    if not info.has_me:
        raise FmuError(
            f"FMU file {info_name} has no Model Exchange interface "
            f"(it has {'Co-Simulation' if info.has_cs else 'none'}); use interface='cs'"
        )
    if not info.me_binary:
        raise FmuError(f"FMU file {info_name} has no Model Exchange binary for this platform")
    if info.number_of_event_indicators > 0:
        raise FmuError(
            f"FMU file {info_name} declares {info.number_of_event_indicators} event indicators (state "
            "events); the adapter's Model Exchange integrator does not locate state events, so it "
            "refuses rather than give wrong answers; use its Co-Simulation interface"
        )
    return "me", md.modelExchange.modelIdentifier


@dataclass(frozen=True)
class Finding:
    """One check of :func:`validate_fmu`.

    Attributes
    ----------
    check : str
        ``"archive"``, ``"model description"``, ``"interfaces"``, ``"platform"`` or ``"interface used"``.
    status : str
        ``"ok"``, ``"warning"`` (the FMU runs, but a part of it cannot) or ``"error"`` (a run refuses it).
    message : str
        What was found; an error's message is the loader's own.
    """

    check: str
    status: str
    message: str

    def to_dict(self) -> dict[str, str]:
        return {"check": self.check, "status": self.status, "message": self.message}


@dataclass(frozen=True)
class FmuValidation:
    """What :func:`validate_fmu` found: the findings in order, and the FMU's description when it has one."""

    path: Path
    findings: tuple[Finding, ...]
    info: FmuInfo | None

    @property
    def ok(self) -> bool:
        """No finding is an error: a run's loader takes the file."""
        return all(f.status != "error" for f in self.findings)

    def to_dict(self) -> dict[str, Any]:
        info = None
        if self.info is not None:
            info = {k: (str(v) if isinstance(v, Path) else v) for k, v in self.info.__dict__.items()}
            info["platforms"] = list(self.info.platforms)
        return {
            "fmu": str(self.path),
            "valid": self.ok,
            "findings": [f.to_dict() for f in self.findings],
            "info": info,
        }


def validate_fmu(fmu_path: str | Path, *, limits: ArchiveLimits | None = None) -> FmuValidation:
    """The checks a run's loader makes on an FMU file, each reported, without loading its binary.

    In order: the archive (a readable zip, safe entry names, the caps of
    :class:`ArchiveLimits`, every entry's CRC), ``modelDescription.xml`` (present,
    well-formed, FMI 2.0 or 3.x, valid against the FMI schema), the interfaces it
    declares, a binary for this platform for each, and the interface a run would use
    (:func:`choose_interface`: Co-Simulation when it has a binary here, else Model
    Exchange, refused with state events). A check that fails ends the list where the
    loader would stop; its message is the loader's own (:class:`cosim.errors.FmuError`).
    """
    path = Path(fmu_path).expanduser().resolve()
    findings: list[Finding] = []

    def done(info: FmuInfo | None = None) -> FmuValidation:
        return FmuValidation(path=path, findings=tuple(findings), info=info)

    try:
        archive = open_fmu_archive(path)
    except FmuError as exc:
        findings.append(Finding("archive", "error", str(exc)))
        return done()
    checks = _Checks(listing=False)  # the loader's checks: what a run refuses, refused
    with archive:
        try:
            names = _check_entries(path, archive, limits or ArchiveLimits(), checks)
        except FmuError as exc:
            findings.append(Finding("archive", "error", str(exc)))
            return done()
        unpacked = sum(m.file_size for m in archive.infolist())
        findings.append(Finding("archive", "ok", f"a zip of {len(names)} entries, {_size(unpacked)} unpacked"))
        try:
            description = _read_description(path, archive, names, checks, validate=True)
        except FmuError as exc:
            findings.append(Finding("model description", "error", str(exc)))
            return done()
    findings.extend(Finding("archive", "warning", message) for message in checks.warnings)
    findings.append(
        Finding(
            "model description",
            "ok",
            f"FMI {description.fmiVersion}, model {description.modelName!r}"
            + (f", generated by {description.generationTool}" if description.generationTool else "")
            + f", {len(description.modelVariables)} variables, valid against the FMI schema",
        )
    )
    info = describe_fmu(path, require_binary=False, limits=limits)[0]
    declared = [name for name, has in (("Co-Simulation", info.has_cs), ("Model Exchange", info.has_me)) if has]
    if not declared:
        findings.append(
            Finding("interfaces", "error", f"FMU file {path}: declares neither CoSimulation nor ModelExchange")
        )
        return done(info)
    findings.append(Finding("interfaces", "ok", " and ".join(declared)))
    folder = binary_platform_dir(info.fmi_version)
    for label, has, binary, interface in (
        ("Co-Simulation", info.has_cs, info.cs_binary, description.coSimulation),
        ("Model Exchange", info.has_me, info.me_binary, description.modelExchange),
    ):
        if not has:
            continue
        entry = f"binaries/{folder}/{interface.modelIdentifier}{_SHARED_LIBRARY_EXTENSION}"
        if binary:
            findings.append(Finding("platform", "ok", f"{label}: {entry}"))
        else:
            there = ", ".join(info.platforms) or "none"
            findings.append(Finding("platform", "warning", f"{label}: no {entry} (platforms in the archive: {there})"))
    try:
        describe_fmu(path, require_binary=True, limits=limits)
        kind, _ = choose_interface(info, description, "auto")
    except FmuError as exc:
        findings.append(Finding("interface used", "error", str(exc)))
        return done(info)
    used = "Co-Simulation" if kind == "cs" else "Model Exchange (integrated by cosim)"
    findings.append(Finding("interface used", "ok", f"a run uses {used}"))
    return done(info)
