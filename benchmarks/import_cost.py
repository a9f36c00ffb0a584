"""What the workbench's processes import before they work, and what the typed resolved scenario
(pydantic) adds to it.

    python benchmarks/import_cost.py [--runs 9]
    python benchmarks/import_cost.py --runs 7 --against /path/to/other/checkout

Without ``--against``: each run imports ``cosim.scenario.resolve`` (what a ``cosim run`` or
batch parent loads to resolve a scenario) and ``cosim.batch.warm_row`` (what a row process
loads before its job) in a fresh interpreter under ``python -X importtime``, and reads from the
same import tree the total, the cumulative time of ``cosim.resolved`` (pydantic, the submodules
it imports lazily and building the models) and of the ``pydantic`` package itself. The parts
are paired with their own run's total, so the shares hold under other load on the machine; the
medians over the runs are printed.

With ``--against``: the process paths below, each timed in a fresh interpreter (wall clock
inside the interpreter, from its first import to the end of the path), alternately with this
checkout and the other one on ``PYTHONPATH`` (one warm-up run each first: bytecode and the
built compiled loop are per checkout), and for each path the medians, the median
of the per-pair ratios (this / other) and the heavy modules each checkout loaded on it:

- ``batch parent``: ``cosim.batch.run`` imported, ``scenarios/paper.csv`` read and every row
  planned (resolved, hashed) into an empty folder, as ``cosim batch`` does before its rows start
  (:func:`cosim.batch.plan.plan_rows`; row by row in a checkout from before it);
- ``cosim run parent``: ``cosim run scenarios/amb_liftoff_pid.toml`` up to where it starts its
  child (the scenario resolved, the output folder checked);
- ``fork server``: what the local pool's fork server preloads for every row (without the
  report pages, :mod:`cosim.report.warm`), as the server does it
  (:func:`cosim.batch.preload.preload` of :func:`~cosim.batch.preload.server_modules`): the
  simulator, the row's modules and the compiled loop (``cosim.batch.warm_loop``; a
  ``cosim run`` child loads the same before its job), the workbench's slave and metric
  modules, the CLI;
- ``installer``: ``cosim.batch.worker`` alone, as the batch process, a ``cosim run`` parent and a
  Dask worker import it to install a row's files.

Nothing is asserted: this is a measurement.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

_LINE = re.compile(r"import time:\s+\d+ \|\s+(\d+) \|\s*(\S+)")
ROOT = Path(__file__).resolve().parents[1]

#: Modules a path is checked for (loaded or not), heaviest first.
HEAVY = ("pandas", "pyarrow.parquet", "pydantic", "numba", "scipy.linalg", "numpy.f2py",
         "matplotlib", "lxml.etree", "fmpy.fmi2", "cosim.master.execution")

_PLAN = """
import tempfile
from pathlib import Path
from cosim.batch import run  # noqa: F401  (what `cosim batch` imports before planning)
from cosim.batch import plan
from cosim.batch.csv import read_batch_csv
csv = Path.cwd() / "scenarios" / "paper.csv"  # the checkout's own batch
out = Path(tempfile.mkdtemp())
rows = read_batch_csv(csv).rows
if hasattr(plan, "plan_rows"):   # as cosim batch plans them (rows sharing their reads)
    planned = [job for _, job in plan.plan_rows(rows, csv, out, False, ())]
else:   # a checkout from before plan_rows: row by row
    planned = [plan._plan(row, csv, out, False, ())[1] for row in rows]
assert all(job is not None for job in planned), "a row of the paper batch failed to plan"
"""

_RUN_PARENT = """
import tempfile
import cosim.isolation


class Started(BaseException):
    pass


def started(*args, **kwargs):
    raise Started


cosim.isolation.run_in_child = started  # stop where the child would start
import cosim.cli
try:
    cosim.cli.main(["run", "scenarios/amb_liftoff_pid.toml", "--out", tempfile.mkdtemp()])
except Started:
    pass
"""

PATHS = {
    "batch parent": _PLAN,
    "cosim run parent": _RUN_PARENT,
    "fork server": "import cosim.rows_ignore_ctrl_c\n"
                   "from cosim.batch.preload import preload, server_modules\n"
                   "preload({'modules': server_modules(False)})",
    "installer": "import cosim.batch.worker",
}

_PROBE = """
import json, sys, time
t0 = time.perf_counter()
{body}
print(json.dumps([time.perf_counter() - t0, [m for m in {heavy!r} if m in sys.modules]]))
"""


def cumulative_us(module: str) -> dict[str, int]:
    """Cumulative import time (us) of each module imported by ``import module`` in a fresh
    interpreter (the first line a module appears on: where it was first imported)."""
    done = subprocess.run([sys.executable, "-X", "importtime", "-c", f"import {module}"],
                          capture_output=True, text=True, check=True)
    out: dict[str, int] = {}
    for line in done.stderr.splitlines():
        m = _LINE.match(line)
        if m:
            out.setdefault(m.group(2), int(m.group(1)))
    return out


def pydantic_share(runs: int) -> None:
    """The typed resolved scenario's part of the two imports that load it."""
    for module in ("cosim.scenario.resolve", "cosim.batch.warm_row"):
        rows = []
        for _ in range(runs):
            c = cumulative_us(module)
            rows.append((c[module], c.get("cosim.resolved", 0), c.get("pydantic", 0)))
        total, resolved, pyd = (statistics.median(r[i] for r in rows) / 1e3 for i in range(3))
        share = statistics.median(r[1] / r[0] for r in rows)
        print(f"import {module}: {total:.0f} ms; cosim.resolved {resolved:.0f} ms "
              f"({share:.0%} of each run's total); the pydantic package alone {pyd:.0f} ms "
              f"(medians of {runs} runs)")


def probe(body: str, checkout: Path) -> tuple[float, list[str]]:
    """Seconds the path took in a fresh interpreter importing ``checkout``; the heavy modules
    it loaded."""
    env = dict(os.environ, PYTHONPATH=str(checkout))
    done = subprocess.run([sys.executable, "-c", _PROBE.format(body=body, heavy=HEAVY)],
                          capture_output=True, text=True, env=env, cwd=str(checkout))
    if done.returncode != 0:
        raise SystemExit(f"{checkout}: {done.stderr.strip().splitlines()[-1]}")
    seconds, loaded = json.loads(done.stdout.strip().splitlines()[-1])
    return seconds, loaded


def paired(runs: int, other: Path) -> None:
    """Each path with this checkout against ``other``, alternating, in one run."""
    here = ROOT
    print(f"paths timed with {here} (this) against {other} (other), {runs} alternating runs "
          f"after one warm-up each; ratio = median of this/other per pair")
    for name, body in PATHS.items():
        probe(body, here)
        probe(body, other)
        mine, theirs = [], []
        for i in range(runs):
            first, second = (here, other) if i % 2 == 0 else (other, here)
            a = probe(body, first)
            b = probe(body, second)
            (mine, theirs)[0 if first == here else 1].append(a)
            (mine, theirs)[0 if second == here else 1].append(b)
        ratio = statistics.median(m[0] / t[0] for m, t in zip(mine, theirs))
        print(f"{name}: this {statistics.median(m[0] for m in mine):.3f} s, other "
              f"{statistics.median(t[0] for t in theirs):.3f} s, ratio {ratio:.2f}")
        print(f"    this loads:  {', '.join(mine[-1][1]) or '-'}")
        print(f"    other loads: {', '.join(theirs[-1][1]) or '-'}")


def main(argv=None) -> None:
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("--runs", type=int, default=9)
    args.add_argument("--against", type=Path, default=None,
                      help="another checkout of the workbench to pair each path against")
    ns = args.parse_args(argv)
    if ns.against is None:
        pydantic_share(ns.runs)
    else:
        paired(ns.runs, ns.against.resolve())
    print("command: python benchmarks/import_cost.py " + " ".join(argv or sys.argv[1:]))


if __name__ == "__main__":
    main()
