"""Planning a batch row: resolve its scenario with the row's overrides, hash it, refuse cells
that name untrusted modules, and skip it if an earlier run finished it with the same hash."""
from __future__ import annotations

from pathlib import Path

from cosim.batch.csv import BatchRow, module_allowed, module_of, valid_run_id
from cosim.batch.state import RowOutcome, _Job, _failed_before_run, _finished_earlier, _read_metrics
from cosim.errors import ConfigurationError, CosimError
from cosim.results import hash_resolved
from cosim.summary_columns import experiment_kind


def plan_rows(rows, csv_path: Path, out: Path, rerun: bool, allow_modules=()):
    """``_plan`` for each row, in order (a generator of its pairs). The rows share what their
    resolutions read alike (:func:`cosim.scenario.resolve.shared_reads`: each plant's FMU,
    each modelDescription; each scenario file is parsed once): the paper batch's 86 rows
    name 13 scenario files and two plants. The collector is off meanwhile
    (:func:`cosim.batch.preload.collector_off`; the planning imports the resolver)."""
    from cosim.batch.preload import collector_off
    from cosim.scenario.resolve import shared_reads
    with shared_reads(), collector_off(freeze=False):
        for row in rows:
            yield _plan(row, csv_path, out, rerun, allow_modules)


def _plan(row: BatchRow, csv_path: Path, out: Path, rerun: bool, allow_modules=()):
    """``(outcome, None)`` for a row that fails before running or is already done, else
    ``(None, job)``. A row that names Python modules outside ``cosim`` is not resolved here
    but in its row process (``deferred``)."""
    row_dir = out / row.run_id if valid_run_id(row.run_id) else None
    scenario_path = str((csv_path.parent / row.scenario).absolute()) if row.scenario else ""
    base = {"run_id": row.run_id, "label": row.label, "scenario_path": scenario_path,
            "overrides": {k: row.raw[k] for k in row.overrides}, "csv": str(csv_path),
            "line": row.line, "resolved": None, "row_hash": None, "rerun": rerun}
    if row.errors:
        return _failed_before_run(row, row_dir, base, "; ".join(row.errors)), None
    modules, scenario_allow = _named_modules(row, Path(scenario_path))
    refused = _refused_cells(row, (*allow_modules, *scenario_allow))
    if refused:
        return _failed_before_run(row, row_dir, base, "; ".join(refused)), None
    if any(not module_allowed(m) for m in modules):
        deferred = {"overrides": dict(row.overrides), "base": str(csv_path.parent.absolute())}
        payload = dict(base, deferred=deferred, previous_hash=None if rerun else
                       (_finished_earlier(row_dir, None) or {}).get("row_hash"))
        return None, _Job(row, row_dir, payload)
    try:
        resolved = _resolve(row, Path(scenario_path), csv_path.parent)
        row_hash = hash_resolved(resolved)
    except CosimError as exc:
        return _failed_before_run(row, row_dir, base, str(exc)), None
    except Exception as exc:  # e.g. a cosim slave class that fails to construct
        return _failed_before_run(row, row_dir, base, f"resolving the scenario failed: "
                                  f"{type(exc).__name__}: {exc}"), None
    payload = dict(base, resolved=resolved, row_hash=row_hash)
    if not rerun:
        done = _finished_earlier(row_dir, row_hash)
        if done is not None:
            return RowOutcome(row.run_id, row.line, "ok", None, float(done.get("duration") or 0),
                              row_hash, _read_metrics(row_dir), skipped=True,
                              kind=experiment_kind(done)), None
    return None, _Job(row, row_dir, payload)


_RAW_SCENARIOS: dict[tuple, dict] = {}


def _raw_scenario(path: Path) -> dict:
    """The scenario's TOML as data (no module is imported), cached per file version; ``{}``
    if it cannot be read (the resolver reports why)."""
    from cosim.toml_compat import tomllib
    try:
        st = path.stat()
        key = (str(path), st.st_size, st.st_mtime_ns)
        if key not in _RAW_SCENARIOS:
            _RAW_SCENARIOS[key] = tomllib.loads(path.read_text(encoding="utf-8"))
        return _RAW_SCENARIOS[key]
    except (OSError, ValueError):
        return {}


def _named_modules(row: BatchRow, scenario_path: Path) -> tuple[list[str], list[str]]:
    """Python modules the row's scenario and cells name, and the scenario's ``allow_modules``."""
    raw = _raw_scenario(scenario_path)
    modules = []
    slaves = raw.get("slaves") if isinstance(raw.get("slaves"), dict) else {}
    for spec in slaves.values():
        if isinstance(spec, dict) and isinstance(spec.get("python"), str):
            modules.append(module_of(spec["python"]))
    modules += [module_of(v) for k, v in row.overrides.items()
                if k.rsplit(".", 1)[-1] == "python" and isinstance(v, str)]
    allow = raw.get("allow_modules", [])
    allow = [a for a in allow if isinstance(a, str)] if isinstance(allow, list) else []
    return modules, allow


def _refused_cells(row: BatchRow, allowed) -> list[str]:
    """Python cells naming a module outside ``cosim`` and the allowed prefixes."""
    refused = []
    for column, value in row.overrides.items():
        if column.rsplit(".", 1)[-1] != "python" or not isinstance(value, str):
            continue
        module = module_of(value)
        if not module_allowed(module, allowed):
            refused.append(f"column {column!r}: module {module!r} is outside cosim; a batch "
                           f"imports other modules only when allowed: --allow-module "
                           f"{module.split('.')[0]} or allow_modules = "
                           f"[\"{module.split('.')[0]}\"] in the scenario")
    return refused


def resolve_deferred(job: dict) -> tuple[dict, str]:
    """In a row process: resolve and hash a row that ``_plan`` deferred."""
    from cosim.batch.csv import BatchRow as Row
    row = Row(line=job["line"], run_id=job["run_id"], scenario=job["scenario_path"],
              overrides=dict(job["deferred"]["overrides"]))
    resolved = _resolve(row, Path(job["scenario_path"]), Path(job["deferred"]["base"]))
    return resolved, hash_resolved(resolved)


def _resolve(row: BatchRow, scenario_path: Path, base: Path) -> dict:
    """The row's scenario as plain data; ``ConfigurationError`` naming row and column. FMU
    paths in override cells (``slaves.plant.fmu``) are relative to ``base``, the CSV's
    folder, like the scenario paths."""
    if not scenario_path.is_file():
        raise ConfigurationError(f"{row.label}, column 'scenario': scenario file "
                                 f"{str(scenario_path)!r} not found")
    from cosim.scenario.resolve import load_data, load_scenario
    raw = _raw_scenario(scenario_path) if scenario_path.suffix not in (".ssp", ".ssd") else {}
    try:
        if raw:   # parsed already (load_data copies it before applying the overrides)
            return load_data(raw, path=scenario_path, overrides=dict(row.overrides),
                             override_base=base).resolved
        # An SSP package, or a file that does not parse: the loader says why, naming it.
        return load_scenario(scenario_path, overrides=dict(row.overrides),
                             override_base=base).resolved
    except CosimError as exc:
        # The resolver names the override (the column) at fault, or the scenario file.
        column = getattr(exc, "key", None) or "scenario"
        raise ConfigurationError(f"{row.label}, column {column!r}: {exc}") from None
