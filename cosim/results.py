"""Run folders: writing and reading the results format (docs/design.md section 9).

A run folder holds

- ``timeseries.parquet``: column ``time`` (s) and one column per recorded ``slave.variable``
  (SI); the units as JSON ``{column: unit}`` in the parquet schema metadata under ``cosim.units``;
- ``metrics.json``: flat ``{metric name: float or null}`` (SI);
- ``run.json``: run id, status (``ok``, ``failed``, ``timeout``), error, duration, scenario path,
  overrides, the resolved scenario, FMU hashes and GUIDs, versions, start time, seed, events.

Every file is written to a temporary file in the same folder and moved into place with
``os.replace``; an old ``run.json`` is removed before anything else is written and the new one is
written last, so a folder whose ``run.json`` says ``ok`` is complete.

A batch folder (``cosim batch``) holds one run folder per row (named by run_id), ``summary.csv``
(see ``cosim.summary_columns``), ``batch.json`` (CSV path,
start and end, versions, rows) and the report's ``index.html``. Metric names, units and
definitions come from :mod:`cosim.metrics`.
"""
from __future__ import annotations

import datetime
import hashlib
import json
import math
import os
import platform
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import orjson

from cosim.errors import ConfigurationError
from cosim.names import split_target

if TYPE_CHECKING:  # annotations only: the batch parent and `cosim run` read runs without pandas
    import pandas as pd

UNITS_KEY = b"cosim.units"
TIMESERIES = "timeseries.parquet"
METRICS_FILE = "metrics.json"
RUN_FILE = "run.json"


@dataclass
class RunRecord:
    """A run in memory, as written to / read from a run folder.

    ``df`` is ``None`` if no time series exists (a run that failed before its first step).
    """

    run: dict
    metrics: dict = field(default_factory=dict)
    df: pd.DataFrame | None = None

    @property
    def scenario(self):
        """The run's resolved scenario, typed (:class:`cosim.resolved.ResolvedScenario`),
        checked as it is read back from run.json."""
        from cosim.resolved import ResolvedScenario
        return ResolvedScenario.of(self.run["scenario"], "run.json scenario")


#: Marks the temporary files of atomic writes, so that a resumed batch can sweep up the ones a
#: killed process left behind.
TEMP_MARK = ".tmp-"
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def atomic_write(path: Path, write, durable: bool = True) -> None:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, flush it to disk and move it
    onto ``path`` with ``os.replace``: a reader, or a rerun after SIGKILL, sees the old file or
    the new one, never half of one. The file gets the usual permissions (mkstemp makes 0600).

    ``durable=False`` skips the flush (``fsync``: 0.3-4 ms on the project machine, the larger
    part of writing a small file): only for a file whose reader checks that it is whole and
    writes it again otherwise, as the report does with a run page, or that is written whole and
    durably later, as a batch's summary and index are at its end (a power cut can leave a
    renamed file short or empty; SIGKILL cannot)."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TEMP_MARK}", dir=path.parent)
    except FileNotFoundError:  # the folder is made only when missing: no mkdir per file
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TEMP_MARK}", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
        os.close(fd)
        write(Path(tmp))
        if durable:
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_bytes_atomic(path: Path, data: bytes, durable: bool = True) -> None:
    """``atomic_write`` of ``data``."""
    atomic_write(path, lambda tmp: tmp.write_bytes(data), durable)


def _jsonable(value):
    """Plain JSON data: NaN and infinities become ``None`` (JSON has no NaN), numpy scalars
    become Python numbers."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        return _jsonable(value.item())
    return value


def dumps(data) -> bytes:
    """The JSON of every run-folder and batch file (run.json, metrics.json, batch.json):
    indented, UTF-8, NaN and infinities written as null.

    Encoded by orjson: the standard library's encoder is pure Python as soon as it indents
    (2-4 ms for a liftoff's run.json in a batch row, 0.04 ms here). Numbers are the same
    doubles; only their spelling may differ (``1e-05`` is written ``0.00001``). orjson gets
    the plain data of :func:`_jsonable` (a float32 as the double it is, not as its shortest
    float32 text); what it cannot write (an integer beyond 64 bits) goes to the standard
    encoder."""
    plain = _jsonable(data)
    try:
        return orjson.dumps(plain, option=orjson.OPT_INDENT_2) + b"\n"
    except orjson.JSONEncodeError:
        return (json.dumps(plain, indent=2, ensure_ascii=False, allow_nan=False)
                + "\n").encode("utf-8")


def write_json(path: Path | str, data) -> None:
    """Write ``data`` as :func:`dumps` JSON, atomically."""
    write_bytes_atomic(Path(path), dumps(data))


def now() -> str:
    """The current UTC time as ISO 8601 to the second: the one clock of run.json ``started``,
    batch.json ``started``/``finished`` and the report's generation time."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def canonical_json(obj) -> str:
    """Key-sorted, compact JSON: equal data gives equal text (floats as shortest repr)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)


def read_json(path: Path | str):
    """The JSON content of a run-folder file; ``OSError`` or ``ValueError`` if unreadable."""
    return json.loads(Path(path).read_text(encoding="utf-8"))


def read_json_object(path: Path, text: bytes | None = None) -> tuple[dict | None, str | None]:
    """``(data, None)`` or ``(None, problem)`` for a JSON object file: how the report reads
    folders it did not write (a missing or broken file is a problem to show, not an error).
    ``text``: the file's bytes as its writer holds them, parsed instead of reading the file
    (a batch row drawing its page from what it has just installed)."""
    try:
        data = read_json(path) if text is None else json.loads(text.decode("utf-8"))
    except FileNotFoundError:
        return None, f"{path.name} missing"
    except (OSError, ValueError) as exc:
        return None, f"{path.name} unreadable: {exc}"
    if not isinstance(data, dict):
        return None, f"{path.name}: expected a JSON object, got {type(data).__name__}"
    return data, None


def timeseries_table(df: pd.DataFrame):
    """The arrow table :func:`write_timeseries` writes for ``df``: its columns without the
    index, the units as JSON under ``cosim.units`` and nothing else in the schema metadata
    (pandas' own metadata would carry ``df.attrs`` a second time). Converted on this thread:
    arrow's thread pool costs more to start in a row process than a recording takes to convert.
    """
    import pandas as pd
    import pyarrow as pa

    table = pa.Table.from_pandas(pd.DataFrame(df), preserve_index=False, nthreads=1)
    meta = dict(table.schema.metadata or {})
    meta.pop(b"pandas", None)
    meta[UNITS_KEY] = json.dumps(dict(df.attrs.get("units", {}))).encode()
    return table.replace_schema_metadata(meta)


def write_timeseries(path: Path | str, df: pd.DataFrame) -> None:
    """Write ``df`` (``time`` + SI columns, units in ``df.attrs["units"]``) as parquet with the
    units in the schema metadata under ``cosim.units``, atomically.

    Dictionary encoding only for the columns that are not floating point (text, integers,
    flags): recorded signals hardly ever repeat a value, so a dictionary page costs time to
    build and is thrown away (a fig2 recording: 0.8 -> 0.6 ms, and 15 % smaller). Snappy
    compression and the column statistics stay: any parquet reader reads the file, exactly.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = timeseries_table(df)
    keyed = [f.name for f in table.schema if not pa.types.is_floating(f.type)]
    atomic_write(Path(path), lambda tmp: pq.write_table(table, tmp, use_dictionary=keyed))


def frame_of_table(table) -> pd.DataFrame:
    """The DataFrame of a time-series arrow table, with the ``cosim.units`` metadata as
    ``df.attrs["units"]`` (empty if unreadable: the report reads folders it did not write)."""
    raw = (table.schema.metadata or {}).get(UNITS_KEY)
    try:
        units = json.loads(raw.decode("utf-8")) if raw else {}
    except ValueError:
        units = {}
    df = table.to_pandas(use_threads=False)
    df.attrs["units"] = {str(k): str(v) for k, v in units.items()} if isinstance(units, dict) else {}
    return df


def read_timeseries(path: Path | str, columns: list[str] | None = None) -> pd.DataFrame:
    """Read a ``timeseries.parquet`` (all columns, or ``columns``); the units of the
    ``cosim.units`` metadata into ``df.attrs["units"]`` (:func:`frame_of_table`).

    One file, read on this thread: ``pq.read_table`` goes through pyarrow's dataset layer and
    its thread pool, which cost a fresh row process about 3 ms to draw its page."""
    import pyarrow.parquet as pq

    with pq.ParquetFile(path) as f:
        missing = [c for c in columns or () if c not in f.schema_arrow.names]
        if missing:  # ParquetFile.read would leave them out without a word
            raise ValueError(f"{path}: no column {', '.join(map(repr, missing))} in the time "
                             f"series (it has {', '.join(f.schema_arrow.names)})")
        return frame_of_table(f.read(columns=columns, use_threads=False))


def write_run(out_dir: Path | str, record: RunRecord, csv: bool = False,
              run_json: bool = True) -> Path:
    """Write a run folder (see module docstring); ``csv=True`` also writes timeseries.csv;
    ``run_json=False`` leaves run.json to the caller, who writes it last (a batch row writes
    its own, with the batch's fields, into the row folder: :func:`cosim.batch.worker.install_row`).

    Returns the folder.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / RUN_FILE).unlink(missing_ok=True)
    if record.df is not None:
        write_timeseries(out / TIMESERIES, record.df)
        if csv:
            atomic_write(out / "timeseries.csv",
                          lambda tmp: record.df.to_csv(tmp, index=False, float_format="%.17g"))
    else:
        (out / TIMESERIES).unlink(missing_ok=True)
    write_json(out / METRICS_FILE, record.metrics)
    if run_json:
        write_json(out / RUN_FILE, record.run)
    return out


def read_run(run_dir: Path | str) -> RunRecord:
    """Read a run folder written by :func:`write_run`."""
    d = Path(run_dir)
    run = read_json(d / RUN_FILE)
    metrics = read_json(d / METRICS_FILE) if (d / METRICS_FILE).exists() else {}
    df = read_timeseries(d / TIMESERIES) if (d / TIMESERIES).exists() else None
    return RunRecord(run=run, metrics=metrics, df=df)


def is_complete(run_dir: Path | str) -> bool:
    """True if ``run_dir`` holds a ``run.json`` of a run that ran to its end, status ``ok`` or
    ``stopped`` (a slave asked to stop): run.json is written last, hence every other file."""
    try:
        return read_json(Path(run_dir) / RUN_FILE).get("status") in ("ok", "stopped")
    except (OSError, ValueError, AttributeError):
        return False


def fmu_paths(resolved) -> list[str]:
    """Every string in ``resolved`` that names an existing ``.fmu`` file."""
    # A loop over a stack rather than a recursive walk: a resolved scenario is some 500
    # values, and the batch hashes every row of it before its first row starts.
    found = set()
    stack = [resolved]
    while stack:
        obj = stack.pop()
        if isinstance(obj, dict):
            stack.extend(obj.values())
        elif isinstance(obj, list):
            stack.extend(obj)
        elif isinstance(obj, str) and obj.lower().endswith(".fmu") and os.path.isfile(obj):
            found.add(obj)
    return sorted(found)


def python_sources(resolved) -> dict[str, str]:
    """``{"package.module:Class": source file}`` of the Python slaves of ``resolved`` (only the
    module that defines the class: edits in modules it imports need ``--rerun``)."""
    import importlib.util
    out = {}
    for spec in (resolved.get("slaves") or {}).values() if isinstance(resolved, dict) else ():
        target = spec.get("python") if isinstance(spec, dict) else None
        parts = split_target(target)
        if parts is None:
            continue
        try:
            found = importlib.util.find_spec(parts[0])
        except (ImportError, ValueError):
            continue
        if found is not None and found.origin and os.path.isfile(found.origin):
            out[target] = found.origin
    return out


def hash_resolved(resolved: dict) -> str:
    """sha256 of a resolved scenario together with the content hash of each FMU it uses and of
    the module of each Python slave, so an edited scenario, override, rebuilt FMU or edited
    controller changes the hash and the row is run again."""
    # The files' sha256 through the one digest the FMU records and the shared extractions
    # use (per file version in a process, an FMU's kept between processes): this run's FMU
    # records have just asked for it, where a second digest of its own read and hashed each
    # FMU again in every run and batch row.
    from cosim.fmu_archive import file_digest
    try:
        text = canonical_json({
            "scenario": resolved,
            "fmus": {p: file_digest(p) for p in fmu_paths(resolved)},
            "python": {t: file_digest(p) for t, p in python_sources(resolved).items()}})
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"resolved scenario is not plain JSON data: {exc}") from None
    return hashlib.sha256(text.encode()).hexdigest()


def fmu_record(path: Path | str, guid: str) -> dict:
    """``{"path", "sha256", "guid"}`` of an FMU file (``guid`` as the resolver read it from its
    modelDescription, :class:`cosim.resolved.SlaveSpec`)."""
    from cosim.fmu_archive import file_digest   # the hash the shared extraction is keyed by
    return {"path": str(Path(path).resolve()), "sha256": file_digest(path), "guid": guid}


def versions() -> dict:
    """Versions of Python, cosim and the numerical packages a result depends on, looked up
    once per process: a package imported already says its own (``__version__``, the version
    of the code that runs), the others are read from their installed metadata
    (importlib.metadata, about 6 ms a package)."""
    if not _VERSIONS:
        _VERSIONS.update(_look_up_versions())
    return dict(_VERSIONS)


_VERSIONS: dict = {}


def _look_up_versions() -> dict:
    import importlib.metadata as im

    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("cosim", "fmpy", "numpy", "scipy", "pandas", "pyarrow"):
        own = getattr(sys.modules.get(pkg), "__version__", None)
        if isinstance(own, str):
            out[pkg] = own
            continue
        try:
            out[pkg] = im.version(pkg)
        except im.PackageNotFoundError:
            out[pkg] = None
    return out


def check_output_folder(path: Path | str, what: str = "--out") -> Path:
    """Make sure results can be written to the folder ``path`` before anything is computed:
    it is created if missing, must not be a file, and a probe file must be writable in it.

    Raises ``OutputError`` naming the folder and the reason.
    """
    from cosim.errors import OutputError

    out = Path(path)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{what} {str(out)!r} is an existing file, not a folder; give a "
                          "folder for the results")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=f".probe{TEMP_MARK}", dir=out)
        try:
            os.write(fd, b"x")
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"{what} {str(out)!r} is not writable: {exc.strerror or exc}") \
            from None
    return out
