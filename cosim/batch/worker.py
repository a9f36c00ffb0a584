"""Running one batch row in an isolated process, and installing its results atomically.

Both executors of :mod:`cosim.batch` end here:

- the local pool starts one process per row (``run_local_row``) that runs the resolved scenario
  into a hidden work folder inside the row folder and installs the files into the row folder;
- a Dask task (``run_remote_row``) starts ``python -m cosim.batch.worker WORKDIR`` as a
  subprocess on the worker, with a per-row timeout, and returns the files' bytes to the client,
  which installs them (the workers need no shared disk).

A row folder is complete when it holds a ``run.json``: installing removes the old ``run.json``
first, replaces every other file atomically (temp file in the same folder + ``os.replace``) and
writes ``run.json`` last (docs/design.md section 12).
"""
from __future__ import annotations

import contextlib
import ctypes
import faulthandler
import gc
import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

from cosim.errors import CosimError
from cosim.results import TEMP_MARK, dumps, now, versions
from cosim.results import write_bytes_atomic as write_atomic

#: Hidden names inside a row folder: work folders of running rows and temp files of writers.
PARTIAL_PREFIX = ".partial-"
CRASH_LOG = ".crash.log"
RUN_JSON = "run.json"


def is_result_file(name: str) -> bool:
    """Files of a run folder that belong to the result (not hidden work or temp files)."""
    return not name.startswith(".") and TEMP_MARK not in name


def install_row(row_dir: Path, files: dict[str, Path | bytes], run_json: dict) -> bytes:
    """Install a row's result files into ``row_dir``, ``run.json`` last (its bytes returned).

    ``files`` maps file names to a path (moved with ``os.replace``, same file system) or bytes
    (written atomically). Result files of an earlier run that the new run did not produce are
    removed, so the folder never mixes two runs.
    """
    row_dir.mkdir(parents=True, exist_ok=True)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(row_dir / RUN_JSON)
    for name, content in files.items():
        if name == RUN_JSON or not is_result_file(name) or "/" in name or "\\" in name:
            continue
        if isinstance(content, bytes):
            write_atomic(row_dir / name, content)
        else:
            os.replace(content, row_dir / name)
    for old in row_dir.iterdir():
        if old.is_file() and is_result_file(old.name) and old.name not in files \
                and old.name != RUN_JSON:
            old.unlink()
    text = dumps(run_json)
    write_atomic(row_dir / RUN_JSON, text)
    return text


def result_files(work_dir: Path) -> dict[str, Path]:
    """Result files a scenario run left in ``work_dir`` (without run.json)."""
    return {p.name: p for p in sorted(work_dir.iterdir())
            if p.is_file() and is_result_file(p.name) and p.name != RUN_JSON}


def execute_row(job: dict, work_dir: Path) -> dict | None:
    """The run.json of the row ``job`` run into ``work_dir`` (:func:`run_row`)."""
    return run_row(job, work_dir)[0]


def run_row(job: dict, work_dir: Path):
    """Run the resolved scenario of ``job`` into ``work_dir`` (all files but run.json);
    ``(run_json, result)``: the row's run.json, for the caller to write, and the scenario's
    :class:`cosim.scenario.model.RunResult` (None if the run raised or never started).

    ``job`` holds ``run_id``, ``label`` (how messages name the row), ``resolved`` (the scenario
    as plain data, or None with ``deferred``: resolve it here, see ``cosim.batch.plan._plan``),
    ``scenario_path``, ``overrides``, ``row_hash``, ``csv``, ``line``. A failure (an exception,
    even ``SystemExit`` from a module's import, or a run ended ``failed``) gives status
    ``failed``, the reason prefixed by the row's label; this does not raise. The run.json is
    None for a deferred row found already done (same hash as ``previous_hash``)."""
    started = now()
    t0 = time.perf_counter()
    error = None
    if job.get("resolved") is None and job.get("deferred") is not None:
        try:
            from cosim.batch.plan import resolve_deferred
            resolved, row_hash = resolve_deferred(job)
        except CosimError as exc:
            return finish_run_json(job, {}, "failed", _labelled(job, str(exc)), 0.0,
                                   started), None
        except (Exception, SystemExit) as exc:  # a module's import must cost only its row
            return finish_run_json(job, {}, "failed", _labelled(
                job, f"resolving the scenario failed: {_describe(exc)}"), 0.0, started), None
        if not job.get("rerun") and row_hash == job.get("previous_hash"):
            return None, None
        job.update(resolved=resolved, row_hash=row_hash)
    result = None
    try:
        from cosim.scenario import run_resolved
        prepare = None
        if job.get("isolated"):
            from cosim.isolation import instrument

            def prepare(ex):
                instrument(ex, work_dir)
        # No run.json here to read back: the row's is written once, when it is installed.
        result = run_resolved(job["resolved"], work_dir, scenario_path=job["scenario_path"],
                              overrides=job["overrides"], run_id=job["run_id"],
                              prepare=prepare, run_json=False)
    except CosimError as exc:
        error = str(exc)
    except (Exception, SystemExit) as exc:  # a bug in a user's slave must cost only its row
        error = _describe(exc)
    duration = time.perf_counter() - t0
    run_json = result.run if result is not None and isinstance(result.run, dict) else {}
    if error is None and run_json.get("status") not in (None, "ok", "stopped"):
        error = run_json.get("error") or f"scenario run ended with status {run_json['status']!r}"
    status = "failed" if error is not None else \
        "stopped" if run_json.get("status") == "stopped" else "ok"
    return finish_run_json(job, run_json, status,
                           None if error is None else _labelled(job, error),
                           run_json.get("duration", duration) if error is None else duration,
                           started), result


def _labelled(job: dict, error: str) -> str:
    return error if error.startswith(job["label"]) else f"{job['label']}: {error}"


def _describe(exc: BaseException) -> str:
    """``Type: message (at file:line in function)`` of an exception from a user's code."""
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" (at {frames[-1].filename}:{frames[-1].lineno} in {frames[-1].name})" \
        if frames else ""
    return f"{type(exc).__name__}: {exc}{where}"


def finish_run_json(job: dict, run_json: dict, status: str, error: str | None,
                    duration: float, started: str | None = None) -> dict:
    """The row's run.json: the scenario's own run.json (if any) with the batch's fields set."""
    out = dict(run_json)
    out.update({
        "run_id": job["run_id"],
        "status": status,
        "error": error,
        "duration": float(duration),
        "scenario_path": job["scenario_path"],
        "overrides": job["overrides"],
    })
    if job.get("csv") is not None:  # a batch row, not a single `cosim run`
        out.update(row_hash=job["row_hash"], batch={"csv": job["csv"], "line": job["line"]})
    # The client's resolved scenario, not a worker's copy with FMUs at temporary paths.
    if job.get("resolved") is not None:
        out["scenario"] = job["resolved"]
    out.setdefault("scenario", None)
    out.setdefault("fmus", {})
    out.setdefault("versions", versions())
    out.setdefault("started", started or now())
    out.setdefault("seed", None)
    out.setdefault("events", [])
    return out


def die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies, so that the row subprocess of a
    Dask worker that was killed does not run on unseen (no-op elsewhere)."""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() == 1:  # the parent died before prctl took effect
            os._exit(1)


def _exit_when_batch_dies() -> None:
    """Kill this row process when the batch process that started it dies (even by SIGKILL),
    so that no orphan finishes a row behind the back of the rerun. The row's parent is the fork
    server, which lives on while rows hold its pipe, so PR_SET_PDEATHSIG alone is not enough;
    the multiprocessing parent sentinel becomes ready when the batch process is gone."""
    import multiprocessing
    import threading
    from multiprocessing.connection import wait

    parent = multiprocessing.parent_process()
    if parent is None or parent.sentinel is None:
        return

    def watch():
        wait([parent.sentinel])
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name="cosim-batch-watch", daemon=True).start()


def _freeze_imports() -> None:
    """Keep what the row process has imported (pandas, scipy, pydantic: about 90,000 objects
    that live as long as the process) out of the garbage collector's reach, so a full
    collection during the run does not walk them: one cost about 30 ms of a 0.3 s liftoff's
    finish in a `cosim run` child; in a row forked from the fork server it would also copy
    the server's pages it writes to (a sensitivity row: 51,000 page faults -> 40,000)."""
    gc.freeze()


def run_local_row(job: dict, row_dir: str) -> None:
    """Process target of the local pool: run the row, install it into ``row_dir``, draw its
    page."""
    _freeze_imports()
    _exit_when_batch_dies()
    row_dir = Path(row_dir).absolute()
    work_dir = row_dir / f"{PARTIAL_PREFIX}{os.getpid()}"
    work_dir.mkdir(parents=True, exist_ok=True)
    _work_in(work_dir)
    job = dict(job, isolated=True)  # spool the recorder: a crash keeps the rows so far
    run_text = files = None
    with open(work_dir / CRASH_LOG, "w") as crash:
        faulthandler.enable(crash, all_threads=False)
        run_json, result = run_row(job, work_dir)
        if run_json is not None:
            files = result_files(work_dir)
            run_text = install_row(row_dir, files, run_json)
    os.chdir(row_dir)
    shutil.rmtree(work_dir, ignore_errors=True)
    if job.get("draw_page"):
        draw_run_page(row_dir, run_text, result, files)


def draw_run_page(row_dir: Path, run_text: bytes | None = None, result=None, files=None):
    """Draw the row's page here, in parallel with the other rows (the report at the end then
    writes only the index), from what this process has just installed (``run_text``, ``result``,
    ``files``: :meth:`cosim.report.data.WrittenRun.of`) or else the files. A failure here
    costs only the page (the report draws it then)."""
    try:
        from cosim.report import write_run_page
        from cosim.report.data import WrittenRun
        written = None if run_text is None or result is None else \
            WrittenRun.of(run_text, result, files)
        write_run_page(row_dir, written=written)
    except Exception:  # a page this row could not draw, the report at the end draws
        pass


def _work_in(folder: Path) -> None:
    """Make ``folder`` the current folder of this row process (what a user's module writes
    "here" lands in the row's work folder, removed afterwards), keeping imports that relied on
    the old current folder working."""
    here = os.getcwd()
    sys.path[:] = [here if p in ("", ".") else p for p in sys.path]
    scratch = folder / ".cwd"  # hidden: nothing in it is taken for a result file
    scratch.mkdir(exist_ok=True)
    os.chdir(scratch)


def crash_message(exitcode: int | None, log: str, who: str = "the row's process") -> str:
    """Why ``who`` ended without a result: the signal and the Python frame it died in."""
    if exitcode is not None and exitcode < 0:
        try:
            what = f"signal {signal.Signals(-exitcode).name}"
        except ValueError:
            what = f"signal {-exitcode}"
    else:
        what = f"exit code {exitcode}"
    where = ""
    frames = [ln.strip() for ln in log.splitlines() if ln.strip().startswith("File ")]
    if frames:
        # faulthandler lists the most recent call first; three frames reach from a library
        # call (ctypes, an FMU wrapper) back to the user's slave.
        where = "; Python stack at the crash (innermost first): " + " <- ".join(frames[:3])
    return f"{who} died with {what} before finishing{where}"


def _read_text(path: Path, limit: int = 20000) -> str:
    try:
        with open(path, "rb") as f:
            return f.read(limit).decode(errors="replace")
    except OSError:
        return ""


def partial_crash_log(work_dir: Path) -> str:
    """The faulthandler output a crashed local row left in its work folder."""
    return _read_text(work_dir / CRASH_LOG)


def run_remote_row(job: dict, fmu_blobs: dict[str, bytes], timeout: float | None) -> dict:
    """Dask task: run one row in a subprocess on this worker; the row's files and run.json.

    ``fmu_blobs`` maps each FMU path of the client's resolved scenario to the FMU's bytes; they
    are written to a temporary folder here and the scenario is pointed at the copies. Returns
    ``{"run_json": dict, "files": {name: bytes}}``; never raises for a failing, crashing or
    hanging row (the subprocess is killed after ``timeout`` seconds).
    """
    started = now()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="cosim-row-") as tmp:
        tmp = Path(tmp)
        local = {}
        for i, (path, blob) in enumerate(sorted(fmu_blobs.items())):
            copy = tmp / "fmus" / str(i) / Path(path).name
            copy.parent.mkdir(parents=True)
            copy.write_bytes(blob)
            local[path] = str(copy)
        worker_job = dict(job, resolved=_replace_strings(job["resolved"], local))
        work_dir = tmp / "run"
        work_dir.mkdir()
        env = dict(os.environ)
        # The subprocess must import what this worker imports (cosim, users' slave modules).
        env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
        status, returncode, stderr = _run_subprocess(worker_job, work_dir, env, timeout)
        if status == "timeout":
            return {"run_json": finish_run_json(
                job, {}, "timeout", f"{job['label']}: did not finish within the timeout of "
                f"{timeout:g} s; its process was killed", time.perf_counter() - t0, started),
                "files": {}}
        answer = work_dir / ".run.json"
        if returncode != 0 or not answer.is_file():
            return {"run_json": finish_run_json(
                job, {}, "failed", f"{job['label']}: {crash_message(returncode, stderr)}",
                time.perf_counter() - t0, started), "files": {}}
        run_json = json.loads(answer.read_text())
        if run_json.get("skipped"):
            return {"skipped": True}
        if job["resolved"] is not None:
            run_json["scenario"] = job["resolved"]
        for entry in (run_json.get("fmus") or {}).values():
            if isinstance(entry, dict) and entry.get("path") in local.values():
                entry["path"] = next(k for k, v in local.items() if v == entry["path"])
        files = {name: p.read_bytes() for name, p in result_files(work_dir).items()}
        return {"run_json": run_json, "files": files}


#: Longest start-up (s) of a Dask row's subprocess (Python and the simulator's imports) that is
#: not charged to the row: its timeout counts from when the subprocess reports ready, or from
#: this limit if it never does.
STARTUP_LIMIT = 300.0
_READY = b"R"


def start_row_process(job: dict, work_dir: Path, env: dict, err) -> subprocess.Popen:
    """Start ``python -m cosim.batch.worker work_dir`` with ``job`` on its stdin and its stderr
    to the open file ``err``; it writes one byte to its stdout when its imports are done."""
    proc = subprocess.Popen([sys.executable, "-m", "cosim.batch.worker", str(work_dir)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err, env=env)
    try:
        proc.stdin.write(json.dumps(job).encode())
        proc.stdin.close()
    except BrokenPipeError:
        pass  # it died at start; its exit code and stderr say why
    return proc


def _run_subprocess(job: dict, work_dir: Path, env: dict, timeout: float | None):
    """Run ``python -m cosim.batch.worker`` on ``job``; ``(status, returncode, stderr)`` with
    status ``done`` or ``timeout``. The timeout starts when the subprocess reports that its
    imports are done, so a loaded worker's slow interpreter start is not charged to the row."""
    import select

    err_path = work_dir.parent / "stderr.txt"
    with open(err_path, "wb") as err:
        proc = start_row_process(job, work_dir, env, err)
        try:
            ready, _, _ = select.select([proc.stdout], [], [], STARTUP_LIMIT)
            if ready:
                proc.stdout.read(1)
            proc.wait(timeout=timeout)
            status = "done"
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            status = "timeout"
        finally:
            proc.stdout.close()
    return status, proc.returncode, _read_text(err_path)


def _replace_strings(obj, mapping: dict[str, str]):
    if isinstance(obj, str):
        return mapping.get(obj, obj)
    if isinstance(obj, dict):
        return {k: _replace_strings(v, mapping) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_replace_strings(v, mapping) for v in obj]
    return obj


def _stop_once_on(*signals) -> None:
    """The first of ``signals`` stops the simulation like Ctrl-C (the master keeps the data so
    far); later ones are ignored, so that writing the results is never interrupted."""
    def stop(signum, frame):
        for s in signals:
            signal.signal(s, signal.SIG_IGN)
        raise KeyboardInterrupt
    for s in signals:
        signal.signal(s, stop)


def _import_slave_modules(job: dict) -> float:
    """Import the workbench's own Python slave modules that ``job`` names (``cosim.*``: a
    controller module pulls in scipy through its design, about 0.2 s) with the process's
    other imports, as the fork server of the local pool does, so that a row's ``duration``
    spans the same work on every executor. Returns the seconds spent (run.json
    ``timings.imports``, not part of ``duration``); a module that fails to import is left to
    the run, which reports it."""
    t0 = time.perf_counter()
    slaves = ((job.get("resolved") or {}).get("slaves") or {}).values()
    for spec in slaves:
        name = spec.get("python") if isinstance(spec, dict) else None
        if isinstance(name, str) and name.startswith("cosim."):
            with contextlib.suppress(Exception, SystemExit):
                importlib.import_module(name.split(":")[0])
    return time.perf_counter() - t0


def warm_compiled_loop() -> float:
    """Load the compiled time loop and the controllers' kernels (:mod:`cosim.master.compiled`,
    compiled first on a new machine) before a row's duration, as its slave modules are; the
    seconds it took (run.json ``timings.jit``). Without a C compiler the runs take the Python
    loop and say so in run.json ``loop``."""
    t0 = time.perf_counter()
    if os.environ.get("COSIM_LOOP", "").strip().lower() == "python":
        return 0.0
    with contextlib.suppress(Exception):
        from cosim.master.compiled import warm
        warm()
        importlib.import_module("cosim.controllers.kernels")
    return time.perf_counter() - t0


def _subprocess_main(work_dir: str) -> int:
    """``python -m cosim.batch.worker WORKDIR``: job JSON on stdin, results in WORKDIR."""
    from cosim.batch import warm_row  # noqa: F401  (the simulator loaded, as in a pool's rows)
    die_with_parent()
    faulthandler.enable(sys.stderr, all_threads=False)
    _stop_once_on(signal.SIGINT, signal.SIGTERM)
    job = json.loads(sys.stdin.buffer.read())
    imports = _import_slave_modules(job)
    jit = warm_compiled_loop()
    _freeze_imports()
    sys.stdout.buffer.write(_READY)  # imports done: the row's timeout starts now
    sys.stdout.buffer.flush()
    # What a slave prints goes to stderr instead of filling the pipe and blocking the row; the
    # pipe itself carries the answer of a `cosim run` child (no disk needed: a full disk must
    # not lose what was computed).
    answer_fd = os.dup(1)
    os.dup2(2, 1)
    work_dir = Path(work_dir).absolute()
    if job.get("deferred") is not None:
        _work_in(work_dir)
    run_json = execute_row(job, work_dir)
    if run_json is None:
        run_json = {"skipped": True}
    elif isinstance(run_json.get("timings"), dict):
        run_json["timings"]["imports"] = imports
        run_json["timings"]["jit"] = jit
    if job.get("isolated"):
        with os.fdopen(answer_fd, "wb") as answer:
            answer.write(dumps(run_json))
    else:
        os.close(answer_fd)
        write_atomic(work_dir / ".run.json", dumps(run_json))
    return 0


if __name__ == "__main__":
    sys.exit(_subprocess_main(sys.argv[1]))
