"""The local pool's fork server (cosim.batch.preload): started before the batch reads its rows,
loading the workbench's own modules and nothing that can kill it; the report written in a
process forked from it; the rows started longest first.

Timing is never asserted: what is checked is the order of events (the server exists when the
first row is planned, before the simulator is imported) and what each process has loaded.
"""
from __future__ import annotations

import csv
import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from cosim.batch import preload
from cosim.batch.local import FailedInPool, call_in_pool, row_cost
from cosim.batch.state import _Job

ROOT = Path(__file__).parent.parent
OSCILLATOR = ROOT / "tests" / "fixtures" / "oscillator.toml"
LIFTOFF = ROOT / "scenarios" / "amb_liftoff_pid.toml"


def write_csv(path: Path, rows: list[list[str]]) -> Path:
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    return path


def fresh_python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    """``code`` in a new interpreter (the fork server of this test process may be running)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get(
        "PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=300)


def test_the_server_loads_the_workbench_modules_whatever_the_rows():
    """The preload does not depend on the rows (it starts before they are read): the
    simulator, the compiled loop, every controller, source and metric module of the
    workbench, the CLI, and the report machinery only for a batch that writes a report."""
    plain, with_report = preload.server_modules(False), preload.server_modules(True)
    assert plain[:2] == ["cosim.batch.worker", "cosim.batch.warm_loop"]
    for name in ("cosim.controllers.zero_power", "cosim.controllers.vssvs",
                 "cosim.controllers.pid", "cosim.controllers.excitation",
                 "cosim.sources.track", "cosim.metrics.maglev", "cosim.sensitivity",
                 "cosim.cli"):
        assert name in plain, name
    assert "cosim.report.warm" not in plain and with_report == plain + ["cosim.report.warm"]
    missing = [n for n in with_report if importlib.util.find_spec(n) is None]
    assert not missing, "names that are no module"


def test_a_failing_entry_is_left_to_its_row():
    """A module that raises on import must not stop the fork server (every row would fail):
    the rest is still loaded."""
    code = ("import sys, json, os; os.environ['%s'] = json.dumps({'modules': "
            "['cosim.no_such_module', 'this is not a module', 'tests.fixtures.broken_import', "
            "'colorsys']}); import cosim.batch.preload; "
            "print('colorsys' in sys.modules)" % preload.ENV)
    done = fresh_python(code, ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"


def test_the_server_imports_without_collections_and_leaves_the_collector_on_and_frozen():
    """The preload runs with the cyclic collector off (the collections its allocations would
    trigger walk everything imported so far again); afterwards the collector is on for the
    rows, with what was imported frozen so that their first collection does not walk it."""
    code = """
        import gc, json
        collections = []
        gc.callbacks.append(lambda phase, info: phase == "start" and collections.append(1))
        from cosim.batch.preload import collector_off, preload
        before = len(collections)
        preload({"modules": ["cosim.batch.worker", "cosim.batch.warm_row"]})
        during = len(collections) - before
        after = [gc.isenabled(), gc.get_freeze_count() > 50_000]
        with collector_off():
            with collector_off():
                pass
            inner = gc.isenabled()
        print(json.dumps([during, after, inner, gc.isenabled()]))
    """
    done = fresh_python(code, ROOT)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1]) == [0, [True, True], False, True]


def test_the_row_modules_ask_git_for_the_revision_meanwhile_and_wait_for_it():
    """cosim.batch.warm_row asks git in a thread while it imports: when its import returns,
    the thread is done and the rows' cached revision is the one git gives now."""
    code = """
        import json, threading
        import cosim.batch.warm_row
        from cosim.provenance import source_revision
        alive = [t.name for t in threading.enumerate() if t is not threading.main_thread()]
        cached = source_revision.cache_info().currsize
        print(json.dumps([alive, cached, source_revision() == source_revision.__wrapped__()]))
    """
    done = fresh_python(code, ROOT)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1]) == [[], 1, True]


def test_a_server_without_the_report_machinery_is_replaced_when_a_report_is_wanted():
    done = fresh_python("""
        import os
        from cosim.batch.preload import ENV, start_fork_server
        first = start_fork_server(False)
        again = start_fork_server(False)
        report = start_fork_server(True)
        plain = start_fork_server(False)  # the report's server has every module: kept
        try:
            os.kill(first, 0)
            first_alive = True
        except ProcessLookupError:
            first_alive = False
        os.kill(report, 0)
        print(first == again, report != first, plain == report, first_alive, ENV in os.environ)
        """, ROOT)
    assert done.returncode == 0, done.stderr
    # The old server has exited (waited for), the environment variable is the server's only.
    assert done.stdout.split() == ["True", "True", "True", "False", "False"]


PROBE = """
    import json, os, sys
    import multiprocessing.forkserver as fs
    seen = {}
    real = fs.ensure_running
    def ensure_running():
        seen.setdefault("started", {m: m in sys.modules for m in
                                    ("cosim.batch.worker", "pandas", "cosim.batch.run")})
        real()
    fs.ensure_running = ensure_running
    {call}
    seen["server_after"] = fs._forkserver._forkserver_pid
    seen["report_modules_here"] = [m for m in ("matplotlib", "jinja2") if m in sys.modules]
    print(json.dumps(seen))
"""

#: Records the fork server's pid when the first row is planned, and checks it is alive.
AT_FIRST_PLAN = """import cosim.batch.plan as plan, cosim.batch.run as run
    real_plan = plan._plan
    def planned(*args, **kwargs):
        if "at_first_plan" not in seen:
            seen["at_first_plan"] = pid = fs._forkserver._forkserver_pid
            os.kill(pid, 0)  # ProcessLookupError if it is not running
        return real_plan(*args, **kwargs)
    plan._plan = planned
    """


def _probe(call: str, tmp_path: Path) -> dict:
    done = fresh_python(PROBE.replace("{call}", call), tmp_path)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_the_cli_starts_the_fork_server_before_its_imports_and_the_planning(tmp_path):
    """`cosim batch` starts the rows' fork server first thing, before it imports the simulator
    (pandas, cosim.batch.worker), so the server's imports run while the batch process imports
    and plans; the server exists when the first row is planned, and the rows ran on it."""
    write_csv(tmp_path / "b.csv", [["run_id", "scenario", "experiment.stop_time"],
                                   ["a", str(LIFTOFF), "20 ms"],
                                   ["b", str(LIFTOFF), "30 ms"]])
    seen = _probe("from cosim.cli import main\n"
                  "    assert main(['batch', 'b.csv', '--out', 'out', '--workers', '2']) == 0",
                  tmp_path)
    # Nothing of the simulator is imported yet (planning needs it): the server came first.
    assert seen["started"] == {"cosim.batch.worker": False, "pandas": False,
                               "cosim.batch.run": False}
    # The report is written, and this process never imported the report machinery.
    assert seen["report_modules_here"] == []
    index = (tmp_path / "out" / "index.html").read_text()
    assert 'href="a/index.html"' in index and 'href="b/index.html"' in index
    for run_id in "ab":
        assert json.loads((tmp_path / "out" / run_id / "run.json").read_text())["status"] == "ok"


@pytest.mark.slow
def test_run_batch_starts_the_fork_server_before_reading_the_rows(tmp_path):
    write_csv(tmp_path / "b.csv", [["run_id", "scenario", "plant.x0"],
                                   ["a", str(OSCILLATOR), ""], ["b", str(OSCILLATOR), "2 mm"]])
    seen = _probe(AT_FIRST_PLAN + "assert run.run_batch('b.csv', out_dir='out', workers=2, "
                  "report=False).all_ok", tmp_path)
    assert seen["at_first_plan"] is not None and seen["at_first_plan"] == seen["server_after"]


@pytest.mark.slow
def test_a_report_that_cannot_be_written_is_reported_across_the_process(tmp_path, capsys):
    """The report's process fails (index.html is a folder): the batch names the error and
    the file, its rows stay done, and the result says the report failed."""
    from cosim.batch import run_batch
    csv_path = write_csv(tmp_path / "b.csv", [["run_id", "scenario", "experiment.stop_time"],
                                              ["a", str(LIFTOFF), "20 ms"]])
    out = tmp_path / "out"
    (out / "index.html").mkdir(parents=True)
    result = run_batch(csv_path, out_dir=out, workers=1)
    assert result.all_ok and result.report_path is None and result.report_failed
    err = capsys.readouterr().err
    line = next(ln for ln in err.splitlines() if "report could not be written" in ln)
    assert "IsADirectoryError" in line and "index.html" in line, line


@pytest.mark.slow
def test_call_in_pool_returns_raises_and_survives_a_crash():
    preload.start_fork_server(False)
    from tests.fixtures import pool_probe
    assert call_in_pool(pool_probe.loaded, ["cosim.batch.worker", "cosim.controllers.pid",
                                            "cosim.report.warm"])[:2] == [
        "cosim.batch.worker", "cosim.controllers.pid"]
    with pytest.raises(FailedInPool) as failed:
        call_in_pool(pool_probe.fail, "/full/disk/index.html")
    assert (failed.value.kind, failed.value.strerror, failed.value.filename) == (
        "OSError", "No space left on device", "/full/disk/index.html")
    with pytest.raises(RuntimeError, match="SIGABRT"):
        call_in_pool(pool_probe.die)


@pytest.mark.slow
def test_a_user_module_that_raises_at_import_fails_only_its_row(tmp_path):
    from cosim.batch import run_batch
    csv_path = write_csv(tmp_path / "b.csv", [
        ["run_id", "scenario", "slaves.controller.python"],
        ["good1", str(OSCILLATOR), ""],
        ["broken", str(OSCILLATOR), "tests.fixtures.broken_import:PD"],
        ["good2", str(OSCILLATOR), ""]])
    result = run_batch(csv_path, out_dir=tmp_path / "out", workers=2, report=False,
                       allow_modules=["tests.fixtures"])
    status = {r.run_id: r for r in result.rows}
    assert status["good1"].status == status["good2"].status == "ok"
    assert status["broken"].status == "failed"
    assert "row 'broken' (line 3)" in status["broken"].error
    assert "KeyError" in status["broken"].error and "broken_import.py" in status["broken"].error


def _job(resolved) -> _Job:
    return _Job(row=None, row_dir=None, payload={"resolved": resolved})


def test_rows_are_ranked_by_steps_with_sensitivity_runs_and_unknown_rows_first():
    def resolved(stop, step, kind="stiffness", start=0.0):
        return {"experiment": {"start": start, "stop_time": stop, "step": step},
                "facts": {"experiment": kind}}
    track = _job(resolved(9.0, 1e-4, "track"))             # 90,000 steps
    sensitivity = _job(resolved(1.3, 1e-4, "sensitivity"))  # 13,000 steps and a spectrum
    fig2 = _job(resolved(2.0, 1e-3))                        # 2,000 steps
    late = _job(resolved(2.0, 1e-3, start=1.5))             # 500 steps
    deferred = _job(None)                                   # resolved in its own process
    ranked = sorted([fig2, late, track, sensitivity, deferred], key=row_cost, reverse=True)
    assert ranked == [deferred, sensitivity, track, fig2, late]
    assert row_cost(_job({"experiment": {"stop_time": 1.0, "step": 0}})) == (False, 0.0)


@pytest.mark.slow
def test_longest_rows_start_first_and_the_summary_keeps_csv_order(tmp_path, monkeypatch):
    """On one worker the rows finish in the order they start: the longest first (by their
    steps), while summary.csv, batch.json and the result list them as the CSV does."""
    from cosim.batch import run_batch
    from cosim.batch.state import _BatchState
    order = []
    real_add = _BatchState.add
    monkeypatch.setattr(_BatchState, "add",
                        lambda self, outcome: (order.append(outcome.run_id),
                                               real_add(self, outcome))[-1])
    rows = [["short", "10 ms"], ["long", "40 ms"], ["mid", "20 ms"], ["mid2", "20 ms"]]
    csv_path = write_csv(tmp_path / "b.csv", [["run_id", "scenario", "experiment.stop_time"]]
                         + [[r, str(LIFTOFF), t] for r, t in rows])
    out = tmp_path / "out"
    result = run_batch(csv_path, out_dir=out, workers=1, report=False)
    assert result.all_ok
    assert order == ["long", "mid", "mid2", "short"]  # equal estimates keep CSV order
    with open(out / "summary.csv", newline="") as f:
        assert [r["run_id"] for r in csv.DictReader(f)] == [r for r, _ in rows]
    assert [r["run_id"] for r in json.loads((out / "batch.json").read_text())["rows"]] == \
        [r for r, _ in rows]
    assert [r.run_id for r in result.rows] == [r for r, _ in rows]


@pytest.mark.slow
def test_the_index_files_are_flushed_to_disk_at_the_start_and_the_end_only(tmp_path,
                                                                           monkeypatch):
    """While rows run, summary.csv and batch.json are replaced atomically without fsync (resume
    reads the rows' run.json, and a rerun rewrites both): this process's fsyncs do not grow
    with the rows. Each file is whole and current when the batch ends."""
    from cosim.batch import run_batch
    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real_fsync(fd))[-1])
    counts = {}
    for n in (1, 4):
        csv_path = write_csv(tmp_path / f"b{n}.csv",
                             [["run_id", "scenario", "experiment.stop_time"]]
                             + [[f"r{i}", str(LIFTOFF), f"{10 + i} ms"] for i in range(n)])
        synced.clear()
        result = run_batch(csv_path, out_dir=tmp_path / f"out{n}", workers=2, report=False)
        assert result.all_ok
        counts[n] = len(synced)
        batch = json.loads((tmp_path / f"out{n}" / "batch.json").read_text())
        assert batch["counts"]["ok"] == n and batch["pending"] == [] and batch["finished"]
        with open(tmp_path / f"out{n}" / "summary.csv", newline="") as f:
            assert [r["status"] for r in csv.DictReader(f)] == ["ok"] * n
    # The output folder's check, and summary.csv and batch.json at the start and the end.
    assert counts[1] == counts[4], counts
    assert not list(tmp_path.rglob(".*.tmp-*")), "temporary files left behind"


def test_the_rows_run_the_batch_process_workbench_whatever_its_folder_holds(tmp_path):
    """A batch started in a folder that holds another ``cosim`` package (a second checkout, a
    user's folder of that name) runs its rows on the workbench the batch process imported: the
    fork server is a ``python -c`` process, whose path begins with its current folder. The
    batch process runs from a script elsewhere, as the ``cosim`` console script does."""
    decoy = tmp_path / "cosim"
    decoy.mkdir()
    (decoy / "__init__.py").write_text(
        "from pathlib import Path\n"
        "Path(__file__).with_name('imported').write_text('yes')\n"
        "raise ImportError('the cosim package of the batch folder')\n")
    write_csv(tmp_path / "b.csv", [["run_id", "scenario"], ["a", str(OSCILLATOR)]])
    script = tmp_path / "bin" / "batch.py"
    script.parent.mkdir()
    script.write_text("import sys\nfrom cosim.cli import main\nif __name__ == '__main__':\n"
                      "    sys.exit(main(['batch', 'b.csv', '--out', 'out', '--workers', '1', "
                      "'--no-report']))\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get(
        "PYTHONPATH", "")]))
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert json.loads((tmp_path / "out" / "a" / "run.json").read_text())["status"] == "ok"
    assert not (decoy / "imported").exists()
