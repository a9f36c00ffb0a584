"""``cosim run`` in a child process: an FMU that segfaults, aborts, calls ``_exit`` or hangs costs
the run, never the results recorded up to then, and never a silent exit 0.

The parent (the ``cosim`` command) resolves the scenario, checks the output folder and starts
``python -m cosim.batch.worker WORK`` exactly like a Dask batch row
(:func:`cosim.batch.worker.start_row_process`), with a work folder ``.partial-<pid>`` inside the
run folder. The child instruments the execution before it runs (:func:`instrument`):

- the recorder keeps its rows in ``WORK/.spool-data.bin`` itself (the file memory-mapped as
  its array, with the count of rows taken at its head), so the parent can rebuild the time
  series up to the last row taken before a crash, whichever loop ran;
- every FMU slave's step (the master's stage, :mod:`cosim.master.stepping`, reads the slave's
  ``progress`` attribute) writes the simulated time, the slave's index and an "inside" flag
  into a 24-byte shared file ``WORK/.progress`` around the FMU call, so a crash names the slave
  and time;
- every FMU's log messages are copied, line by line, to ``WORK/.fmu-log-<slave>.txt``.

SIGINT and SIGTERM of the parent are passed to the child as SIGINT: the master stops at the next
step and the child writes a complete run folder with status ``failed`` and the data so far. A
child that does not stop within ``GRACE`` seconds (a hang inside FMU code) is killed, and so is
a child that outlives ``timeout``; the parent then writes the run folder from the spool.
``run.json`` is written last in every case, so a folder whose run.json says ``ok`` is complete.
"""
from __future__ import annotations

import contextlib
import json
import math
import mmap
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np

from cosim.master.observers import Recorder

#: Seconds a child gets to stop after SIGINT before it is killed; a child inside an FMU call
#: cannot see SIGINT until the call returns, and gets ``FMU_GRACE`` only.
GRACE = 5.0
FMU_GRACE = 0.5
PROGRESS = ".progress"
SPOOL_META = ".spool-meta.json"
SPOOL_DATA = ".spool-data.bin"
FMU_LOG = ".fmu-log-{}.txt"
SLAVES = ".slaves.json"


# --- child side ------------------------------------------------------------------------------

class SpoolingRecorder(Recorder):
    """A :class:`Recorder` whose array is the spool file in ``work_dir``, memory-mapped: an
    int64 count of the rows taken, then the rows (raw float64 values, unscaled like the
    arrays; row j is base step j * every, as in the Recorder).

    A row is in the file as soon as it is taken, by the Python loop or by the compiled loop
    (which writes the count after the row, :mod:`cosim.master.native_loop`), and the kernel
    keeps the pages of a process that dies: a crash loses no row taken before it, and neither
    loop stops to write. The file is written whole with zeros at ``setup``, so a full disk
    fails there (the run goes on unspooled, its rows in memory) instead of faulting when a
    row lands on a page the disk has no room for, and the pages are in the page cache
    already: a row's first touch of a page then costs what it costs in anonymous memory
    (blocks reserved with ``posix_fallocate`` instead made every first write to a page a
    file-system fault, about 0.3 ms more over a 0.3 s liftoff's 500 kB).
    """

    #: Its rows are the Recorder's, in the spool's memory: the compiled loop takes them (and
    #: writes ``row_mark`` after each, :mod:`cosim.master.native_loop`).
    compiled_rows = True

    def __init__(self, variables, interval, work_dir: Path):
        super().__init__(variables, interval)
        self._work_dir = Path(work_dir)
        self.row_mark = np.zeros(1, dtype=np.int64)

    def setup(self, columns, units, scales, source, slots, every, capacity, start_tick,
              step_ticks) -> None:
        super().setup(columns, units, scales, source, slots, every, capacity, start_tick,
                      step_ticks)
        meta = {"columns": list(columns), "units": self.units,
                "scales": [float(s) for s in np.asarray(scales, dtype=float)],
                "start_tick": int(start_tick), "step_ticks": int(step_ticks),
                "every": int(every)}
        path = self._work_dir / SPOOL_DATA
        size = 8 * (1 + capacity * len(self.columns))
        try:
            (self._work_dir / SPOOL_META).write_text(json.dumps(meta))
            spool = _mapped_file(path, size, 0o600)
        except OSError:   # no room or no folder: the run goes on, its rows stay in memory
            with contextlib.suppress(OSError):
                path.unlink()
            return
        self.row_mark = np.frombuffer(spool, dtype=np.int64, count=1)
        self._data = np.frombuffer(spool, dtype=np.float64, offset=8).reshape(
            capacity, len(self.columns))

    def _record(self, k: int) -> None:
        super()._record(k)
        self.row_mark[0] = self._rows


def _mapped_file(path: Path, size: int, mode: int, head: bytes = b"") -> mmap.mmap:
    """The file ``path`` of ``size`` bytes (``head``, then zeros), memory-mapped shared: what
    the process stores into the mapping is in the file, crash or not. Every byte is written
    first, so the file's blocks exist before the run (a full disk raises OSError here, never a
    fault at a step)."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, mode)
    try:
        os.write(fd, head)
        left = size - len(head)
        zeros = memoryview(bytes(min(left, 1 << 20)))
        while left > 0:
            left -= os.write(fd, zeros[:left])
        return mmap.mmap(fd, size)
    finally:
        os.close(fd)


def _fmu_of(slave):
    """The FmuSlave inside ``slave`` (itself or a MappedSlave's inner one), or None."""
    for candidate in (slave, getattr(slave, "inner", None)):
        if candidate is not None and hasattr(candidate, "_log_message") \
                and hasattr(candidate, "path"):
            return candidate
    return None


def instrument(ex, work_dir: Path) -> None:
    """Prepare the Execution ``ex`` of a ``cosim run`` child (see module docstring)."""
    from cosim.slaves.python_slave import PythonSlave

    work_dir = Path(work_dir)
    # Written through a plain mapping (np.memmap's own set-up cost about 0.1 ms of a run's).
    initial = np.array([math.nan, -1.0, 0.0]).tobytes()
    progress = np.frombuffer(_mapped_file(work_dir / PROGRESS, len(initial), 0o666, initial),
                             dtype=np.float64)
    ex._cosim_progress = progress  # kept alive as long as the execution
    (work_dir / SLAVES).write_text(json.dumps(
        [{"name": e.name, "fmu": str(getattr(_fmu_of(e.slave), "path", "") or "")}
         for e in ex.system.slaves]))
    for i, obs in enumerate(ex.observers):
        if type(obs) is Recorder:
            ex.observers[i] = SpoolingRecorder(obs.variables(), obs.interval, work_dir)
    for index, entry in enumerate(ex.system.slaves):
        slave = entry.slave
        if isinstance(slave, PythonSlave):
            continue
        fmu = _fmu_of(slave)
        if fmu is not None:
            _tee_log(fmu, work_dir / FMU_LOG.format(entry.name))
        slave.progress = (progress, float(index))  # read by cosim.master.stepping


def _tee_log(fmu, path: Path) -> None:
    log_file = open(path, "a", encoding="utf-8", buffering=1)
    original = fmu._log_message

    def log_message(status, category, message):
        original(status, category, message)
        with contextlib.suppress(Exception):  # a logging failure must not fail the FMU call
            log_file.write(fmu.log[-1].replace("\n", " ") + "\n")
    fmu._log_message = log_message


# --- parent side ------------------------------------------------------------------------------

def read_spool(work_dir: Path):
    """The time series a crashed child spooled (a DataFrame with units), or None."""
    import pandas as pd

    work_dir = Path(work_dir)
    try:
        meta = json.loads((work_dir / SPOOL_META).read_text())
        raw = (work_dir / SPOOL_DATA).read_bytes()
    except (OSError, ValueError):
        return None
    ncols = len(meta["columns"])
    if ncols == 0 or len(raw) < 8:
        return None
    taken = int(np.frombuffer(raw, dtype=np.int64, count=1)[0])
    data = np.frombuffer(raw, dtype=np.float64, offset=8)
    n = max(0, min(taken, len(data) // ncols))
    values = data[:n * ncols].reshape(n, ncols) * np.asarray(meta["scales"])
    df = pd.DataFrame(values, columns=meta["columns"])
    steps = np.arange(n, dtype=np.int64) * meta["every"]
    df.insert(0, "time", (meta["start_tick"] + steps * meta["step_ticks"]) / 1e9)
    df.attrs["units"] = dict(meta["units"])
    return df


def read_progress(work_dir: Path) -> tuple[float | None, int | None, bool]:
    """Simulated time (s) and slave index of the last FMU step the child began, and whether it
    is inside that step now."""
    try:
        t, index, inside = np.fromfile(Path(work_dir) / PROGRESS, dtype=np.float64, count=3)
    except (OSError, ValueError):
        return None, None, False
    return (None if math.isnan(t) else float(t)), (None if index < 0 else int(index)), \
        bool(inside)


def last_log_lines(work_dir: Path, slave: str, n: int = 5) -> list[str]:
    try:
        lines = (Path(work_dir) / FMU_LOG.format(slave)).read_text(errors="replace").splitlines()
    except OSError:
        return []
    return lines[-n:]


def describe_crash(resolved: dict | None, work_dir: Path, returncode: int | None, stderr: str,
                   end_time: float | None, who: str = "the simulation") -> str:
    """The signal (or exit code), the slave, the simulated time and the FMU's last log lines of
    a child that died without writing its result (``resolved`` None: slaves unknown)."""
    from cosim.batch.worker import crash_message

    t, index, _ = read_progress(work_dir)
    try:  # the slaves in the order of the progress index, as the child saw them
        slaves = json.loads((Path(work_dir) / SLAVES).read_text())
    except (OSError, ValueError):
        slaves = [{"name": n, "fmu": s.get("fmu") or ""}
                  for n, s in ((resolved or {}).get("slaves") or {}).items()]
    parts = [crash_message(returncode, stderr, who=who)]
    if index is not None and index < len(slaves):
        slave, fmu = slaves[index]["name"], slaves[index]["fmu"]
        parts.append(f"in slave {slave!r} (FMU {Path(fmu).name!r}) during its step from "
                     f"t = {t:.6g} s" if fmu else f"in slave {slave!r} at t = {t:.6g} s")
        lines = last_log_lines(work_dir, slave)
        parts.append("FMU's last log lines: " + " | ".join(lines) if lines
                     else "the FMU logged nothing")
    elif end_time is not None:
        parts.append(f"after t = {end_time:.6g} s")
    last = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    if returncode and returncode > 0 and last and not last[-1].startswith(("File ", "Traceback")):
        parts.append(f"its last message: {last[-1][:300]}")
    return "; ".join(parts)


class _Stop:
    """SIGINT/SIGTERM of the parent while the child runs: remembered and passed on."""

    def __init__(self):
        self.signal: int | None = None
        self.proc = None

    def __call__(self, signum, frame):
        if self.signal is None:
            self.signal = signum
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(signal.SIGINT)


def run_in_child(job: dict, work_dir: Path, timeout: float | None, env: dict | None = None):
    """Run ``job`` in ``python -m cosim.batch.worker work_dir`` and wait for it.

    Returns ``(how, returncode, stderr, answer)``: ``how`` is ``done`` (exited by itself),
    ``signal:<NAME>`` (stopped on the parent's SIGINT/SIGTERM) or ``timeout`` (counted from
    when the child reports its imports done, as for Dask rows); ``answer`` the
    child's run.json (dict) sent over its stdout, or None. The child is killed if it does not
    stop within ``GRACE`` s of being asked to.
    """
    import threading

    from cosim.batch.worker import STARTUP_LIMIT, start_row_process

    stop = _Stop()
    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    err_path = work_dir / ".stderr.txt"
    chunks: list[bytes] = []
    try:
        with open(err_path, "wb") as err:
            proc = start_row_process(job, work_dir, env or dict(os.environ), err)
            stop.proc = proc
            if stop.signal is not None:
                proc.send_signal(signal.SIGINT)
            ready = threading.Event()

            def read_answer():
                chunks.append(proc.stdout.read(1))  # imports done: the timeout starts now
                ready.set()
                chunks.append(proc.stdout.read())
            reader = threading.Thread(target=read_answer, daemon=True)
            reader.start()
            launched = time.monotonic()
            started = None
            asked = None
            timed_out = False
            while proc.poll() is None:
                now = time.monotonic()
                if started is None and (ready.is_set() or now - launched > STARTUP_LIMIT):
                    started = now
                if timeout is not None and asked is None and started is not None \
                        and now - started > timeout:
                    asked, timed_out = now, True
                    proc.send_signal(signal.SIGINT)
                if stop.signal is not None and asked is None:
                    asked = now
                if asked is not None and now - asked > (
                        FMU_GRACE if read_progress(work_dir)[2] else GRACE):
                    proc.kill()
                with contextlib.suppress(subprocess.TimeoutExpired):
                    proc.wait(timeout=0.05)
            reader.join(timeout=GRACE)
            proc.stdout.close()
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    if stop.signal is not None:
        how = f"signal:{signal.Signals(stop.signal).name}"
    elif timed_out:
        how = "timeout"
    else:
        how = "done"
    stderr = err_path.read_text(errors="replace") if err_path.exists() else ""
    answer = None
    raw = b"".join(chunks)[1:]  # after the one byte that said the imports were done
    if raw:
        with contextlib.suppress(ValueError):
            answer = json.loads(raw)
    return how, proc.returncode, stderr, answer if isinstance(answer, dict) else None


def run_isolated(resolved: dict, out: Path, *, scenario_path: str | None, overrides: dict,
                 timeout: float | None, rerun_command: str):
    """Run ``resolved`` in a child process into the run folder ``out``; the run.json written.

    Never raises for what happens in the child: a crash, a hang past ``timeout`` or a stop by
    signal gives a run.json with status ``failed`` or ``timeout``, the data recorded so far and
    an error that says what happened and ``rerun_command``.
    """
    from cosim import results
    from cosim.batch.worker import finish_run_json

    out = Path(out)
    sweep_dead_work_folders(out)
    work_dir = out / f".partial-{os.getpid()}"
    shutil.rmtree(work_dir, ignore_errors=True)
    work_dir.mkdir(parents=True)
    job = {"run_id": resolved["name"], "label": f"scenario {resolved['name']!r}",
           "resolved": resolved, "scenario_path": scenario_path, "overrides": overrides,
           "row_hash": None, "csv": None, "line": None, "isolated": True}
    t0 = time.perf_counter()
    try:
        how, returncode, stderr, run_json = run_in_child(job, work_dir, timeout)
        if how == "timeout":
            stopped = f"stopped after the timeout of {timeout:g} s"
        elif how.startswith("signal:"):
            stopped = f"stopped by {how.split(':', 1)[1]}"
        else:
            stopped = ""
        if run_json is not None and returncode == 0:
            # A run that completed before the stop reached it stays complete.
            if stopped and (run_json.get("partial") or run_json.get("status") != "ok"):
                run_json["status"] = "timeout" if how == "timeout" else "failed"
                run_json["error"] = f"{stopped} at t = {run_json.get('end_time', 0.0):.6g} s; " \
                                    f"the results up to then are kept; to run it again: " \
                                    f"{rerun_command}"
            _install(out, work_dir, run_json)
            return run_json
        df = read_spool(work_dir)
        end_time = float(df["time"].iloc[-1]) if df is not None and len(df) else None
        why = describe_crash(resolved, work_dir, returncode, stderr, end_time)
        if stopped:
            why = f"{stopped}; {why}"
        kept = (f"the results up to t = {end_time:.6g} s are kept" if end_time is not None
                else "nothing was recorded")
        status = "timeout" if how == "timeout" else "failed"
        run_json = finish_run_json(job, {}, status, f"{why}; {kept}; to run it again: "
                                   f"{rerun_command}", time.perf_counter() - t0)
        run_json.update(end_time=resolved["experiment"]["start"] if end_time is None
                        else end_time, partial=True, scenario_hash=None)
        try:
            results.write_run(out, results.RunRecord(run=run_json, metrics={}, df=df))
        except OSError as exc:
            raise _unwritten(out, exc, run_json, {}) from None
        return run_json
    finally:
        shutil.rmtree(work_dir, ignore_errors=True)


def _install(out: Path, work_dir: Path, run_json: dict) -> None:
    from cosim.batch.worker import install_row, result_files
    try:
        install_row(out, result_files(work_dir), run_json)
    except OSError as exc:
        metrics = {}
        with contextlib.suppress(OSError, ValueError):
            metrics = json.loads((work_dir / "metrics.json").read_text())
        raise _unwritten(out, exc, run_json, metrics) from None


def _unwritten(out: Path, exc: OSError, run_json: dict, metrics: dict):
    """The error for a run folder that could not be written: where, why, and what was
    computed (the run's status, error and metrics), so that nothing computed goes unsaid."""
    from cosim.errors import OutputError
    computed = f"the run ended {run_json.get('status')!r}"
    if run_json.get("error"):
        computed += f" ({run_json['error']})"
    if metrics:
        computed += "; metrics: " + ", ".join(f"{k} = {v!r}" for k, v in metrics.items())
    return OutputError(f"could not write the run folder {str(out)!r}: "
                       f"{exc.strerror or exc}"
                       f"{f' ({exc.filename})' if exc.filename else ''}; {computed}")


def sweep_dead_work_folders(out: Path) -> None:
    """Remove work folders of ``cosim run`` processes that are gone and temp files that killed
    writers left in ``out``."""
    from cosim.fmu_archive import _alive
    from cosim.results import TEMP_MARK

    if not out.is_dir():
        return
    for p in out.iterdir():
        pid = p.name[len(".partial-"):]
        if p.name.startswith(".partial-") and p.is_dir() and not p.is_symlink() \
                and (not pid.isdigit() or not _alive(int(pid))):
            shutil.rmtree(p, ignore_errors=True)
        elif p.name.startswith(".") and TEMP_MARK in p.name and p.is_file():
            p.unlink(missing_ok=True)


def run_scenario_isolated(path, overrides: dict | None = None, out_dir=None, report: bool = True,
                          timeout: float | None = None):
    """``cosim run``: :func:`cosim.scenario.run_scenario` with the simulation in a child process.

    Configuration errors and an unusable output folder raise before anything runs; whatever
    happens in the child ends in a run folder with ``run.json`` (see module docstring).

    Returns
    -------
    cosim.scenario.RunResult
        ``ok`` only for a complete run.
    """
    import shlex

    from cosim.errors import ConfigurationError
    from cosim.results import check_output_folder, read_run
    from cosim.scenario import RunResult, load_scenario
    from cosim.scenario.run import _write_report

    if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
        raise ConfigurationError(f"--timeout must be a positive number of seconds, got {timeout!r}")
    scenario = load_scenario(path, overrides)
    out = check_output_folder(Path(out_dir) if out_dir is not None
                              else Path("reports") / scenario.name)
    command = ["cosim", "run", str(path)]
    for key, value in scenario.overrides.items():
        command += ["--set", f"{key}={value}"]
    command += ["--out", str(out)] + (["--timeout", f"{timeout:g}"] if timeout else [])
    run_json = run_isolated(scenario.resolved, out, scenario_path=str(path),
                            overrides=scenario.overrides, timeout=timeout,
                            rerun_command=shlex.join(command))
    record = read_run(out)
    result = RunResult(out_dir=out, df=record.df, metrics=record.metrics, run=run_json)
    if report:
        result.report, result.report_error = _write_report(out)
    return result
