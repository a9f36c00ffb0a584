"""The fixed cost of one run: set-up and finish (run.json ``timings``) of the two headline
scenarios, this tree against another checkout, alternating in one run.

    python benchmarks/setup_finish.py [--against /path/to/other/checkout] [--repeat 7]
                                      [--cold]

Each repeat runs ``cosim run scenarios/<name>.toml --no-report`` once with this tree and once
with the other (``PYTHONPATH`` set to each), so the two see the same load on a shared machine;
the table gives the smallest set-up and finish of each (the least disturbed) and their
median, with the ratios of both.
``--cold`` removes this tree's caches before every run of it (the shared extractions and kept
modelDescriptions under ``COSIM_EXTRACT_DIR``, the solved designs under
``COSIM_DESIGN_CACHE_DIR``; both pointed at a temporary folder), which is what the first run
after a rebuilt FMU or an edited design input pays. Then the set-up and finish of the same
scenarios in one process (``cosim.scenario.run_resolved``): the first run and the best of the
next runs. Nothing is asserted: this is a measurement.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("amb_liftoff_vssvs", "amb_5000rpm_pid")
IN_PROCESS = """
import json, sys, time
from cosim.scenario import load_scenario, run_resolved
out = []
for name in sys.argv[1:]:
    resolved = load_scenario(f"scenarios/{name}.toml").resolved
    runs = [run_resolved(resolved, None).run["timings"] for _ in range(4)]
    out.append({"name": name, "first": runs[0], "next": runs[1:]})
print(json.dumps(out))
"""


def child_run(tree: Path, name: str, env: dict) -> dict:
    """run.json ``timings`` of ``cosim run`` of scenario ``name`` with the code of ``tree``."""
    with tempfile.TemporaryDirectory() as tmp:
        done = subprocess.run([sys.executable, "-m", "cosim.cli", "run", f"scenarios/{name}.toml",
                               "--out", tmp, "--no-report"], cwd=tree, capture_output=True,
                              text=True, env=dict(env, PYTHONPATH=str(tree)))
        if done.returncode != 0:
            raise SystemExit(f"{tree}: cosim run {name} failed: {done.stderr[-400:]}")
        return json.loads((Path(tmp) / "run.json").read_text())["timings"]


def _ms(values: list[float]) -> str:
    """Smallest and median of ``values`` (s) in ms."""
    return f"{min(values) * 1e3:.2f} (median {statistics.median(values) * 1e3:.2f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", required=True,
                    help="another checkout of cosim to pair with (e.g. `git worktree add "
                         "../before <commit>`)")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--cold", action="store_true", help="empty this tree's caches before each run")
    a = ap.parse_args()
    other = Path(a.against).resolve()
    caches = Path(tempfile.mkdtemp(prefix="cosim-bench-caches-"))
    env = dict(os.environ, COSIM_EXTRACT_DIR=str(caches / "fmus"),
               COSIM_DESIGN_CACHE_DIR=str(caches / "design"))
    print(f"cosim run ... --no-report, {a.repeat} alternating pairs, this tree ({ROOT}) against "
          f"{other}; caches {'emptied before each run' if a.cold else 'kept'}; ms, smallest "
          "(median); the ratio of the smallest (of the medians)")
    print("| scenario | part | other | this | this/other |\n|---|---|---|---|---|")
    try:
        for name in SCENARIOS:
            seen: dict = {"this": {}, "other": {}}
            for _ in range(a.repeat):
                for label, tree in (("other", other), ("this", ROOT)):
                    if a.cold and label == "this":
                        shutil.rmtree(caches, ignore_errors=True)
                    t = child_run(tree, name, env)
                    parts = {f"{k}: {p}": v for k in ("setup_parts", "finish_parts")
                             for p, v in t.pop(k, {}).items()}
                    t["setup + finish"] = t["setup"] + t["finish"]
                    for k, v in {**t, **parts}.items():
                        if isinstance(v, (int, float)):
                            seen[label].setdefault(k, []).append(v)
            for part in ("setup", "finish", "setup + finish", "stepping", "imports"):
                o, n = seen["other"].get(part), seen["this"].get(part)
                if o is None or n is None:
                    continue
                print(f"| {name} | {part} | {_ms(o)} | {_ms(n)} | x{min(n) / min(o):.2f} "
                      f"(median x{statistics.median(n) / statistics.median(o):.2f}) |")
            for part in sorted(k for k in seen["this"] if "_parts" in k or ": " in k):
                o, n = seen["other"].get(part), seen["this"][part]
                ratio = f"x{min(n) / min(o):.2f}" if o else "-"
                print(f"| {name} | {part} | {_ms(o) if o else '-'} | {_ms(n)} | {ratio} |")
        done = subprocess.run([sys.executable, "-c", IN_PROCESS, *SCENARIOS], cwd=ROOT, env=dict(
            env, PYTHONPATH=str(ROOT)), capture_output=True, text=True, check=True)
        print("\nin one process (cosim.scenario.run_resolved, no run folder), this tree; ms")
        print("| scenario | first run: setup + finish | next runs (best): setup + finish |\n"
              "|---|---|---|")
        for r in json.loads(done.stdout):
            first = r["first"]
            nxt = min(r["next"], key=lambda t: t["setup"] + t["finish"])
            print(f"| {r['name']} | {first['setup'] * 1e3:.2f} + {first['finish'] * 1e3:.2f} | "
                  f"{nxt['setup'] * 1e3:.2f} + {nxt['finish'] * 1e3:.2f} |")
    finally:
        shutil.rmtree(caches, ignore_errors=True)


if __name__ == "__main__":
    main()
