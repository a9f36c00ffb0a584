"""Every speed figure of the workbench in one table, each with the command that reproduces it.

    python benchmarks/speed.py [--quick] [--skip batch,plant,...]

Sections (each a function below, each printed with its goal and its command):

- ``master``: the master against its peers on a cheap closed loop (toy 1-DOF plant FMU and a PD,
  recording on): fmpy's hand loop, fmpy's FMU container, OSP libcosim, a C loop
  (``benchmarks/master_overhead.py``); goal: the master at most 0.8x of the hand loop;
- ``plant``: the amb3dof plant per step (``benchmarks/plant_speed.py``, when present);
- ``e2e``: real-time factor of ``amb_5000rpm_pid`` and ``amb_liftoff_vssvs`` (simulated seconds
  per second of run.json ``duration``; goal at least 20), with the compiled time loop and with
  the Python loop (``COSIM_LOOP=python``) alternating in one run;
- ``controllers``: the decentralised PID and the VSSVS controller alone, per sample (goal at most
  2 us);
- ``memory``: peak memory added by recording 10 signals at 10 kHz for 10 s (goal at most 50 MB);
- ``batch``: ``cosim batch scenarios/paper.csv`` on 1 and 2 workers without the report, and on 2
  with it (goals: 2 workers at least 1.8x one, at most 10 s with the report).

Times are the best of alternating repeats (the least disturbed by other load on the machine);
ratios within a section come from one run. Nothing is asserted: this is a measurement.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
# Subprocesses (cosim run, batch rows) import this checkout.
os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in os.environ.get(
    "PYTHONPATH", "").split(os.pathsep) if p])

ROWS: list[tuple[str, str, str, str]] = []   # figure, measured, goal, command


def row(figure: str, measured: str, goal: str, command: str) -> None:
    ROWS.append((figure, measured, goal, command))
    print(f"  {figure}: {measured}  (goal {goal})", flush=True)


# -- master ---------------------------------------------------------------------------------

def master(quick: bool) -> None:
    from benchmarks.master_overhead import measure

    steps, repeat = (5000, 2) if quick else (20000, 5)
    cmd = f"python benchmarks/master_overhead.py --steps {steps} --repeat {repeat}"
    best = measure(steps, repeat)
    hand = best["hand loop"]
    for name, seconds in best.items():
        goal = "<= 0.8x" if name == "cosim" else "-"
        row(f"cheap loop, {name}", f"{seconds * 1e6:.2f} us/step, x{seconds / hand:.2f} of the "
            "hand loop", goal, cmd)
    try:
        from benchmarks.master_overhead import instructions
        counts = {name: instructions(name, 1000 if quick else 4000) for name in ("hand", "cosim")}
        row("cheap loop, instructions per step (callgrind)", f"cosim {counts['cosim']:.0f}, "
            f"hand loop {counts['hand']:.0f}: x{counts['cosim'] / counts['hand']:.2f}",
            "<= 0.8x", "python benchmarks/master_overhead.py --callgrind")
    except (RuntimeError, OSError) as exc:
        row("cheap loop, instructions per step (callgrind)", f"not measured: {exc}", "-", "-")
    floor = best["C loop"]
    row("cheap loop, master overhead above the C loop",
        f"{(best['cosim'] - floor) * 1e6:.2f} us/step (hand loop: {(hand - floor) * 1e6:.2f})",
        "-", cmd)


# -- plant ----------------------------------------------------------------------------------

def plant(quick: bool) -> None:
    """The plant figures of ``benchmarks/plant_speed.py`` (the reference build of the plant
    sources before the speed work against this tree, in one run), one row per case."""
    args = ["benchmarks/plant_speed.py", "--no-callgrind", "--repeat", "1" if quick else "3"]
    done = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=ROOT)
    cmd = "python " + " ".join(args)
    if done.returncode != 0:
        row("plant per step", f"failed: {done.stderr.strip()[-200:]}", "-", cmd)
        return
    cases = ("liftoff", "5000rpm", "maglev_step", "maglev_track")
    times, _, counters = done.stdout.partition("diagnostic counters")
    for line in counters.splitlines():
        cells = line.split()
        if len(cells) == 8 and cells[0] in cases and cells[1] == "new":
            row(f"plant {cells[0]} work per step", f"{cells[2]} right-hand sides, {cells[3]} "
                f"substeps, {cells[4]} rejected, {cells[6]} circuit iterations", "-", cmd)
    for line in times.splitlines():
        cells = line.split()
        if len(cells) >= 8 and cells[0] in cases:
            py_ref, py_new, py_x, c_ref, c_new, c_x = cells[1:7]
            goal = ">= 30x cheaper" if cells[0] in ("liftoff", "5000rpm") else "same treatment"
            row(f"plant {cells[0]} per step", f"fmpy loop {py_ref} -> {py_new} us (x{py_x}); "
                f"C loop {c_ref} -> {c_new} us (x{c_x}); trajectory deviation {cells[-1]}",
                goal, cmd)


# -- end to end -----------------------------------------------------------------------------

def _cosim_run(name: str, loop: str) -> dict | str:
    """run.json of ``cosim run scenarios/<name>.toml`` in a child process with the compiled
    time loop (``loop="compiled"``, the default) or the Python loop (``COSIM_LOOP=python``);
    the tail of stderr if it failed."""
    env = dict(os.environ)
    env.pop("COSIM_LOOP", None)
    if loop == "python":
        env["COSIM_LOOP"] = "python"
    with tempfile.TemporaryDirectory() as tmp:
        done = subprocess.run([sys.executable, "-m", "cosim.cli", "run",
                               f"scenarios/{name}.toml", "--out", tmp, "--no-report"],
                              capture_output=True, text=True, cwd=ROOT, env=env)
        if done.returncode != 0:
            return done.stderr[-200:]
        return json.loads((Path(tmp) / "run.json").read_text())


def end_to_end(quick: bool) -> None:
    """Real-time factor of the two headline scenarios as ``cosim run`` (a child process), on
    run.json's ``duration`` and each of its ``timings``, with the compiled time loop and with
    the Python loop (``COSIM_LOOP=python``) alternating in one run (paired); then each loop
    per step in process, alternating, and the Python loop split by stage."""
    loops = ("python", "compiled")
    cost = jit_cost()
    row("loading the compiled loop and kernels in a fresh process (timings.jit)",
        f"{cost['cached'] * 1e3:.0f} ms from the cache; {cost['empty cache']:.2f} s with an "
        "empty cache (the first run on a machine compiles the C)", "-",
        "python benchmarks/speed.py --only e2e")
    for name in ("amb_5000rpm_pid", "amb_liftoff_vssvs"):
        cmd = f"cosim run scenarios/{name}.toml --no-report"
        best: dict = {}
        failed = None
        for _ in range(2 if quick else 4):
            for loop in loops:
                run = _cosim_run(name, loop)
                if isinstance(run, str):
                    failed = run
                    break
                if loop not in best or run["duration"] < best[loop]["duration"]:
                    best[loop] = run
            if failed:
                break
        if failed:
            row(f"{name} real-time factor", f"failed: {failed}", ">= 20", cmd)
            continue
        exp = best["compiled"]["scenario"]["experiment"]
        simulated = best["compiled"]["end_time"] - exp["start"]
        steps = round(simulated / exp["step"])
        factor = {loop: simulated / best[loop]["duration"] for loop in loops}
        row(f"{name} real-time factor (run.json duration)",
            f"{factor['compiled']:.2f}x with the compiled loop ({simulated:g} s in "
            f"{best['compiled']['duration']:.3f} s; run.json loop = "
            f"{best['compiled'].get('loop')!r}) against {factor['python']:.2f}x with the Python "
            f"loop ({best['python']['duration']:.3f} s): "
            f"x{factor['compiled'] / factor['python']:.2f}",
            ">= 20x", cmd + " [COSIM_LOOP=python]")
        for loop in loops:
            tm = best[loop]["timings"]
            parts = ", ".join(f"{k} {tm[k] * 1e3:.1f} ms (x{simulated / tm[k]:.1f})"
                              for k in ("setup", "stepping", "finish") if tm[k] > 0)
            row(f"{name} duration by part, {loop} loop (real-time factor of each)",
                f"{parts}; stepping {tm['stepping'] / steps * 1e6:.2f} us/step; before the "
                f"duration, the child imported its slave modules in "
                f"{tm.get('imports', 0) * 1e3:.0f} ms and loaded the compiled loop in "
                f"{tm.get('jit', 0) * 1e3:.0f} ms", "-", cmd + " (run.json timings)")
            sp, fp = tm.get("setup_parts", {}), tm.get("finish_parts", {})
            if sp and fp:
                row(f"{name} fixed cost per run, {loop} loop: set-up + finish",
                    f"{(tm['setup'] + tm['finish']) * 1e3:.1f} ms (set-up: " + ", ".join(
                        f"{k} {v * 1e3:.2f}" for k, v in sp.items()) + "; finish: " + ", ".join(
                        f"{k} {v * 1e3:.2f}" for k, v in fp.items()) + " ms)", "<= 5 ms",
                    cmd + " (run.json timings); paired: python benchmarks/setup_finish.py")
        per_step = loop_per_step(name, repeat=2 if quick else 5)
        row(f"{name} time loop per step, in process, alternating",
            f"compiled {per_step['compiled'] * 1e6:.2f} us, Python {per_step['python'] * 1e6:.2f}"
            f" us: x{per_step['python'] / per_step['compiled']:.2f}", "1.5-2.5 us",
            "python benchmarks/speed.py --only e2e")
        split = stage_split(name, repeat=1 if quick else 3)
        row(f"{name} Python time loop by stage (in process, timed around each stage)",
            ", ".join(f"{k} {v * 1e6:.2f} us" for k, v in split.items()) + " per step", "-",
            "python benchmarks/speed.py --only e2e")


_JIT_PROBE = """
import time
import cosim.controllers.pid, cosim.controllers.vssvs, cosim.scenario.run
t0 = time.perf_counter()
from cosim.batch.worker import warm_compiled_loop
warm_compiled_loop()
print(time.perf_counter() - t0)
"""


def jit_cost() -> dict:
    """Seconds a fresh process spends loading the compiled loop and the controllers' kernels
    (``timings.jit``): from the cache of built libraries, and with an empty cache (a first run
    on a new machine, which compiles them)."""
    out = {}
    with tempfile.TemporaryDirectory() as empty:
        for label, extra in (("cached", {}), ("empty cache", {"COSIM_CACHE_DIR": empty})):
            env = {**os.environ, **extra}
            env.pop("COSIM_LOOP", None)
            done = subprocess.run([sys.executable, "-c", _JIT_PROBE], capture_output=True,
                                  text=True, cwd=ROOT, env=env)
            out[label] = float(done.stdout.split()[-1]) if done.returncode == 0 else float("nan")
    return out


def loop_per_step(name: str, repeat: int = 5) -> dict:
    """Seconds per base step of the scenario's time loop (``Result.wall_time``), compiled and
    Python alternating in this process; best of ``repeat`` each."""
    from cosim.scenario import load_scenario
    from cosim.scenario.build import build_execution

    scenario = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    exp = scenario.resolved["experiment"]
    steps = round((exp["stop_time"] - exp["start"]) / exp["step"])
    best = {"compiled": float("inf"), "python": float("inf")}
    saved = os.environ.pop("COSIM_LOOP", None)
    try:
        for _ in range(repeat):
            for loop in best:
                if loop == "python":
                    os.environ["COSIM_LOOP"] = "python"
                result = build_execution(scenario.resolved).run(until=exp["stop_time"])
                os.environ.pop("COSIM_LOOP", None)
                assert result.loop.startswith(loop), result.loop
                best[loop] = min(best[loop], result.wall_time / steps)
    finally:
        if saved is not None:
            os.environ["COSIM_LOOP"] = saved
    return best


def stage_split(name: str, repeat: int = 3) -> dict:
    """Seconds per base step of each stage of the scenario's time loop and of the rest (the
    master's own loop: events, finiteness check, recording), in process: every stage's step
    function timed with ``perf_counter`` (the timer's own cost, about 0.1 us a call, lands in
    the stages). Best of ``repeat`` runs."""
    from cosim.master import stepping
    from cosim.scenario import load_scenario
    from cosim.scenario.build import build_execution

    scenario = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    exp = scenario.resolved["experiment"]
    steps = round((exp["stop_time"] - exp["start"]) / exp["step"])
    original = stepping.Stage.make_step
    spent: dict = {}
    clock = time.perf_counter

    def timed_make_step(stage, with_inputs):
        step = original(stage, with_inputs)
        spent.setdefault(stage.name, 0.0)

        def timed(t):
            start = clock()
            step(t)
            spent[stage.name] += clock() - start
        return timed

    best = None
    stepping.Stage.make_step = timed_make_step
    saved = os.environ.get("COSIM_LOOP")
    os.environ["COSIM_LOOP"] = "python"   # the stages are the Python loop's
    try:
        for _ in range(repeat):
            spent.clear()
            result = build_execution(scenario.resolved).run(until=exp["stop_time"])
            split = {f"{k} stage": v / steps for k, v in spent.items()}
            split["master's own"] = result.wall_time / steps - sum(split.values())
            split["whole loop"] = result.wall_time / steps
            if best is None or split["whole loop"] < best["whole loop"]:
                best = split
    finally:
        stepping.Stage.make_step = original
        if saved is None:
            os.environ.pop("COSIM_LOOP", None)
        else:
            os.environ["COSIM_LOOP"] = saved
    return best


# -- controllers ----------------------------------------------------------------------------

def controller_cost(cls, samples: int = 1000, bursts: int = 60) -> float:
    """Seconds per sample of ``cls`` stepped alone at 10 kHz on a recorded three-axis orbit:
    best burst of the loop with ``step`` minus best burst of the same loop without it."""
    import numpy as np

    c = cls()
    c.name = "bench"
    c.instantiate(0.0, {})
    n = samples * bursts
    t = np.arange(n) * 1e-4
    q = np.stack([1e-5 * np.sin(300 * t), 1e-5 * np.cos(200 * t), 2e-5 * np.sin(50 * t)], 1)
    times, step, inp, h = t.tolist(), c.step, c.inp, 1e-4
    with_step = without = float("inf")
    for j in range(bursts):
        rows, ts = q[j * samples:(j + 1) * samples], times[j * samples:(j + 1) * samples]
        start = time.perf_counter()
        for k in range(samples):
            inp[:] = rows[k]
            step(ts[k], h)
        with_step = min(with_step, time.perf_counter() - start)
        start = time.perf_counter()
        for k in range(samples):
            inp[:] = rows[k]
        without = min(without, time.perf_counter() - start)
    return (with_step - without) / samples


def controllers(quick: bool) -> None:
    from cosim.controllers.pid import DecentralizedPID
    from cosim.controllers.vssvs import VSSVS

    for cls in (DecentralizedPID, VSSVS):
        cost = min(controller_cost(cls, bursts=20 if quick else 60) for _ in range(3))
        row(f"{cls.__name__} per sample", f"{cost * 1e6:.2f} us", "<= 2 us",
            "python benchmarks/speed.py --only controllers")


# -- memory ---------------------------------------------------------------------------------

def _recorded_run(columns: list[str], interval, until: float) -> int:
    """Peak traced bytes of one toy-loop run recording ``columns``, DataFrame included."""
    import tracemalloc

    from benchmarks.toy.build import build_toy
    from benchmarks.toy.pd import ToyPD
    from cosim.master.execution import Execution
    from cosim.master.observers import Recorder
    from cosim.slaves.fmu_slave import FmuSlave

    ex = Execution(step=1e-4)
    ex.add_slave("controller", ToyPD())
    ex.add_slave("plant", FmuSlave(build_toy("toy_plant")))
    ex.connect("plant.x", "controller.x")
    ex.connect("plant.v", "controller.v")
    ex.connect("controller.u", "plant.u")
    ex.add_observer(Recorder(columns, interval=interval))
    tracemalloc.start()
    try:
        result = ex.run(until=until)
        assert result.error is None and len(result.df.columns) == len(columns) + 1
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def memory(quick: bool) -> None:
    ten = ["plant.x", "plant.v", "plant.u", "plant.m", "plant.k", "plant.c", "plant.x0",
           "controller.u", "controller.kp", "controller.kd"]
    until = 1.0 if quick else 10.0
    base = _recorded_run(["plant.x"], until, until)
    full = _recorded_run(ten, None, until)
    added = (full - base) / 1e6
    note = "" if not quick else f" (scaled x10 from {until:g} s)"
    row("memory: 10 signals at 10 kHz for 10 s", f"{added * (10 / until):.1f} MB peak added"
        f"{note} (raw data {10 * 8 * 100001 / 1e6:.1f} MB)", "<= 50 MB",
        "python benchmarks/speed.py --only memory")


# -- batch ----------------------------------------------------------------------------------

def batch(quick: bool) -> None:
    cmd = "cosim batch scenarios/paper.csv --out DIR --workers {n} --rerun"
    configs = (("1 worker, no report", 1, False), ("2 workers, no report", 2, False),
               ("2 workers, with report", 2, True))
    times: dict[str, list[float]] = {label: [] for label, _, _ in configs}
    status = {label: "" for label, _, _ in configs}
    # Best of alternating repeats, as elsewhere: the first batch on a machine also compiles the
    # time loop once (cached beside the built FMUs), which no later run pays, and the project
    # VM's speed drifts with its host (a pure-Python loop took 0.28-0.42 s within a minute),
    # so five repeats; the medians show the spread.
    for _ in range(1 if quick else 5):
        for label, workers, report in configs:
            with tempfile.TemporaryDirectory() as tmp:
                args = [sys.executable, "-m", "cosim.cli", "batch", "scenarios/paper.csv",
                        "--out", tmp, "--workers", str(workers), "--rerun"] + (
                            [] if report else ["--no-report"])
                start = time.perf_counter()
                done = subprocess.run(args, capture_output=True, text=True, cwd=ROOT)
                times[label].append(time.perf_counter() - start)
            if done.returncode != 0:
                status[label] = f" (exit {done.returncode})"
    best = {label: min(t) for label, t in times.items()}
    median = {label: statistics.median(t) for label, t in times.items()}
    for label, workers, report in configs:
        row(f"paper.csv batch, {label}", f"{best[label]:.1f} s (median {median[label]:.1f} s of "
            f"{len(times[label])}){status[label]}", "<= 10 s" if report else "-",
            cmd.format(n=workers) + ("" if report else " --no-report"))
    one, two = "1 worker, no report", "2 workers, no report"
    row("paper.csv batch, 2 workers against 1", f"x{best[one] / best[two]:.2f} on the best runs "
        f"(x{median[one] / median[two]:.2f} on the medians)", ">= 1.8x",
        "the two commands above")


SECTIONS = {"master": master, "plant": plant, "e2e": end_to_end, "controllers": controllers,
            "memory": memory, "batch": batch}


def machine() -> str:
    try:
        model = next(ln.split(":", 1)[1].strip() for ln in
                     Path("/proc/cpuinfo").read_text().splitlines() if ln.startswith("model name"))
    except (OSError, StopIteration):
        model = platform.processor() or "unknown CPU"
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"load average {load:.1f} at the start")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps and repeats")
    parser.add_argument("--only", default="", help="comma-separated sections: "
                        + ", ".join(SECTIONS))
    parser.add_argument("--skip", default="", help="comma-separated sections to skip")
    args = parser.parse_args()
    only = [s for s in args.only.split(",") if s] or list(SECTIONS)
    skip = {s for s in args.skip.split(",") if s}
    unknown = [s for s in only + sorted(skip) if s not in SECTIONS]
    if unknown:
        parser.error(f"unknown section(s) {unknown}; choose from {list(SECTIONS)}")
    print(machine())
    for name in only:
        if name not in skip:
            print(f"[{name}]", flush=True)
            SECTIONS[name](args.quick)
    print()
    print("| figure | measured | goal | command |")
    print("|---|---|---|---|")
    for figure, measured, goal, command in ROWS:
        print(f"| {figure} | {measured} | {goal} | `{command}` |")


if __name__ == "__main__":
    main()
