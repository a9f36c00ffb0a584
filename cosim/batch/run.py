"""CSV batches: one scenario run per row, on a local process pool or a Dask cluster, resumable.

    cosim batch BATCH.csv [--out DIR] [--workers N] [--scheduler ADDRESS] [--timeout S] [--rerun]

Each row of the CSV (format in :mod:`cosim.batch.csv`, docs/design.md section 8) is resolved in this
process (scenario file + overrides -> plain data), hashed, and run in a process of its own:

- local pool (default): at most ``workers`` row processes at a time (default one per core),
  forked from a fork server that has the simulator imported. A row that crashes (segfault in an
  FMU, ``os.abort``) kills only its process; ``timeout`` kills a row's process after S seconds.
  The server is started before anything else (:mod:`cosim.batch.preload`), so that its imports
  run while this process reads and resolves the rows; the longest rows start first
  (:func:`cosim.batch.local.row_cost`), and the report is written in a process forked from
  the server, which has the report machinery loaded.
- ``scheduler="local"`` starts a dask LocalCluster (processes), any other value is the address
  of a running ``dask scheduler``. Each row is a task that runs the scenario in a subprocess of
  the worker and sends the files back; this process writes them, so workers need no shared disk.

Outputs in ``out_dir`` (default ``reports/<csv stem>``): one run folder per row (results
contract of ``cosim.results``), ``summary.csv`` (run_id, status, the swept
inputs, the metrics by experiment kind, error, duration, row_hash: see
``cosim.summary_columns``) and ``batch.json``, both rewritten atomically as rows finish, and at the end
the HTML report (``cosim.report.write_report``).

Resume: a row's hash is the sha256 of the canonical JSON of its resolved scenario, of the sha256
of every FMU file it uses and of the source file of each Python slave's module. A rerun skips
rows whose run.json says ``ok`` with the same hash (unless ``rerun=True``); since run.json is
written last, a batch killed at any moment (even SIGKILL) resumes without recomputing a finished
row and without reading a half-written file. Rows that failed or timed out are run again.

A row runs the FMUs and Python modules it names; the trust policy for batch CSVs is in
:mod:`cosim.batch.csv`.
"""
from __future__ import annotations

import contextlib
import math
import os
import shutil
import signal
import sys
import threading
from pathlib import Path

from cosim.batch.csv import read_batch_csv
from cosim.batch.dask import _run_dask
from cosim.batch.local import _run_local, call_in_pool
from cosim.batch.preload import start_fork_server
from cosim.batch.plan import plan_rows
from cosim.batch.state import BatchResult, COMPLETE, RowOutcome, _BatchState, _unwritten_summary
from cosim.batch.worker import PARTIAL_PREFIX, TEMP_MARK
from cosim.errors import ConfigurationError, Interrupted
from cosim.results import check_output_folder, now, versions


def run_batch(csv_path, out_dir=None, workers=None, scheduler=None, timeout=None, rerun=False,
              report=True, allow_modules=()) -> BatchResult:
    """Run every row of a batch CSV; see the module docstring.

    Parameters
    ----------
    csv_path : str or Path
        The batch CSV. Scenario paths in it are relative to its folder.
    out_dir : str or Path, optional
        Output folder (default ``reports/<csv stem>``).
    workers : int, optional
        Rows run at the same time on the local pool, or worker processes of ``scheduler="local"``
        (default ``os.cpu_count()``).
    scheduler : str, optional
        ``"local"`` or the address of a dask.distributed scheduler (``tcp://host:8786``).
    timeout : float, optional
        Per-row limit (s) on the run; a row over it is killed and marked ``timeout``. On Dask
        it counts from when the row's subprocess has started Python and imported the simulator.
    rerun : bool
        Recompute rows that an earlier run already finished with the same hash.
    report : bool
        Write the HTML report at the end (if ``cosim.report`` provides ``write_report``).
    allow_modules : sequence of str
        Module prefixes (besides ``cosim``) that ``python`` cells may name
        (``--allow-module``); see :mod:`cosim.batch.csv` for the trust policy.

    Returns
    -------
    BatchResult
        ``all_ok`` is False if any row failed or timed out.

    Raises
    ------
    ConfigurationError
        CSV unreadable as a whole, without run_id/scenario columns or with duplicate run_ids;
        bad ``workers``/``timeout``; another batch writing into ``out_dir``.
    """
    csv_path = Path(csv_path)
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ConfigurationError(f"workers must be a positive integer, got {workers!r}")
    if timeout is not None and not (isinstance(timeout, (int, float)) and math.isfinite(timeout)
                                    and timeout > 0):
        raise ConfigurationError(f"timeout must be a positive number of seconds, got {timeout!r}")
    if not scheduler:
        # Its imports run on another core while this process reads and resolves the rows.
        start_fork_server(report)
    table = read_batch_csv(csv_path)
    out = check_output_folder(Path(out_dir) if out_dir is not None
                              else Path("reports") / csv_path.stem)
    workers = workers or os.cpu_count() or 1
    with _exclusive(out):
        _remove_leftovers(out)
        state = _BatchState(table, out, dict(csv=str(csv_path.resolve()), started=now(),
                                             versions=None, workers=workers,
                                             scheduler=scheduler, timeout=timeout, rerun=rerun))
        jobs = []
        for outcome, job in plan_rows(table.rows, csv_path, out, rerun, tuple(allow_modules)):
            if outcome is not None:
                state.record(outcome)
            else:
                jobs.append(job)
        # Looked up once the planning has imported fmpy and scipy, which then say their own
        # versions: fewer lookups in the installed metadata (about 6 ms each) before the rows.
        state.meta["versions"] = versions()
        # Rows draw their own report page as they finish (in parallel), unless a timeout could
        # then kill a row that has finished its run.
        for job in jobs:
            job.payload["draw_page"] = report and timeout is None and not scheduler
        state.write()
        progress = _Progress(len(table.rows), state)
        # SIGTERM (a scheduler's stop, `kill`) ends the batch like Ctrl-C: rows still running
        # are killed, the index says what is done.
        old_term = None
        if threading.current_thread() is threading.main_thread():
            old_term = signal.signal(signal.SIGTERM, signal.default_int_handler)
        if scheduler:
            outcomes = _run_dask(jobs, scheduler, workers, timeout)
        else:
            outcomes = _run_local(jobs, workers, timeout, report)
        try:
            for k, outcome in enumerate(outcomes):
                state.add(outcome)
                progress.update(outcome)
                if k == 0 and report and scheduler:
                    _import_report_meanwhile()
        except KeyboardInterrupt:
            state.write()  # the full index of what is done and what is pending
            raise Interrupted(f"batch interrupted: {len(state.outcomes)} of {len(table.rows)} "
                             f"rows done ({state.counts['ok']} ok), the rest not run; results "
                             f"in {str(out)!r}; to resume, run the same command again "
                             "(finished rows are not recomputed)") from None
        except BaseException:
            state.write()
            raise
        finally:
            outcomes.close()  # on Ctrl-C: kill the rows still running
            progress.close()
            if old_term is not None:
                signal.signal(signal.SIGTERM, old_term)
        state.finished = now()
        state.write()
        if state.write_error is not None:
            raise _unwritten_summary(out, state)
    result = BatchResult(out_dir=out, rows=state.outcomes_in_order(), summary_path=out /
                         "summary.csv")
    if report:
        result.report_path = _write_report(out, in_pool=not scheduler)
        result.report_failed = result.report_path is None and _report_available()
    _print_final(result)
    return result


# --- planning: resolve, hash, skip -------------------------------------------------------------


class _Progress:
    """tqdm bar on stderr (shown on a terminal only) with ok/failed counts and ETA."""

    def __init__(self, total: int, state: _BatchState):
        from tqdm import tqdm
        self.bar = tqdm(total=total, unit="row", file=sys.stderr, disable=None,
                        dynamic_ncols=True, desc="cosim batch")
        self.ok = 0
        self.bad = 0
        for outcome in state.outcomes.values():
            self.update(outcome)

    def update(self, outcome: RowOutcome) -> None:
        if outcome.status in COMPLETE:
            self.ok += 1
        else:
            self.bad += 1
        self.bar.set_postfix(ok=self.ok, failed=self.bad, refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def _print_final(result: BatchResult) -> None:
    bad = [r for r in result.rows if r.status != "ok"]
    for r in bad[:20]:
        print(f"cosim batch: {r.status}: {r.error}", file=sys.stderr)
    if len(bad) > 20:
        print(f"cosim batch: ... and {len(bad) - 20} more (see {result.summary_path})",
              file=sys.stderr)
    print(f"cosim batch: {result.summary()}", file=sys.stderr)
    if result.report_path is not None:
        print(f"cosim batch: report: {result.report_path}", file=sys.stderr)


def _report_available() -> bool:
    try:
        from cosim.report import write_report  # noqa: F401
    except ImportError:
        return False
    return True


def _import_report_meanwhile() -> None:
    """Import the report's modules in a background thread while the rows run on a Dask
    cluster (this process only waits on them then): the index after the last row would
    otherwise begin with these imports, matplotlib and Jinja2 among them (about 0.6 s of CPU).
    An import that fails is reported by the report step itself. (A local batch writes its
    report in a process forked from its fork server, which has them loaded.)"""
    def load():
        with contextlib.suppress(Exception):
            import cosim.report.pages  # noqa: F401

    threading.Thread(target=load, name="cosim-report-import", daemon=True).start()


def _write_report(out: Path, in_pool: bool) -> Path | None:
    """Write the batch's report, in a process forked from the local pool's fork server if
    ``in_pool`` (:func:`cosim.batch.local.call_in_pool`); None if it could not be written."""
    try:
        from cosim.report import write_report
    except ImportError:
        return None
    try:
        return Path(call_in_pool(write_report, out) if in_pool else write_report(out))
    except Exception as exc:  # the rows are written; a report bug must not hide them
        text = getattr(exc, "strerror", None) or exc
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        print(f"cosim: error: the report could not be written: "
              f"{getattr(exc, 'kind', type(exc).__name__)}: "
              f"{text}{where}; the rows' results are in {str(out)!r}", file=sys.stderr)
        return None


@contextlib.contextmanager
def _exclusive(out: Path):
    """Hold an exclusive lock on ``out`` so two batches never write the same folder (the lock
    dies with its process, so a killed batch does not block its rerun)."""
    import fcntl
    fd = os.open(out / ".batch.lock", os.O_CREAT | os.O_RDWR, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigurationError(f"another cosim batch is writing to {str(out)!r}") from None
        yield
    finally:
        os.close(fd)


def _remove_leftovers(out: Path) -> None:
    """Remove work folders and temp files that a killed batch left behind."""
    for folder in [out] + [p for p in out.iterdir() if p.is_dir() and not p.is_symlink()]:
        for p in folder.iterdir():
            if p.name.startswith(PARTIAL_PREFIX) and p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            elif p.name.startswith(".") and TEMP_MARK in p.name and p.is_file():
                p.unlink(missing_ok=True)
