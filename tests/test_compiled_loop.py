"""The compiled time loop (cosim.master.compiled) against the Python loop, its reference.

Bit for bit, not to a tolerance: the compiled base steps call the same FMU functions with the
same values in the same order, and the controllers' kernels do the same IEEE operations in the
same order as their Python steps (C compiled without fused multiply-adds or reassociation,
``cosim.native_build``), so every recorded sample, every fired event and the controllers' state
after the run must be identical. Each pair runs the same resolved scenario twice, once with
``COSIM_LOOP=python``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cosim.master.actions import SetValue
from cosim.master.algorithm import Jacobi
from cosim.master.events import Event
from cosim.scenario import load_scenario, run_scenario
from cosim.scenario.build import build_execution

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"

#: The controllers' Python state after the run (what ``Kernel.store`` hands back).
STATE = ("integral", "u", "_integral", "_rate", "_delta_prev", "_t_prev")


def _run(name: str, overrides=None, jacobi=False, python=False, monkeypatch=None,
         prepare=None):
    scenario = load_scenario(SCENARIOS / f"{name}.toml", dict(overrides or {}))
    if python:
        monkeypatch.setenv("COSIM_LOOP", "python")
    else:
        monkeypatch.delenv("COSIM_LOOP", raising=False)
    ex = build_execution(scenario.resolved)
    if jacobi:
        ex.algorithm = Jacobi()
    if prepare is not None:
        prepare(ex)
    result = ex.run(until=scenario.resolved["experiment"]["stop_time"])
    state = {}
    for entry in ex.system.slaves:
        slave = entry.slave
        for key in STATE:
            if hasattr(slave, key):
                state[f"{entry.name}.{key}"] = getattr(slave, key)
        for part in ("deriv", "clock", "_clock", "delay"):
            obj = getattr(slave, part, None)
            if obj is not None:
                state[f"{entry.name}.{part}"] = {k: v for k, v in vars(obj).items()
                                                 if k not in ("rng",)}
    return result, state


def _same(fast, slow):
    (a, state_a), (b, state_b) = fast, slow
    assert a.loop == "compiled", a.loop
    assert b.loop == "python (COSIM_LOOP=python)"
    assert (a.error, a.stopped, a.steps, a.end_time) == (b.error, b.stopped, b.steps, b.end_time)
    assert [(f.event.name, f.tick) for f in a.events] == [(f.event.name, f.tick)
                                                          for f in b.events]
    assert list(a.df.columns) == list(b.df.columns) and len(a.df) == len(b.df)
    np.testing.assert_array_equal(a.df.to_numpy(), b.df.to_numpy())
    assert state_a == state_b


CASES = [
    ("amb_5000rpm_pid", {}),                              # the ramp of omega, recording
    ("amb_liftoff_vssvs", {}),
    ("amb_liftoff_pid", {}),
    ("maglev_stiffness", {}),                             # two set events on the load
    # The kernels' other branches: computation delay, back-calculation anti-windup; the
    # zero-power PID sampled, with its integral and the filtered gap difference.
    ("amb_liftoff_pid", {"controller.delay": 1, "controller.tracking_time": "1 ms",
                         "experiment.stop_time": "50 ms"}),
    ("amb_liftoff_vssvs", {"controller.delay": 1, "experiment.stop_time": "50 ms"}),
    # A controller stepped every second base step (decimation 2) and a recorder every 0.2 ms.
    ("amb_liftoff_pid", {"slaves.controller.sample_period": "0.2 ms", "record.interval": "0.2 ms",
                         "experiment.stop_time": "50 ms"}),
    ("maglev_stiffness", {"controller.ki": 10, "controller.use_delta_dot": 0,
                          "controller.sample_period": "2 ms", "experiment.stop_time": "1.2 s"}),
]


@pytest.mark.parametrize("jacobi", [False, True], ids=["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("name, overrides", CASES,
                         ids=[f"{n}-{i}" for i, (n, _) in enumerate(CASES)])
def test_the_compiled_loop_equals_the_python_loop_bit_for_bit(name, overrides, jacobi,
                                                              monkeypatch):
    fast = _run(name, overrides, jacobi, python=False, monkeypatch=monkeypatch)
    slow = _run(name, overrides, jacobi, python=True, monkeypatch=monkeypatch)
    assert fast[0].error is None
    assert fast[0].df.iloc[:, 1:].to_numpy().std(axis=0).max() > 0   # the loop moves
    _same(fast, slow)


def test_an_fmu_error_status_mid_loop_is_reported_as_the_python_loop_does(monkeypatch):
    """At most 50 internal steps per 0.1 ms, and at 50 ms the tolerances tightened beyond
    what the plant's integrator can meet: fmi2DoStep returns fmi2Error some steps later
    (measured: at 77.1 ms), inside a compiled segment rather than at an event."""
    def tighten(ex):
        ex.add_event(Event(at="50 ms", action=SetValue("plant.atol", 1e-30)))
        ex.add_event(Event(at="50 ms", action=SetValue("plant.rtol", 1e-15)))
    overrides = {"plant.max_substeps": 50, "experiment.stop_time": "0.2 s"}
    for jacobi in (False, True):
        fast = _run("amb_5000rpm_pid", overrides, jacobi, monkeypatch=monkeypatch,
                    prepare=tighten)
        slow = _run("amb_5000rpm_pid", overrides, jacobi, python=True, monkeypatch=monkeypatch,
                    prepare=tighten)
        result = fast[0]
        assert result.error is not None and "max_substeps" in result.error, result.error
        assert "doStep(t=" in result.error and result.partial
        assert 501 < result.steps < 2000, result.steps    # after the event, inside a segment
        _same(fast, slow)


def test_a_non_finite_output_names_the_slave_as_the_python_loop_does(monkeypatch):
    """At 5 ms (before the load steps) an event moves the zero-power controller's preset gap
    to 1e10 m under a gain of 1e300 A/m: its command overflows to -inf (no clip by default)
    in the step from 5 ms, and both loops stop there naming the controller's output."""
    def overflow(ex):
        ex.add_event(Event(at="5 ms", action=SetValue("controller.delta_e", 1e10)))
    overrides = {"controller.kp": 1e300, "experiment.stop_time": "1.1 s"}
    fast = _run("maglev_stiffness", overrides, monkeypatch=monkeypatch, prepare=overflow)
    slow = _run("maglev_stiffness", overrides, python=True, monkeypatch=monkeypatch,
                prepare=overflow)
    assert "'i_cmd' became -inf" in fast[0].error and fast[0].steps == 5, fast[0].error
    _same(fast, slow)


def test_a_condition_event_takes_the_python_loop_and_says_so(monkeypatch):
    def condition(ex):
        ex.add_event(Event(when="plant.contact == 0", action=SetValue("controller.kp_x", 1e4)))
    result, _ = _run("amb_liftoff_pid", {"experiment.stop_time": "20 ms"},
                     monkeypatch=monkeypatch, prepare=condition)
    assert result.error is None
    assert result.loop == "python (an event with a when condition)"


def test_run_json_records_the_loop_and_a_slave_without_kernel_falls_back(tmp_path,
                                                                         monkeypatch):
    monkeypatch.delenv("COSIM_LOOP", raising=False)
    short = {"experiment.stop_time": "20 ms"}
    fast = run_scenario(SCENARIOS / "amb_liftoff_vssvs.toml", short, out_dir=tmp_path / "a",
                        report=False)
    # Too short for the track metric (the run fails after its loop): the loop is on record.
    track = run_scenario(SCENARIOS / "maglev_track.toml", {"experiment.stop_time": "0.1 s"},
                         out_dir=tmp_path / "b", report=False)
    assert fast.ok and track.df is not None and len(track.df) == 1001
    assert json.loads((tmp_path / "a" / "run.json").read_text())["loop"] == "compiled"
    loop = json.loads((tmp_path / "b" / "run.json").read_text())["loop"]
    assert loop == "python (slave 'track': SinusoidalTrack offers no compiled kernel)", loop


def test_the_compiled_loop_allocates_nothing_per_step(monkeypatch):
    """Traced memory of a 5000 r/min run between its steps 4500 and 8000 (after the ramp;
    segments of 256 steps, so 14 returns to Python and their bookkeeping are inside the
    window, recording 14 signals): nothing is kept, and the peak stays within a segment
    return's temporaries. 3500 steps keeping even 8 bytes each would add 28 KB; 4 KB allows
    for tracemalloc's own bookkeeping."""
    import tracemalloc

    from cosim.master import compiled
    from cosim.master.observers import Recorder

    class Probe(Recorder):
        compiled_rows = True   # records as the Recorder does

        def __init__(self):
            super().__init__(["plant.x"])
            self.marks = {}

        def compiled_sync(self, rows):
            super().compiled_sync(rows)
            if rows > 4500 and "start" not in self.marks:
                tracemalloc.reset_peak()
                self.marks["start"] = tracemalloc.get_traced_memory()[0]
            elif rows == 8001:
                self.marks["end"], self.marks["peak"] = tracemalloc.get_traced_memory()

    monkeypatch.delenv("COSIM_LOOP", raising=False)
    monkeypatch.setattr(compiled, "CHUNK_STEPS", 256)
    scenario = load_scenario(SCENARIOS / "amb_5000rpm_pid.toml")
    ex = build_execution(scenario.resolved)
    probe = ex.add_observer(Probe())
    tracemalloc.start()
    try:
        result = ex.run(until=scenario.resolved["experiment"]["stop_time"])
    finally:
        tracemalloc.stop()
    assert result.loop == "compiled" and result.error is None
    marks = probe.marks
    assert marks["end"] - marks["start"] <= 4096, marks
    assert marks["peak"] - marks["start"] <= 4096, marks


def test_the_crash_spool_is_written_by_the_compiled_loop_without_returning(tmp_path,
                                                                          monkeypatch):
    """A ``cosim run`` child's recorder (cosim.isolation.instrument) on the liftoff, 3000 base
    steps without events: the compiled loop returns to Python once, at the stop time (not once
    per 64 rows as when Python wrote the spool), and the spool file holds the count and every
    row, the same bytes as the Python loop's spool of the same run."""
    from cosim import isolation

    syncs = []
    original = isolation.SpoolingRecorder.compiled_sync

    def counted(self, rows):
        syncs.append(rows)
        original(self, rows)
    monkeypatch.setattr(isolation.SpoolingRecorder, "compiled_sync", counted)
    spools = {}
    for python in (False, True):
        work = tmp_path / ("python" if python else "compiled")
        work.mkdir()
        result, _ = _run("amb_liftoff_vssvs", python=python, monkeypatch=monkeypatch,
                         prepare=lambda ex, work=work: isolation.instrument(ex, work))
        assert result.error is None and len(result.df) == 3001
        spools[python] = (work / isolation.SPOOL_DATA).read_bytes()
        rebuilt = isolation.read_spool(work)
        np.testing.assert_array_equal(rebuilt.to_numpy(), result.df.to_numpy())
    assert syncs == [3001]
    assert spools[False] == spools[True]
    assert np.frombuffer(spools[False], dtype=np.int64, count=1)[0] == 3001


def test_a_cosim_run_child_and_a_batch_row_take_the_compiled_loop(tmp_path, monkeypatch):
    """Where engineers meet the loop: ``cosim run`` records through the crash spool of its child
    (``cosim.isolation.SpoolingRecorder``) and a local batch row does too; both must run the
    compiled loop, not fall back to the Python one because of their recorder (a subclass of
    the Recorder, which the compiled loop takes only when the subclass says so itself)."""
    import subprocess
    import sys

    from cosim.isolation import SpoolingRecorder
    from cosim.master.compiled import _recorder_ready
    from cosim.master.observers import Recorder

    class Unsaid(Recorder):
        pass

    assert _recorder_ready(SpoolingRecorder(None, None, tmp_path)) and not _recorder_ready(Unsaid())
    monkeypatch.delenv("COSIM_LOOP", raising=False)
    cli = [sys.executable, "-m", "cosim.cli"]
    done = subprocess.run(cli + ["run", "scenarios/amb_liftoff_vssvs.toml", "--no-report",
                                 "--out", str(tmp_path / "run")], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    batch = tmp_path / "one.csv"
    batch.write_text(f"run_id,scenario\npid,{SCENARIOS / 'amb_5000rpm_pid.toml'}\n")
    done = subprocess.run(cli + ["batch", str(batch), "--no-report", "--workers", "1", "--out",
                                 str(tmp_path / "batch")], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    for folder in (tmp_path / "run", tmp_path / "batch" / "pid"):
        assert json.loads((folder / "run.json").read_text())["loop"] == "compiled", folder


def test_a_recorder_whose_rows_are_not_plain_memory_takes_the_python_loop(monkeypatch):
    """The C loop writes a recorder's rows by address: a recorder class that declares
    ``compiled_rows`` but keeps its rows in another layout (here every other column of a
    wider array) is refused with the reason, and the Python loop records it correctly."""
    from cosim.master.observers import Recorder

    class Strided(Recorder):
        compiled_rows = True

        def setup(self, columns, units, scales, source, slots, every, capacity, start_tick,
                  step_ticks):
            super().setup(columns, units, scales, source, slots, every, capacity, start_tick,
                          step_ticks)
            self._data = np.zeros((capacity, 2 * len(columns)))[:, ::2]

    monkeypatch.delenv("COSIM_LOOP", raising=False)
    scenario = load_scenario(SCENARIOS / "amb_liftoff_pid.toml",
                             {"experiment.stop_time": "0.02 s"})
    ex = build_execution(scenario.resolved)
    strided = ex.add_observer(Strided(["plant.x", "plant.y"]))
    result = ex.run(until=scenario.resolved["experiment"]["stop_time"])
    assert result.loop.startswith("python (a recorder's rows are not float64 rows in memory"), \
        result.loop
    plain = build_execution(scenario.resolved)
    reference = plain.add_observer(Recorder(["plant.x", "plant.y"]))
    assert plain.run(until=scenario.resolved["experiment"]["stop_time"]).loop == "compiled"
    np.testing.assert_array_equal(strided.dataframe().to_numpy(),
                                  reference.dataframe().to_numpy())
