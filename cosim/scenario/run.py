"""Running a resolved scenario: the execution, its metrics and the run folder (run.json last),
the FMU log and the run page."""
from __future__ import annotations

import importlib
import time
from pathlib import Path

from cosim import metrics as _metrics
from cosim import results as _results
from cosim.errors import CosimError, OutputError
from cosim.provenance import source_revision
from cosim.resolved import ResolvedScenario
from cosim.run_facts import run_facts
from cosim.scenario.build import build_execution
from cosim.scenario.model import RunResult, _describe_event
from cosim.scenario.resolve import load_scenario


def run_resolved(resolved: dict | ResolvedScenario, out_dir: str | Path | None, *, scenario_path: str | None = None,
                 overrides: dict | None = None, run_id: str | None = None,
                 report: bool = False, csv: bool = False, prepare=None,
                 run_json: bool = True) -> RunResult:
    """Run a resolved scenario and write its run folder (``run.json`` last); with
    ``out_dir=None`` nothing is written (and no report).

    A failure while building or running (a slave error, NaN) is recorded in ``run.json`` with
    status ``failed`` and the data recorded until then; it is not raised. Configuration errors
    found while building (an FMU that refuses a parameter) are failures of the run as well.
    ``prepare(execution)``, if given, is called after the Execution is built and before it runs
    (:func:`cosim.isolation.instrument`). ``run_json=False`` writes the folder without its
    run.json, which the caller writes from ``RunResult.run`` (a batch row: once, into its row
    folder, with the batch's fields). ``resolved`` is the typed scenario or its plain data
    (as a batch row process receives it), checked against :class:`cosim.resolved.ResolvedScenario`
    before anything runs.
    """
    typed = ResolvedScenario.of(resolved)
    resolved = typed.to_data()
    out = Path(out_dir) if out_dir is not None else None
    started = _results.now()
    t0 = time.perf_counter()
    df, metrics, error, fired, partial = None, {}, None, [], False
    stopped = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        fmu_log = _fmu_log_to(out / "fmu.log")
    else:
        def fmu_log():  # nothing is written: the FMUs' last messages stay in their errors
            return None
    end_time = resolved["experiment"]["start"]
    fmus = {}
    ex = result = None
    stamps: dict[str, float] = {}
    try:
        for name, spec in typed.fmu_slaves.items():
            fmus[name] = _results.fmu_record(spec.fmu, spec.guid)
        stamps["records"] = time.perf_counter()
        ex = build_execution(resolved)
        if prepare is not None:
            prepare(ex)
        stamps["built"] = time.perf_counter()
        declared_types = _declared_types(ex)
        result = ex.run(until=resolved["experiment"]["stop_time"])
        stamps["ran"] = time.perf_counter()
        df, fired, end_time = result.df, list(result.events), result.end_time
        error, partial = result.error, result.partial
        stopped = getattr(result, "stopped", None)
        if error is None and partial and stopped is None:
            error = "the run stopped before stop_time"
        if df is not None:
            from cosim.interop.side_record import SideRecorder, apply_side_columns
            from cosim.slaves.typed import typed_frame
            apply_side_columns(df, next((o for o in ex.observers
                                         if isinstance(o, SideRecorder)), None))
            typed_frame(df, declared_types)
        if error is None:   # on the typed columns: text, exact Int64/UInt64
            metrics = _metrics.compute_metrics(df, resolved["metrics"], resolved)
    except CosimError as exc:
        error = str(exc)
    finally:
        fmu_log()
    duration = time.perf_counter() - t0
    timings = run_timings(t0, duration, result, stamps)
    units = getattr(df, "attrs", {}).get("units", {}) if df is not None else {}
    event_units = {**_declared_units(ex), **units} if fired else {}
    run = {
        "run_id": run_id or resolved["name"],
        "status": "failed" if error is not None else "stopped" if stopped else "ok",
        "error": error,
        "stop_reason": stopped,
        "duration": duration,
        "timings": timings,
        "loop": getattr(result, "loop", "") if result is not None else "",
        "scenario_path": scenario_path,
        "overrides": dict(overrides or {}),
        "scenario": resolved,
        "fmus": fmus,
        "versions": _results.versions(),
        "started": started,
        "seed": resolved["experiment"]["seed"],
        "events": [{"time": float(f.time),
                    "description": _describe_event(f, event_units)}
                   for f in fired],
        "end_time": float(end_time),
        "partial": bool(partial),
        "metric_units": {k: _metrics.metric_unit(k, units) for k in metrics},
        "scenario_hash": _results.hash_resolved(resolved),
        "facts": run_facts(resolved, overrides),
        "source_revision": source_revision(),
    }
    try:
        if out is not None:
            _results.write_run(out, _results.RunRecord(run=run, metrics=metrics, df=df), csv=csv,
                               run_json=run_json)
    except OSError as exc:
        computed = "; ".join(f"{k} = {v!r}" for k, v in metrics.items()) or "none"
        raise OutputError(f"could not write the run folder {str(out)!r}: "
                          f"{exc.strerror or exc} ({exc.filename or out}); the run ended "
                          f"{run['status']!r} at t = {float(end_time):g} s"
                          f"{f' ({error})' if error else ''}; metrics computed: {computed}") \
            from None
    res = RunResult(out_dir=out, df=df, metrics=metrics, run=run)
    if report and out is not None:
        res.report, res.report_error = _write_report(out)
    return res


def run_timings(t0: float, duration: float, result, stamps: dict | None = None) -> dict:
    """run.json's ``timings`` (s): where the ``duration`` went. They add up to it:

    - ``setup``: FMU records, building the execution (slave classes, FMUs extracted, loaded and
      instantiated), the plan and the initialisation;
    - ``stepping``: the time loop (:attr:`cosim.master.execution.Result.wall_time`);
    - ``finish``: terminating the slaves, the recordings as DataFrames, the metrics;
    - ``jit_in_setup``: the part of ``setup`` spent loading the compiled time loop (0 when
      the process had loaded it before, as a ``cosim run`` child and a batch row do: they
      record that load as ``jit``, before the duration like ``imports``).

    With the ``stamps`` of :func:`run_resolved` (``records``, ``built``, ``ran``:
    ``perf_counter`` readings), ``setup_parts`` splits the set-up into ``fmu_records`` (the
    FMU files' hashes), ``build`` (slave objects: modelDescriptions, variables, Python slave
    classes; connections, recorder, events) and ``initialisation`` (the plan; FMUs extracted,
    loaded and instantiated; parameters; Python slaves initialised, e.g. the VSSVS design),
    and ``finish_parts`` the finish into ``tables`` (slaves terminated, recordings as
    DataFrames) and ``metrics`` (with the typed and side columns); each adds up to its part.

    Writing the run folder follows the duration and is not part of it. A run that failed
    before its loop has everything in ``setup``. A ``cosim run`` child or a Dask row adds
    ``imports``: the workbench's Python slave modules it imported at its start, before the
    duration (:func:`cosim.batch.worker._import_slave_modules`).
    """
    if result is None or not result.loop_began:
        return {"setup": duration, "stepping": 0.0, "finish": 0.0}
    setup = result.loop_began - t0
    stepping = result.loop_ended - result.loop_began
    out = {"setup": setup, "stepping": stepping, "finish": duration - setup - stepping,
           "jit_in_setup": getattr(result, "jit_time", 0.0)}
    if stamps and {"records", "built", "ran"} <= set(stamps):
        out["setup_parts"] = {"fmu_records": stamps["records"] - t0,
                              "build": stamps["built"] - stamps["records"],
                              "initialisation": result.loop_began - stamps["built"]}
        out["finish_parts"] = {"tables": stamps["ran"] - result.loop_ended,
                               "metrics": t0 + duration - stamps["ran"]}
    return out


def _declared_types(ex) -> dict[str, str]:
    """``{column: dtype}`` of the variables whose recorded column is not float64 (Integer,
    Boolean, Enumeration: :func:`cosim.slaves.typed.column_dtype`); :func:`typed_frame`
    takes every other column as float64. A plant's 200 Real variables cost nothing here
    (naming each cost about 0.1 ms of a run's set-up)."""
    from cosim.slaves.typed import FLOAT64_TYPES, column_dtype
    out = {}
    for e in ex.system.slaves:
        fmi3 = getattr(e.slave, "fmi_version", "2.0") == "3.0"
        for v in e.slave.variables:
            if v.type not in FLOAT64_TYPES:
                dtype = column_dtype(v.type, fmi3)
                if dtype != "float64":
                    out[f"{e.name}.{v.name}"] = dtype
    return out


def _declared_units(ex) -> dict[str, str]:
    """``{slave.variable: declared unit}`` of the Execution ``ex`` (None: nothing built),
    for the descriptions of the events that fired."""
    if ex is None:
        return {}
    return {f"{e.name}.{v.name}": v.unit for e in ex.system.slaves for v in e.slave.variables}


def _fmu_log_to(path: Path):
    """Route the FMUs' messages (logger ``cosim.fmu``) to ``path`` for the run; returns the
    function that detaches the handler (the file is removed if nothing was logged)."""
    import logging

    logger = logging.getLogger("cosim.fmu")
    handler = logging.FileHandler(path, mode="w", encoding="utf-8", delay=True)
    handler.setFormatter(logging.Formatter("%(message)s"))
    logger.addHandler(handler)
    if logger.level == logging.NOTSET or logger.level > logging.INFO:
        logger.setLevel(logging.INFO)
    logger.propagate = False

    def detach():
        logger.removeHandler(handler)
        handler.close()
    return detach


def _write_report(out: Path) -> tuple[Path | None, str | None]:
    """The HTML report via ``cosim.report.write_report``; skipped silently only when that
    module (or its ``write_report``) does not exist. A failing report does not fail the run:
    the reason is returned for the summary."""
    try:
        mod = importlib.import_module("cosim.report")
    except ModuleNotFoundError as exc:
        if exc.name == "cosim.report":
            return None, None
        return None, f"cannot import cosim.report: {exc}"
    except Exception as exc:  # a broken report package must not hide the run's data
        return None, f"cannot import cosim.report: {type(exc).__name__}: {exc}"
    write_report = getattr(mod, "write_report", None)
    if write_report is None:
        return None, None
    try:
        return Path(write_report(out)), None
    except Exception as exc:  # the run's data is written; a report bug must not hide it
        return None, f"{type(exc).__name__}: {exc}"


def run_scenario(path: str | Path, overrides: dict | None = None, out_dir: str | Path | None = None,
                 report: bool = True, csv: bool = False) -> RunResult:
    """Load, run and write one scenario (``cosim run``).

    Parameters
    ----------
    path : str or Path
        Scenario TOML file.
    overrides : dict, optional
        Dotted-key overrides (see module docstring).
    out_dir : str or Path, optional
        Run folder; default ``reports/<scenario name>``.
    report : bool
        Write the HTML report (if :mod:`cosim.report` is available).

    Returns
    -------
    RunResult
        ``.df``, ``.metrics``, ``.summary()``; ``.ok`` False if the run failed (the folder is
        written either way). Configuration errors raise ``ConfigurationError`` before any run.
    """
    scenario = load_scenario(path, overrides)
    out = Path(out_dir) if out_dir is not None else Path("reports") / scenario.name
    return run_resolved(scenario.resolved, out, scenario_path=str(path),
                        overrides=scenario.overrides, report=report, csv=csv)
