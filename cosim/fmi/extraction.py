"""An FMU unpacked into a temporary folder: private, or shared by the whole process.

:func:`extract_fmu` checks the file (:func:`cosim.fmi.archive.describe_fmu`, kept per
process) and unpacks it into a private temporary folder that
:meth:`ExtractedFmu.cleanup` (or leaving the ``with`` block) removes.

``extract_fmu(..., shared=True)`` hands out one extraction folder per file and
process instead of a new one per call (:func:`forget_shared_extraction` retires it,
e.g. after the FMU reported a fatal error). Instances made from it one after another
are what the FMI standard expects of an FMU (its library is loaded from one path, as
in any importer that keeps an FMU unpacked); an FMU that declares
``canBeInstantiatedOnlyOncePerProcess`` gets a private folder even when sharing is
asked for, so that each instance has its own copy of the library. A shared folder is
removed at interpreter exit (a runner child's folders go with its private TMPDIR).
"""

from __future__ import annotations

import shutil
import tempfile
import weakref
import zipfile
import zlib
from pathlib import Path
from typing import Any

from fmpy.model_description import ModelDescription

from cosim.errors import FmuError
from cosim.fmi.archive import FmuInfo, describe_fmu, sha256_of_file
from cosim.fmi.file_cache import FileCache
from cosim.fmi.zip_checks import ArchiveLimits, open_fmu_archive

__all__ = ["ExtractedFmu", "extract_fmu", "forget_shared_extraction"]

#: The shared extraction folders (:class:`_Extraction`), by file and options.
_SHARED = FileCache()


class _Extraction:
    """An extraction folder, removed when the last :class:`ExtractedFmu` using it (and
    the shared cache, for a shared one) lets go of it, or at interpreter exit."""

    def __init__(self, directory: Path, sha256: str = "") -> None:
        self.directory = directory
        self.sha256 = sha256  # of the file unpacked into it
        self._finalizer = weakref.finalize(self, shutil.rmtree, str(directory), ignore_errors=True)

    def remove(self) -> None:
        self._finalizer()


class ExtractedFmu:
    """A checked FMU unpacked into a temporary folder.

    Use as a context manager or call :meth:`cleanup`; cleanup is idempotent.

    Attributes
    ----------
    info : FmuInfo
    model_description : fmpy.model_description.ModelDescription
    directory : Path
        The extraction folder: private (deleted by :meth:`cleanup`) or, from
        ``extract_fmu(..., shared=True)``, the process's folder of this file (kept for
        the next caller; :attr:`shared` is True).
    """

    def __init__(
        self,
        info: FmuInfo,
        model_description: ModelDescription,
        directory: Path,
        *,
        _folder: _Extraction | None = None,
    ):
        self.info = info
        self.model_description = model_description
        self.directory = directory
        self.shared = _folder is not None
        # A private folder is removed also when this object is garbage-collected or the interpreter exits.
        self._folder: _Extraction | None = _folder if _folder is not None else _Extraction(directory)

    def cleanup(self) -> None:
        """Delete a private extraction folder (let go of a shared one); safe to call more than once."""
        folder, self._folder = self._folder, None
        if folder is not None and not self.shared:
            folder.remove()

    def __enter__(self) -> ExtractedFmu:
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.cleanup()


def _only_once_per_process(description: ModelDescription) -> bool:
    return any(
        getattr(interface, "canBeInstantiatedOnlyOncePerProcess", False)
        for interface in (description.coSimulation, description.modelExchange)
        if interface is not None
    )


def forget_shared_extraction(fmu_path: str | Path) -> None:
    """Retire the shared extraction folder(s) of ``fmu_path``: the next
    ``extract_fmu(..., shared=True)`` unpacks the file afresh (the folder itself goes
    once no :class:`ExtractedFmu` uses it). For an FMU left in a state no new
    instance should inherit: a fatal error, an instance that could not be freed."""
    _SHARED.forget_path(str(Path(fmu_path).expanduser().resolve()))


def extract_fmu(
    fmu_path: str | Path,
    *,
    require_binary: bool = True,
    limits: ArchiveLimits | None = None,
    shared: bool = False,
) -> ExtractedFmu:
    """Check an FMU file (see :func:`inspect_fmu`) and extract it into a temporary folder.

    Parameters
    ----------
    fmu_path : str or Path
        The ``.fmu`` file.
    require_binary : bool, keyword-only
        Raise if no declared interface has a binary for this platform (default).
    limits : ArchiveLimits, optional, keyword-only
        Size, entry-count and ratio caps (default ``ArchiveLimits()``).
    shared : bool, keyword-only
        Use the process's extraction folder of this file, unpacking it only the first
        time (see "Checked once per process" in the module docstring). Default False:
        a private folder, removed by :meth:`ExtractedFmu.cleanup`.

    Returns
    -------
    ExtractedFmu
        Remove (or let go of) the folder with :meth:`ExtractedFmu.cleanup` or a ``with`` block.

    Raises
    ------
    cosim.errors.FmuError
        For each problem listed in the module docstring, and if extraction fails.
    """
    path = Path(fmu_path).expanduser().resolve()
    info, description = describe_fmu(path, require_binary=require_binary, limits=limits)
    if shared and not _only_once_per_process(description):
        key = _SHARED.key(path, require_binary, limits)
        with _SHARED.lock:
            folder = _SHARED.get(key)
            if folder is None or folder.sha256 != info.sha256 or not folder.directory.is_dir():
                folder = _Extraction(_unpack(path, info), info.sha256)
                _SHARED.store(key, folder)
        return ExtractedFmu(info, description, folder.directory, _folder=folder)
    return ExtractedFmu(info, description, _unpack(path, info))


def _unpack(path: Path, info: FmuInfo) -> Path:
    """Unpack the FMU at ``path``, checked as ``info``, into a new temporary folder."""
    with open_fmu_archive(path) as archive:
        if info.sha256 != sha256_of_file(path):
            raise FmuError(f"FMU file {path} changed while it was being read; nothing was extracted: try again")
        directory = Path(tempfile.mkdtemp(prefix=f"cosim-fmu-{info.model_name}-"))
        try:
            root = directory.resolve()
            extracted: set[str] = set()
            for member in archive.infolist():
                if member.filename in extracted:  # a repeat, checked identical to the first copy
                    continue
                extracted.add(member.filename)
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
    return directory
