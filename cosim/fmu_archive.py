"""FMU archives as untrusted input: bounded before anything is extracted or parsed, extracted
under one folder the workbench owns.

An FMU is a zip file from anywhere (a colleague, a vendor, a download). Before its
modelDescription is parsed or a byte is extracted, :func:`archive_problems` reads the zip's
central directory only and checks

- the total uncompressed size, the number of entries and the compression ratio of every large
  entry (a zip bomb: 2 MB that expand to 2 GiB);
- that no entry lands outside the extraction folder (absolute paths, drive letters, ``..``);
- the size of ``modelDescription.xml`` and the number of variables it declares (counted on the
  raw text, before an XML parser builds 200,000 Python objects).

The limits are :class:`ArchiveLimits`; the defaults hold every FMU we know of by a wide margin
and can be raised per process with the environment variables ``COSIM_FMU_MAX_UNCOMPRESSED``
(bytes), ``COSIM_FMU_MAX_RATIO``, ``COSIM_FMU_MAX_ENTRIES``,
``COSIM_FMU_MAX_MODEL_DESCRIPTION`` (bytes) and ``COSIM_FMU_MAX_VARIABLES``.

Extraction goes under one root, ``COSIM_EXTRACT_DIR`` or ``<temp>/cosim-<uid>/fmus``:

- :func:`shared_extraction` (what a slave uses): ``<root>/sha256-<digest>/``, one folder per
  FMU file content, shared by every run and process. A run then neither unzips at set-up nor
  removes a folder at its finish (1-15 ms of a 0.3 s liftoff). The folder is extracted into a
  private staging folder and renamed into place in one step, so nobody ever sees it half
  written; of two processes extracting the same FMU at once, one rename wins and the other
  process uses the winner's folder. A rebuilt FMU has another digest, hence another folder.
  Before use, every file of the folder's manifest is checked to be there with its size (a
  temp cleaner may have removed files); a folder that fails is not used.
- :func:`extract_fmu`: ``<root>/<pid>-<random>/``, a private copy removed when its slave
  terminates (a second live instance of the same FMU in one process gets one, so that two
  instances never share one loaded library and its globals).

A run that was killed or crashed leaves its private folder behind, and
:func:`remove_stale_extractions` (called when a ``cosim`` command starts) removes every
private folder whose process no longer runs, and every shared folder unused for
``SHARED_KEEP_DAYS`` days.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import tempfile
import threading
import time
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path

from cosim.cache_file import keep_file
from cosim.errors import ConfigurationError
# Imported here, not by the first load of a kept description (which names its _rebuild): the
# row processes import this module before their runs (cosim.batch.warm_row.WARM_MODULES).
from cosim import kept_description  # noqa: F401

MODEL_DESCRIPTION = "modelDescription.xml"

#: Entries smaller than this (bytes uncompressed) are not held to the ratio limit: a few kB of
#: zeros compress a thousandfold and harm nobody.
RATIO_FLOOR = 1 << 20


@dataclass(frozen=True)
class ArchiveLimits:
    """Bounds on an FMU archive, checked before extraction.

    Parameters
    ----------
    max_uncompressed : int
        Total uncompressed size of all entries (bytes). Default 1 GiB.
    max_ratio : float
        Uncompressed / compressed size of one entry larger than ``RATIO_FLOOR``. Binaries and
        XML compress 3-20 fold; a zip bomb 1000 fold. Default 200.
    max_entries : int
        Number of entries. Default 10,000.
    max_model_description : int
        Uncompressed size of modelDescription.xml (bytes). Default 64 MiB.
    max_variables : int
        Variables declared in modelDescription.xml. Default 100,000.
    """

    max_uncompressed: int = 1 << 30
    max_ratio: float = 200.0
    max_entries: int = 10_000
    max_model_description: int = 64 << 20
    max_variables: int = 100_000

    @classmethod
    def from_environment(cls, environ=None) -> "ArchiveLimits":
        """The defaults, each replaced by ``COSIM_FMU_<NAME WITHOUT 'max_'>`` if set."""
        environ = os.environ if environ is None else environ
        values = {}
        for f in fields(cls):
            key = "COSIM_FMU_" + f.name.upper()
            if key in environ:
                try:
                    value = float(environ[key])
                except ValueError:
                    raise ConfigurationError(f"environment variable {key}={environ[key]!r}: "
                                             "expected a number") from None
                if not value > 0:
                    raise ConfigurationError(f"environment variable {key}={environ[key]!r}: "
                                             "expected a positive number")
                values[f.name] = value if f.type in ("float", float) else int(value)
        return cls(**values)


def _size(n: float) -> str:
    for unit, factor in (("GiB", 1 << 30), ("MiB", 1 << 20), ("kiB", 1 << 10)):
        if n >= factor:
            return f"{n / factor:.1f} {unit}"
    return f"{int(n)} B"


#: Tags of one variable each: FMI 2.0 ScalarVariable, FMI 3.0 typed variables.
_VARIABLE_TAG = re.compile(rb"<(?:ScalarVariable|Float32|Float64|Int8|UInt8|Int16|UInt16|Int32|"
                           rb"UInt32|Int64|UInt64|Boolean|String|Binary|Enumeration|Clock)[\s/>]")


def count_variables(xml: bytes) -> int:
    """Variables declared in a modelDescription's ``ModelVariables`` (raw text count: no parser
    runs, so a huge file costs one pass over its bytes)."""
    start = xml.find(b"<ModelVariables")
    if start < 0:
        return 0
    end = xml.find(b"</ModelVariables>", start)
    return len(_VARIABLE_TAG.findall(xml, start, end if end >= 0 else len(xml)))


def archive_problems(path: str | Path, limits: ArchiveLimits | None = None) -> list[str]:
    """Every reason not to open the FMU at ``path`` (empty list: within the limits).

    Each problem names the archive, the limit and, where it can, the entry and how to raise the
    limit. Only the zip's directory and the modelDescription (if within its size limit) are read.
    """
    path = Path(path)
    limits = limits or ArchiveLimits.from_environment()
    name = path.name
    try:
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
            problems = _directory_problems(name, infos, limits)
            if problems:
                return problems
            md = [i for i in infos if i.filename == MODEL_DESCRIPTION]
            if not md:
                return [f"FMU {name!r}: no {MODEL_DESCRIPTION} at the top of the archive"]
            if md[0].file_size > limits.max_model_description:
                return [f"FMU {name!r}: {MODEL_DESCRIPTION} is {_size(md[0].file_size)}, more "
                        f"than the limit of {_size(limits.max_model_description)} "
                        "(COSIM_FMU_MAX_MODEL_DESCRIPTION)"]
            xml = archive.read(md[0])
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, OSError,
            EOFError, ValueError) as exc:
        return [f"FMU {name!r} is not a readable FMU archive (zip): {exc}"]
    except RuntimeError as exc:  # encrypted entries
        return [f"FMU {name!r}: cannot read the archive: {exc}"]
    n = count_variables(xml)
    if n > limits.max_variables:
        return [f"FMU {name!r}: {MODEL_DESCRIPTION} declares {n} variables, more than the limit "
                f"of {limits.max_variables} (COSIM_FMU_MAX_VARIABLES)"]
    return []


def _directory_problems(name: str, infos, limits: ArchiveLimits) -> list[str]:
    problems = []
    if len(infos) > limits.max_entries:
        problems.append(f"FMU {name!r}: {len(infos)} entries, more than the limit of "
                        f"{limits.max_entries} (COSIM_FMU_MAX_ENTRIES)")
    total = sum(i.file_size for i in infos)
    if total > limits.max_uncompressed:
        problems.append(f"FMU {name!r}: expands to {_size(total)}, more than the limit of "
                        f"{_size(limits.max_uncompressed)} (COSIM_FMU_MAX_UNCOMPRESSED); "
                        "refusing to extract")
    for info in infos:
        entry = info.filename
        parts = entry.replace("\\", "/").split("/")
        if entry.startswith(("/", "\\")) or ":" in entry or ".." in parts:
            problems.append(f"FMU {name!r}: archive member {entry!r} points outside the FMU "
                            "folder (path traversal); refusing to extract")
        elif info.file_size > RATIO_FLOOR and \
                info.file_size > limits.max_ratio * max(info.compress_size, 1):
            problems.append(f"FMU {name!r}: entry {entry!r} expands {info.file_size / max(info.compress_size, 1):.0f} "
                            f"fold ({_size(info.compress_size)} to {_size(info.file_size)}), more "
                            f"than the limit of {limits.max_ratio:g} (COSIM_FMU_MAX_RATIO); a "
                            "zip bomb? refusing to extract")
    return problems


_CHECKED: set[tuple] = set()


def check_archive(path: str | Path, limits: ArchiveLimits | None = None) -> None:
    """Raise ``ConfigurationError`` listing every problem of :func:`archive_problems`.

    An archive found within the limits is not read again in this process while the file
    version (path, inode, size, modification time) and the limits stay the same (a run
    checks its FMU three times: choosing the interface, reading the slave, extracting), nor
    in another process: an empty marker ``sha256-<digest>.checked-<limits>`` beside the
    shared extractions says that this content passed these limits.
    """
    limits = limits or ArchiveLimits.from_environment()
    try:
        key = (_file_key(Path(path)), limits)
    except OSError:
        key = None
    if key in _CHECKED:
        return
    marker = None
    if key is not None:
        tag = hashlib.sha256(repr(limits).encode()).hexdigest()[:16]
        digest = file_digest(path)
        marker = extraction_root() / f"{_SHARED_PREFIX}{digest}.checked-{tag}"
        if marker.is_file():
            _CHECKED.add(key)
            _keep_digest(key[0], digest)
            return
    problems = archive_problems(path, limits)
    if problems:
        raise ConfigurationError("; ".join(problems))
    if key is not None:
        _CHECKED.add(key)
        try:
            marker.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
            marker.touch()
        except OSError:
            pass   # checked again by the next process
        _keep_digest(key[0], digest)


# --- extraction -------------------------------------------------------------------------------

def extraction_root() -> Path:
    """The folder all FMUs are extracted under (``COSIM_EXTRACT_DIR`` or
    ``<temp>/cosim-<uid>/fmus``)."""
    own = os.environ.get("COSIM_EXTRACT_DIR")
    if own:
        return Path(own)
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return Path(tempfile.gettempdir()) / f"cosim-{uid}" / "fmus"


def extract_fmu(path: str | Path, limits: ArchiveLimits | None = None,
                checked: bool = False) -> str:
    """Check the archive (unless ``checked``), then extract it into a fresh folder under
    :func:`extraction_root` named after this process; returns the folder (the caller removes
    it when done)."""
    if not checked:
        check_archive(path, limits)
    root = extraction_root()
    root.mkdir(parents=True, exist_ok=True, mode=0o700)
    folder = tempfile.mkdtemp(prefix=f"{os.getpid()}-", dir=root)
    try:
        with zipfile.ZipFile(path) as archive:
            archive.extractall(folder)
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return folder


#: A shared extraction not used for this many days is removed by remove_stale_extractions.
SHARED_KEEP_DAYS = 14
_SHARED_PREFIX = "sha256-"
_MANIFEST = ".cosim-manifest.json"
_DIGESTS: dict[tuple, str] = {}
#: Shared folders held by a live slave of this process (folder -> count).
_IN_USE: dict[str, int] = {}
_USE_LOCK = threading.Lock()


def _file_key(path: Path) -> tuple:
    """The version of the file at ``path``: device, inode, size, and the modification and
    change times (ns). A write to the file changes its change time, which the kernel sets and
    no ``utime`` sets back, so a rebuilt FMU, in place or not, has another key; two spellings
    of one file (a link, a relative path) share theirs."""
    st = os.stat(path)
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


def file_digest(path: str | Path) -> str:
    """sha256 (hex) of the file at ``path``, computed once per file version (:func:`_file_key`)
    in a process, and kept between processes beside the shared extractions once the archive
    passed :func:`check_archive` (``sha256-of-<key>``, a 64-character file: reading it costs
    about a tenth of hashing a 40 kB plant FMU)."""
    p = Path(path)
    key = _file_key(p)
    digest = _DIGESTS.get(key)
    if digest is None:
        digest = _kept_digest(key)
        if digest is None:
            h = hashlib.sha256()
            with open(p, "rb") as f:
                for chunk in iter(lambda: f.read(1 << 20), b""):
                    h.update(chunk)
            digest = h.hexdigest()
        _DIGESTS[key] = digest
    return digest


def kept_beside(path, kind: str) -> Path:
    """Where something worked out of the FMU file ``path`` is kept for later processes:
    beside the shared extractions, named by the file's sha256 and ``kind`` (and removed with
    them by :func:`remove_stale_extractions` when unused)."""
    return extraction_root() / f"{_SHARED_PREFIX}{file_digest(path)}.{kind}"


def _digest_file(key: tuple) -> Path:
    return extraction_root() / f"{_SHARED_PREFIX}of-{'-'.join(str(k) for k in key)}"


_HEX = frozenset("0123456789abcdef")


def _kept_digest(key: tuple) -> str | None:
    try:
        digest = _digest_file(key).read_text()
    except (OSError, ValueError):
        return None
    return digest if len(digest) == 64 and _HEX.issuperset(digest) else None


def _keep_digest(key: tuple, digest: str) -> None:
    """Keep the digest of a file version that passed the archive check for the next process
    (written whole or not at all; only under the extraction root, which this user owns)."""
    kept = _digest_file(key)
    if not kept.is_file():
        keep_file(kept, digest)   # or not kept: the next process hashes the file again


def _complete(folder: Path) -> bool:
    """Every file of ``folder``'s manifest is there with its size."""
    try:
        manifest = json.loads((folder / _MANIFEST).read_text())
        return all(os.stat(folder / name).st_size == size for name, size in manifest.items())
    except (OSError, ValueError, TypeError, AttributeError):
        return False


def shared_extraction(path: str | Path,
                      limits: ArchiveLimits | None = None) -> tuple[str, bool]:
    """The extraction folder of the FMU at ``path`` shared by every run of the same file
    content (``<root>/sha256-<digest>``, see the module docstring), extracted now if no
    complete one exists. The archive is checked first, hit or miss. A shared folder is
    released with :func:`release_extraction` (never removed: the next run uses it).

    Falls back to a private folder (:func:`extract_fmu`, the caller removes it; the second
    item of the pair says so) when this process already holds the shared one for a live
    instance, or the shared one is incomplete.

    Returns
    -------
    (str, bool)
        The folder and whether it is shared.
    """
    check_archive(path, limits)
    root = extraction_root()
    folder = root / f"{_SHARED_PREFIX}{file_digest(path)}"
    key = str(folder)
    with _USE_LOCK:   # slaves built on several threads (a threaded Dask worker)
        held = _IN_USE.get(key, 0)
        _IN_USE[key] = held + 1
    try:
        usable = not held and _shared_folder(path, limits, root, folder)
    except BaseException:
        release_extraction(key)
        raise
    if not usable:
        release_extraction(key)
        return extract_fmu(path, limits, checked=True), False
    try:
        os.utime(folder)   # last use, for remove_stale_extractions
    except OSError:
        pass
    return key, True


def _shared_folder(path, limits, root: Path, folder: Path) -> bool:
    """Extract ``path`` into the shared ``folder`` unless it exists (staged privately, then
    renamed into place); whether the folder is complete."""
    if not folder.is_dir():
        root.mkdir(parents=True, exist_ok=True, mode=0o700)
        staging = Path(extract_fmu(path, limits, checked=True))
        try:
            with zipfile.ZipFile(path) as archive:
                manifest = {i.filename: i.file_size for i in archive.infolist()
                            if not i.is_dir()}
            (staging / _MANIFEST).write_text(json.dumps(manifest))
            os.rename(staging, folder)   # atomic; fails if another process won the race
        except OSError:
            shutil.rmtree(staging, ignore_errors=True)
    return _complete(folder)


def release_extraction(folder: str) -> None:
    """A slave of this process no longer uses the shared extraction ``folder``."""
    with _USE_LOCK:
        count = _IN_USE.get(folder, 0) - 1
        if count > 0:
            _IN_USE[folder] = count
        else:
            _IN_USE.pop(folder, None)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_extractions() -> list[Path]:
    """Remove the extraction folders of processes that are gone (killed or crashed runs);
    the removed folders."""
    root = extraction_root()
    removed = []
    try:
        entries = list(root.iterdir())
    except OSError:
        return removed
    unused = time.time() - SHARED_KEEP_DAYS * 86400.0
    for entry in entries:
        if entry.name.startswith(_SHARED_PREFIX):
            try:
                if entry.stat().st_mtime >= unused:
                    continue
                # Renamed aside first (a private name of this process) so that no run picks up
                # a half-removed shared folder.
                aside = root / f"{os.getpid()}-old-{entry.name}"
                os.rename(entry, aside)
                if aside.is_dir():
                    shutil.rmtree(aside, ignore_errors=True)
                else:
                    aside.unlink()   # a kept modelDescription or a check's marker
            except OSError:
                continue
            removed.append(entry)
            continue
        pid, sep, _ = entry.name.partition("-")
        if not sep or not pid.isdigit() or int(pid) == os.getpid() or _alive(int(pid)):
            continue
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    return removed


# --- the parsed modelDescription, once per file version ---------------------------------------

_DESCRIPTIONS: dict[tuple, tuple] = {}


def read_model_description(path, validate: bool = True):
    """fmpy's ``read_model_description(path, validate=validate)``, parsed once per file
    version in a process.

    A batch row reads the same FMU's description four times (its provenance record in run.json,
    the choice of interface, the slave's variables, the report's start values), and fmpy
    parses and validates the XML each time (about 18 ms for amb3dof). The cache key is the
    file's resolved path, inode, size and modification time, so a rebuilt or replaced FMU is
    read again. The returned object is shared: callers read it and never modify it.

    A description read without validation is not handed to a caller that asks for it
    validated; a validated one serves both.

    Between processes, a validated description is kept beside the shared extractions as a
    pickle named after the file's sha256 and fmpy's version (``sha256-<digest>.description-
    <fmpy version>.slots.pickle``): a ``cosim run`` child or a batch row loads it in about 0.5 ms
    instead of parsing and validating the XML (about 4 ms). It is written whole or not at all
    (renamed into place) and only under the extraction root, which this user owns. fmpy's
    classes are attrs classes with slots, whose own unpickling sets each of a variable's 39
    slots in a Python loop; they are pickled as the class and the slots' values instead
    (:mod:`cosim.kept_description`, about 40 % less to load, the same objects).
    """
    p = Path(path)
    key = _file_key(p)
    hit = _DESCRIPTIONS.get(key)
    if hit is not None and (hit[1] or not validate):
        return hit[0]
    import pickle

    import fmpy
    from fmpy import read_model_description as read

    from cosim.kept_description import pickled

    kept = kept_beside(p, f"description-{fmpy.__version__}.slots.pickle")
    try:
        md, validated = pickle.loads(kept.read_bytes()), True
    except Exception:  # noqa: BLE001 - missing, unreadable or from elsewhere: read the FMU
        md, validated = read(str(path), validate=validate), validate
        if validated:
            # Or not kept (no room, an object pickle refuses): the next process parses again.
            with contextlib.suppress(pickle.PicklingError):
                keep_file(kept, pickled(md), folder_mode=0o700)
    _DESCRIPTIONS[key] = (md, validated)
    return md

