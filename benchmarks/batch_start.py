"""The serial start of a local batch: how long ``cosim batch scenarios/paper.csv --workers 2
--no-report`` takes before its first row can run, and which of its two processes sets it.

    python benchmarks/batch_start.py [--runs 10] [--against /path/to/other/checkout]

Each run is a fresh interpreter that runs the batch command in-process, stopped as soon as the
first row is handed to the local pool. It reports, in seconds from the interpreter's first
line: ``planned``, when the batch process asks for its first row (its imports, the CSV and
the planning of every row done), and ``preloaded``, when the fork server has imported what
every row needs (a module of this script's, appended to the server's list, notes the time).
The first row runs at the later of the two, ``first row``. With ``--against`` the runs
alternate between this checkout and the other one (each with its own ``PYTHONPATH``), and the
median of the per-pair ratios of ``first row`` (this / other) is printed; best and median of
each figure, as the load on the machine drifts.

Nothing is asserted: this is a measurement.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The module the fork server imports last: it writes the time its preload ended.
_MARKER = """import os, time
with open(os.environ["BATCH_START_MARK"], "a") as f:
    f.write(f"{time.time()}\\n")
"""

#: One run: the batch command in-process, stopped at its first row.
_RUN = """
import json, os, sys, tempfile, time
t0 = time.time()


class Started(BaseException):
    pass


def main():
    import multiprocessing.process as mpp
    seen = {}
    start = mpp.BaseProcess.start

    def first_row(self):
        seen["planned"] = time.time() - t0
        start(self)
        raise Started

    mpp.BaseProcess.start = first_row
    import cosim.batch.preload as preload
    listed = preload.server_modules
    preload.server_modules = lambda report: listed(report) + ["batch_start_marker"]
    import cosim.cli
    try:
        cosim.cli.main(["batch", "scenarios/paper.csv", "--out", tempfile.mkdtemp(),
                        "--workers", "2", "--rerun", "--no-report"])
    except Started:
        pass
    mark = os.environ["BATCH_START_MARK"]
    for _ in range(1000):   # the server may still be importing
        if os.path.exists(mark) and open(mark).read().strip():
            break
        time.sleep(0.01)
    seen["preloaded"] = float(open(mark).read().split()[0]) - t0
    seen["first row"] = max(seen["planned"], seen["preloaded"])
    print(json.dumps(seen))


if __name__ == "__main__":
    main()
"""

FIGURES = ("planned", "preloaded", "first row")


def one_run(checkout: Path, folder: Path) -> dict[str, float]:
    """The figures of one batch start with ``checkout`` on the path (``folder`` holds the
    script and the marker module)."""
    mark = folder / "mark.txt"
    mark.unlink(missing_ok=True)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(checkout), str(folder)]),
               BATCH_START_MARK=str(mark))
    done = subprocess.run([sys.executable, str(folder / "batch_start_run.py")], cwd=checkout,
                          env=env, capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        raise SystemExit(f"{checkout}: {done.stderr.strip().splitlines()[-1]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("--runs", type=int, default=10)
    args.add_argument("--against", type=Path, default=None,
                      help="another checkout of the workbench to alternate with")
    ns = args.parse_args(argv)
    checkouts = [ROOT] + ([ns.against.resolve()] if ns.against else [])
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "batch_start_marker.py").write_text(_MARKER)
        (folder / "batch_start_run.py").write_text(_RUN)
        for checkout in checkouts:   # a warm-up each: bytecode, built FMUs, compiled loop
            one_run(checkout, folder)
        runs: dict[Path, list[dict]] = {c: [] for c in checkouts}
        for i in range(ns.runs):
            for checkout in (checkouts if i % 2 == 0 else checkouts[::-1]):
                runs[checkout].append(one_run(checkout, folder))
    for checkout, rows in runs.items():
        label = "this" if checkout == ROOT else "other"
        print(f"{label} ({checkout}), {len(rows)} runs:")
        for figure in FIGURES:
            values = [r[figure] for r in rows]
            print(f"    {figure}: best {min(values):.3f} s, median "
                  f"{statistics.median(values):.3f} s")
    if ns.against:
        mine, theirs = runs[ROOT], runs[checkouts[1]]
        ratio = statistics.median(m["first row"] / t["first row"] for m, t in zip(mine, theirs))
        print(f"first row, this / other: {ratio:.2f} (median of the per-pair ratios)")
    print("command: python benchmarks/batch_start.py " + " ".join(argv or sys.argv[1:]))


if __name__ == "__main__":
    main()
