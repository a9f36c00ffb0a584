"""Throughput of ``cosim batch`` on the local process pool: 2 workers against 1.

    python benchmarks/batch_throughput.py [--rows 8] [--repeat 3] [--scenario PATH]
                                          [--set KEY=VALUE]...

Runs the same batch of identical CPU-bound rows (``rerun``, no report) with ``workers=1`` and
``workers=2``, alternating, ``--repeat`` times each; prints the best wall time of each (the
least disturbed by other load), rows per second and their ratio, and the load average before. On an
idle 2-core machine the ideal ratio is 2; the shortfall is process start-up, the parent's
planning and result writing, and whatever else runs on the machine. The default rows are the toy
oscillator of the tests with many integration substeps (pure-Python CPU load); pass
``--scenario`` (and overrides) to time a real experiment instead.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import io
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# Row processes import the toy slaves as tests.fixtures.toy.
sys.path.insert(0, str(ROOT))
os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in os.environ.get(
    "PYTHONPATH", "").split(os.pathsep) if p])

from cosim.batch import run_batch  # noqa: E402

TOY = ROOT / "tests" / "fixtures" / "oscillator.toml"
TOY_OVERRIDES = {"plant.substeps": "400", "experiment.stop_time": "1.5 s"}


def write_batch(folder: Path, scenario: Path, overrides: dict, rows: int) -> Path:
    path = folder / "throughput.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["run_id", "scenario", *overrides])
        for i in range(rows):
            w.writerow([f"row{i:03d}", str(scenario.resolve()), *overrides.values()])
    return path


def timed(csv_path: Path, out: Path, workers: int) -> float:
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(io.StringIO()):  # the batch's own count lines
        result = run_batch(csv_path, out_dir=out, workers=workers, rerun=True, report=False)
    wall = time.perf_counter() - t0
    if not result.all_ok:
        raise SystemExit(f"benchmark rows failed: {[r.error for r in result.rows if r.error]}")
    return wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rows", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scenario", type=Path, default=None)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = ap.parse_args(argv)
    scenario = a.scenario or TOY
    overrides = dict(TOY_OVERRIDES) if a.scenario is None else {}
    for kv in a.set:
        key, sep, value = kv.partition("=")
        if not sep or not key:
            ap.error(f"--set {kv!r}: expected KEY=VALUE")
        overrides[key] = value
    with tempfile.TemporaryDirectory(prefix="cosim-bench-") as tmp:
        tmp = Path(tmp)
        csv_path = write_batch(tmp, scenario, overrides, a.rows)
        timed(csv_path, tmp / "warmup", 2)  # fork server start, FMU builds, file caches
        load = os.getloadavg()[0]
        one, two = float("inf"), float("inf")
        for _ in range(a.repeat):
            one = min(one, timed(csv_path, tmp / "w1", 1))
            two = min(two, timed(csv_path, tmp / "w2", 2))
    print(f"scenario: {scenario} {overrides}  rows: {a.rows}  cores: {os.cpu_count()}  "
          f"load average before: {load:.2f}  best of {a.repeat}")
    print(f"1 worker : {one:7.2f} s  {a.rows / one:6.2f} rows/s")
    print(f"2 workers: {two:7.2f} s  {a.rows / two:6.2f} rows/s")
    print(f"throughput ratio 2 workers / 1 worker: {one / two:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
