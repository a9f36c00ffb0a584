"""What each process of the workbench imports before it works, read from ``sys.modules`` of a
fresh interpreter (no clock; ``benchmarks/import_cost.py`` measures the time):

- the batch process plans ``scenarios/paper.csv`` (reads the CSV, resolves and hashes every row)
  without pandas, pyarrow, the time loop, numba or scipy.linalg: they cost it 0.4 s before the
  first row could start, and the rows load them in their own processes;
- a process that only installs a row's files (the batch process, a ``cosim run`` parent, a Dask
  worker) imports ``cosim.batch.worker`` without what a row loads before its job, and a ``cosim
  run`` parent starts its child without having loaded it either;
- a row process (what the fork server loads: :mod:`cosim.batch.warm_loop`, the row's modules and
  the compiled loop, and the paper's controllers and metric modules) has the simulator and the
  compiled loop loaded, but not scipy.linalg and the numpy.f2py that scipy's array-API layer
  drags in (about 0.19 s): no row of the paper solves a design there.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The modules of a run (the recorder's tables, the time loop) and the heavy libraries no
#: planning step uses.
SIMULATOR = ("pandas", "pyarrow", "cosim.master.execution", "cosim.master.observers",
             "cosim.master.native_loop", "numba", "scipy.linalg", "numpy.f2py", "matplotlib")


def _loaded(code: str, names, cwd: Path = ROOT) -> list[str]:
    """Which of ``names`` a fresh interpreter has imported after running ``code``."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps([n for n in {list(names)!r} " \
            f"if n in sys.modules]))\n"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          cwd=str(cwd), timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_batch_process_plans_the_paper_batch_without_the_simulator(tmp_path):
    code = f"""
from pathlib import Path
from cosim.batch import run  # noqa: F401  (what `cosim batch` imports before planning)
from cosim.batch.csv import read_batch_csv
from cosim.batch.plan import plan_rows
csv = Path("scenarios/paper.csv").absolute()
rows = read_batch_csv(csv).rows
planned = [job for _, job in plan_rows(rows, csv, Path({str(tmp_path)!r}), False, ())]
assert len(rows) >= 60 and all(job is not None and job.payload["row_hash"] for job in planned)
"""
    # Planning did resolve the rows (the typed scenario, the controllers' classes) ...
    assert _loaded(code, ("pydantic", "cosim.scenario.resolve", "cosim.controllers.vssvs")) \
        == ["pydantic", "cosim.scenario.resolve", "cosim.controllers.vssvs"]
    # ... and loaded nothing of what only running them needs.
    assert _loaded(code, SIMULATOR) == []


def test_installing_a_rows_files_does_not_load_what_a_row_needs():
    code = "import cosim.batch.worker, cosim.batch.state, cosim.batch.local, cosim.batch.dask"
    assert _loaded(code, ("pydantic", "fmpy", "lxml.etree", "cosim.scenario.run", "cosim.resolved")
                   + SIMULATOR) == []


def test_cosim_run_starts_its_child_before_loading_what_the_child_runs(tmp_path):
    code = f"""
import cosim.isolation


class Started(BaseException):
    pass


def started(*args, **kwargs):
    raise Started


cosim.isolation.run_in_child = started  # stop where the child would start
import cosim.cli
try:
    cosim.cli.main(["run", "scenarios/amb_liftoff_pid.toml", "--out", {str(tmp_path)!r}])
except Started:
    pass
else:
    raise SystemExit("cosim run did not reach its child")
"""
    assert _loaded(code, ("pyarrow.parquet", "lxml.etree", "cosim.master.execution",
                          "cosim.master.native_loop", "numba", "scipy.linalg", "numpy.f2py",
                          "matplotlib")) == []


def test_a_row_process_has_the_simulator_loaded_but_not_scipy_linalg():
    modules = ["cosim.batch.warm_loop", "cosim.controllers.pid", "cosim.controllers.vssvs",
               "cosim.controllers.zero_power", "cosim.controllers.excitation",
               "cosim.controllers.five_axis", "cosim.sources.track", "cosim.metrics.maglev",
               "cosim.metrics.runup", "cosim.sensitivity"]
    code = "import " + ", ".join(modules)
    needed = ("cosim.scenario.run", "cosim.master.execution", "pandas", "pyarrow.parquet",
              "fmpy.fmi2", "pydantic", "cosim.master.native_loop", "cosim.controllers.kernels")
    assert _loaded(code, needed) == list(needed)
    assert _loaded(code, ("scipy.linalg", "numpy.f2py", "matplotlib", "numba")) == []
