"""The compiled time loop for the common case, and the choice between it and the Python loop.

Which runs take it (:func:`compiled_loop` says why not, and the reason lands in
``Result.loop``): every slave is an FMI 2.0 Co-Simulation FMU whose stage reaches the FMU's own
C functions (:meth:`cosim.slaves.fmu_slave.FmuSlave.native_fmi2`: Real variables, no unit
conversion) or a plain Python slave that offers a compiled kernel (``compiled_kernel(h)``
returning a :class:`Kernel`: the decentralised PID and the VSSVS controller); the algorithm is
:class:`~cosim.master.algorithm.GaussSeidel` or :class:`~cosim.master.algorithm.Jacobi`; every
observer is a recorder whose class declares in its own body that the compiled loop may take
its rows (``compiled_rows = True``); events are timed (``at``), their actions are
:class:`~cosim.master.actions.SetValue` or :class:`~cosim.master.actions.Ramp`, and a ramp
writes an FMU variable. Everything else (``when`` conditions, typed and String links, Model
Exchange and FMI 3.0 slaves, third-party Python slaves, other observers) runs the Python loop.
``COSIM_LOOP=python`` in the environment forces the Python loop (the reference).

How: the Python side runs the loop of :class:`cosim.master.execution.Execution` in segments.
At a communication point where an event is due it applies the events exactly as the Python
loop does (the controllers' compiled state is handed back to their Python objects first and
taken again after, so an event that retunes a controller acts on both), then the compiled
base steps (:func:`cosim.master.native_loop.run_segment`) run up to the next event, the stop
time or ``CHUNK_STEPS`` (so that Ctrl-C is seen). A recorder with a ``row_mark`` (an int64
array of one element: the crash spool of a ``cosim run`` child,
:class:`cosim.isolation.SpoolingRecorder`) gets its count of rows written there after every
row it takes, so the compiled loop never returns to Python for the spool. A failure stops
the segment at the step and call where the Python loop would have raised, and the same error
is raised from there.

Cost that is not hidden: the first run on a machine compiles the loop and the kernels (C, about
0.1-0.3 s, cached beside the built FMUs by :mod:`cosim.native_build`); every process after that
loads them in about a millisecond (:func:`warm`, timed in ``Result.jit_time``).
"""
from __future__ import annotations

import os
import time as _time
from dataclasses import dataclass, field

import numpy as np

from cosim.errors import SlaveError
from cosim.master.ticks import TICKS_PER_SECOND

#: Longest segment of compiled base steps between two returns to Python (steps).
CHUNK_STEPS = 4096


@dataclass
class Kernel:
    """A Python slave's compiled step, offered by its ``compiled_kernel(h)``.

    Attributes
    ----------
    address : int
        C address of ``int64 step(double t, double h, double *values, double *state)``: the
        slave's :meth:`~cosim.slaves.python_slave.PythonSlave.step` on its ``values`` array
        (parameters, inputs, outputs) and everything else it keeps in ``state``; returns 0.
    state : numpy.ndarray
        The kernel's state (float64), filled by ``load``.
    load, store : callable
        Copy the slave's Python state into ``state``, and back (before and after the
        compiled steps, and around events).
    keep : list
        Objects that must live as long as the kernel (the compiled function).
    """

    address: int
    state: np.ndarray
    load: object
    store: object
    keep: list = field(default_factory=list)


_NATIVE = None


def warm() -> float:
    """Load (or on a new machine compile) the compiled loop; the seconds it took (0 once
    loaded in this process). The controllers load their kernels when asked for them
    (``compiled_kernel``)."""
    global _NATIVE
    if _NATIVE is not None:
        return 0.0
    began = _time.perf_counter()
    from cosim.master import native_loop
    _NATIVE = native_loop
    return _time.perf_counter() - began


def _recorder_ready(obs) -> bool:
    """Whether the recorder's own class (not a base) declares ``compiled_rows``
    (:class:`~cosim.master.observers.Recorder`)."""
    return type(obs).__dict__.get("compiled_rows") is True


def compiled_loop(execution, plan, ordered, events):
    """``(CompiledLoop, None)`` for a run the compiled loop can take, else ``(None, why)``."""
    from cosim.master.actions import Ramp, SetValue
    from cosim.master.algorithm import GaussSeidel, Jacobi
    from cosim.master.stepping import plain_python_slave
    from cosim.slaves.python_slave import PythonSlave

    if os.environ.get("COSIM_LOOP", "").strip().lower() == "python":
        return None, "COSIM_LOOP=python"
    if type(execution.algorithm) not in (GaussSeidel, Jacobi):
        return None, f"algorithm {type(execution.algorithm).__name__}"
    if events.conditions:
        return None, "an event with a when condition"
    for c in execution._compiled_events:
        action = c.event.action
        if type(action) not in (SetValue, Ramp):
            return None, f"event action {type(action).__name__}"
    for obs in execution.observers:
        if not _recorder_ready(obs):
            return None, f"observer {type(obs).__name__}"
    for stage in ordered:
        slave = stage.slave
        if getattr(slave, "native_fmi2", None) is not None:
            if stage._native() is None:
                return None, f"slave {stage.name!r}: no plain FMI 2.0 Real access"
        elif not (plain_python_slave(slave) and type(slave).do_step is PythonSlave.do_step):
            return None, f"slave {stage.name!r}: {type(slave).__name__} has its own access"
        elif getattr(slave, "compiled_kernel", None) is None:
            return None, f"slave {stage.name!r}: {type(slave).__name__} offers no compiled kernel"
    began = _time.perf_counter()
    try:
        warm()
    except Exception as exc:  # noqa: BLE001 - no compiler, or it failed: the Python loop runs
        return None, f"compiled loop unavailable ({type(exc).__name__}: {exc})"
    kernels = []
    for stage in ordered:
        if getattr(stage.slave, "native_fmi2", None) is not None:
            kernels.append(None)
            continue
        kernel = stage.slave.compiled_kernel(stage.h)
        if kernel is None:
            return None, f"slave {stage.name!r}: no compiled kernel for its settings"
        kernels.append(kernel)
    jit = _time.perf_counter() - began
    fmus = {id(s.slave): i for i, s in enumerate(ordered) if kernels[i] is None}
    for c in execution._compiled_events:
        if type(c.event.action) is Ramp and (id(c.entry.slave) not in fmus or c.entry.slave
                                             .native_fmi2(np.array([c.var.ref])) is None):
            return None, f"a ramp on {c.event.action.target!r}, not an FMU's Real variable"
    try:
        return CompiledLoop(execution, plan, ordered, events, kernels, jit), None
    except ValueError as exc:
        return None, str(exc)


class CompiledLoop:
    """The buffers of one run's compiled loop, and the segments it runs (see module
    docstring)."""

    def __init__(self, execution, plan, ordered, events, kernels, jit_time: float):
        from cosim.master import native_loop as nl

        self.nl = nl
        self.jit_time = jit_time
        self.execution, self.ordered, self.events, self.kernels = execution, ordered, events, \
            kernels
        self.bus = plan.bus
        from cosim.master.algorithm import Jacobi

        self.jacobi = type(execution.algorithm) is Jacobi
        n = len(ordered)
        stages = np.zeros((n, nl.ST_COLUMNS), dtype=np.int64)
        src, scale, in_vr, in_idx, out_vr, out_idx, out_off = [], [], [], [], [], [], []
        self._keep = []
        self.progress = np.zeros(3)
        for s, (stage, kernel) in enumerate(zip(ordered, kernels)):
            row = stages[s]
            row[nl.ST_DEC], row[nl.ST_A], row[nl.ST_B] = stage.decimation, stage.a, stage.b
            row[nl.ST_IN_OFF], row[nl.ST_IN_LEN] = len(src), len(stage.in_refs)
            row[nl.ST_SCALED] = int(stage.scaled)
            srcs = stage.src_slots
            contiguous = len(srcs) > 0 and not stage.scaled and np.array_equal(
                srcs, np.arange(srcs[0], srcs[0] + len(srcs)))
            row[nl.ST_GATHER] = 0 if contiguous else 1
            src += [int(v) for v in srcs]
            scale += [float(v) for v in stage.scale]
            out_off.append(len(out_vr))
            progress = getattr(stage.slave, "progress", None)
            row[nl.ST_PROGRESS] = -1
            if kernel is None:
                component, get_real, set_real, do_step = stage._native()
                self._keep.append((get_real, set_real, do_step))
                row[nl.ST_KIND] = nl.KIND_FMU
                row[nl.ST_COMPONENT] = int(component.value or 0)
                row[nl.ST_GET], row[nl.ST_SET], row[nl.ST_STEP] = (
                    function_address(get_real), function_address(set_real), function_address(do_step))
                in_vr += [int(r) for r in stage.in_refs]
                in_idx += [0] * len(stage.in_refs)
                out_vr += [int(r) for r in stage.refs]
                out_idx += [0] * len(stage.refs)
                if progress is not None:
                    self.progress = np.asarray(progress[0])
                    row[nl.ST_PROGRESS] = int(progress[1])
            else:
                row[nl.ST_KIND] = nl.KIND_KERNEL
                row[nl.ST_STEP] = kernel.address
                row[nl.ST_VALUES] = stage.slave.values.ctypes.data
                row[nl.ST_STATE] = kernel.state.ctypes.data
                in_vr += [0] * len(stage.in_refs)
                in_idx += [int(r) for r in stage.in_refs]
                out_vr += [0] * len(stage.refs)
                out_idx += [int(r) for r in stage.refs]
        self.stages = stages
        self.stage_h = np.array([s.h for s in ordered], dtype=float)
        self.src = np.array(src, dtype=np.int64)
        self.scale = np.array(scale, dtype=float)
        self.in_vr = np.array(in_vr, dtype=np.uint32)
        self.in_idx = np.array(in_idx, dtype=np.int64)
        self.inbuf = np.zeros(len(src))
        self.out_vr = np.array(out_vr, dtype=np.uint32)
        self.out_idx = np.array(out_idx, dtype=np.int64)
        self.out_off = np.array(out_off, dtype=np.int64)
        self.recorders = list(execution.observers)
        rec_int, rec_slots = [], []
        for obs in self.recorders:
            rec_int.append((obs._every, len(rec_slots), len(obs._slots)))
            rec_slots += [int(v) for v in obs._slots]
        self.rec_int = np.array(rec_int, dtype=np.int64).reshape(-1, 3)
        self.rec_slots = np.array(rec_slots, dtype=np.int64)
        self.rec_rows = np.zeros(len(self.recorders), dtype=np.int64)
        self.records = tuple(obs._data for obs in self.recorders)
        self.marks = tuple(_row_mark(obs) for obs in self.recorders)
        self.report = np.zeros(5, dtype=np.int64)
        self.fmu_stage = {id(s.slave): i for i, s in enumerate(ordered) if kernels[i] is None}
        self.segment = self._segment()
        self._no_ramps()

    def _segment(self):
        """The :class:`~cosim.master.native_loop.Segment` pointing at this loop's arrays (the
        ramps' are set by ``_no_ramps`` / ``_take_ramps``)."""
        import ctypes

        # The C loop indexes plain memory: float64 values one after the other (rows of them
        # for a recorder, as Recorder.setup allocates them).
        for what, array in (("the bus", self.bus), ("the progress array", self.progress)):
            if array.dtype != np.float64 or not array.flags.c_contiguous:
                raise ValueError(f"{what} is not float64 values in one block")
        for data in self.records:
            if data.dtype != np.float64 or data.ndim != 2 or (data.shape[1] > 1 and
                                                               data.strides[1] != 8):
                raise ValueError(f"a recorder's rows are not float64 rows in memory: "
                                 f"{data.dtype}, strides {data.strides}")
        n = len(self.records)
        self._record_table = (ctypes.c_void_p * n)(*[d.ctypes.data for d in self.records])
        self._record_stride = np.array([d.strides[0] // 8 for d in self.records],
                                       dtype=np.int64)
        self._mark_table = (ctypes.c_void_p * n)(*[m.ctypes.data for m in self.marks])
        a = lambda array: array.ctypes.data  # noqa: E731
        return self.nl.Segment(
            jacobi=int(self.jacobi), bus=a(self.bus), n_bus=len(self.bus), stages=a(self.stages),
            n_stages=len(self.stages), stage_h=a(self.stage_h), src=a(self.src),
            scale=a(self.scale), in_vr=a(self.in_vr), in_idx=a(self.in_idx),
            inbuf=a(self.inbuf), out_vr=a(self.out_vr), out_idx=a(self.out_idx),
            out_off=a(self.out_off), progress=a(self.progress), rec_int=a(self.rec_int),
            n_rec=n, rec_slots=a(self.rec_slots), rec_rows=a(self.rec_rows),
            records=ctypes.addressof(self._record_table), rec_stride=a(self._record_stride),
            marks=ctypes.addressof(self._mark_table), report=a(self.report))

    def _point_at_ramps(self) -> None:
        g = self.segment
        g.ramp_int, g.n_ramps = self.ramp_int.ctypes.data, len(self.ramp_int)
        g.ramp_real, g.ramp_vr = self.ramp_real.ctypes.data, self.ramp_vr.ctypes.data
        g.ramp_value = self.ramp_value.ctypes.data

    def _no_ramps(self) -> None:
        self.ramps = []
        self.ramp_int = np.zeros((0, 5), dtype=np.int64)
        self.ramp_real = np.zeros((0, 2))
        self.ramp_vr = np.zeros(0, dtype=np.uint32)
        self.ramp_value = np.zeros(0)
        self._point_at_ramps()

    def _take_ramps(self) -> None:
        """The ramps running now (``events.running``), as the segment's ramp table."""
        running = self.events.running
        if [r[1] for r in running] == [r[1] for r in self.ramps]:
            return
        if not running:
            self._no_ramps()
            return
        self.ramps = list(running)
        ramps = [r[1] for r in running]
        self.ramp_int = np.array([(r.start, r.duration, r.target.slot,
                                   self.fmu_stage[id(r.target.slave)], 1) for r in ramps],
                                 dtype=np.int64)
        self.ramp_real = np.array([(r.v0, r.v1) for r in ramps], dtype=float)
        self.ramp_vr = np.array([int(r.target.refs[0]) for r in ramps], dtype=np.uint32)
        self.ramp_value = np.zeros(len(ramps))
        self._point_at_ramps()

    def _give_ramps(self) -> None:
        """Drop the ramps the segment finished from the event runtime."""
        if self.ramps:
            done = {id(r[1]) for r, active in zip(self.ramps, self.ramp_int[:, 4]) if not active}
            if done:
                self.events.running = [r for r in self.events.running if id(r[1]) not in done]
                self._take_ramps()

    def _store(self) -> None:
        for kernel in self.kernels:
            if kernel is not None:
                kernel.store()

    def _load(self) -> None:
        for kernel in self.kernels:
            if kernel is not None:
                kernel.load()

    def run(self, n_steps: int, t0: int, h: int) -> int:
        """Base steps 0 .. n_steps - 1; returns the steps done. Raises what the Python loop
        raises (SlaveError, StopRequested, KeyboardInterrupt) with ``self.k`` the step it
        stopped at."""
        from cosim.master.execution import _blame

        events, run_segment, report = self.events, self.nl.run_segment, self.report
        segment = self.segment
        busy = events.busy
        self.k = k = 0
        for i, obs in enumerate(self.recorders):
            self.rec_rows[i] = obs._rows     # the row at t0, taken at initialisation
        self._load()
        try:
            while k < n_steps:
                tick = t0 + k * h
                if busy:
                    if events.timed and events.timed[0][0] <= tick:
                        self._store()
                        busy = events.apply(tick)
                        self._load()
                    else:
                        busy = events.apply(tick)
                    self._take_ramps()
                stop = min(n_steps, k + CHUNK_STEPS)
                if events.timed:
                    due = -(-(events.timed[0][0] - t0) // h)
                    stop = min(stop, max(due, k + 1))
                run_segment(k, stop, t0, h, segment)
                for obs, rows in zip(self.recorders, self.rec_rows):
                    obs.compiled_sync(int(rows))
                self.k = k = int(report[0])
                if report[1] != self.nl.DONE:
                    self._fail(k, _blame)
                self._give_ramps()
        finally:
            self._store()
        return k

    def _fail(self, k: int, blame) -> None:
        """Raise what the Python loop raises when step ``k`` fails as ``report`` says."""
        nl, report = self.nl, self.report
        t = (self.execution.start_ticks + k * self.execution.step_ticks) / TICKS_PER_SECOND
        outcome, s, call, status = (int(v) for v in report[1:])
        if outcome == nl.RAMP_ERROR:
            # The Python loop writes ramps before the step, outside its finiteness check.
            ramp = self.ramps[s][1]
            ramp.target.write(float(self.ramp_value[s]))   # raises as the Python loop does
            raise SlaveError(self.ordered[int(self.ramp_int[s, 3])].name, t,
                             f"setReal of the ramp on {ramp.target.slot} returned {status}")
        try:
            if outcome == nl.FMI_ERROR:
                stage = self.ordered[s]
                if call == nl.CALL_STEP:
                    raise stage.slave.call_failed(
                        "fmi2DoStep", status, t, f"doStep(t={t:.9g}, h={stage.h:.9g})")
                if call == nl.CALL_SET:
                    raise stage.slave.call_failed("fmi2SetReal", status, t,
                                                  "setReal" if self.jacobi else "SetReal")
                raise stage.slave.call_failed("fmi2GetReal", status, t, "GetReal")
            if outcome == nl.KERNEL_ERROR:
                raise SlaveError(self.ordered[s].name, t,
                                 f"its compiled kernel returned {status}")
        finally:
            # As the Python loop's check after a step, failed or not: a value that is no
            # longer finite names the slave it came from.
            check = self.bus.dot(np.zeros_like(self.bus))
            if check != check:
                blame(self.ordered, k, t)


def _row_mark(recorder) -> np.ndarray:
    """Where the compiled loop writes ``recorder``'s count of rows after each row: its own
    ``row_mark`` if it has one (the crash spool), else an array nobody reads."""
    mark = getattr(recorder, "row_mark", None)
    return mark if mark is not None else np.zeros(1, dtype=np.int64)


def function_address(function) -> int:
    """The C address of a ctypes function (an FMU's, a kernel's in a loaded library)."""
    import ctypes
    return ctypes.cast(function, ctypes.c_void_p).value
