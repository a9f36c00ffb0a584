"""The time loop (OSP libcosim ``Execution``): owns slaves, connections, observers (read only)
and manipulators (scenario events, write only); the :mod:`cosim.master.algorithm` decides how
slaves are stepped.

Example::

    ex = Execution(step=1e-4, start=0.0, algorithm=GaussSeidel())
    plant = ex.add_slave("plant", FmuSlave(path), parameters={"x0": 2e-4})
    ctrl = ex.add_slave("controller", Pid(kp=1e4), decimation=1)
    ex.connect("plant.x", "controller.x")
    ex.add_observer(Recorder(["plant.x", "plant.i_x"], interval=1e-4))
    ex.add_event(Event(at=0.1, action=SetValue("plant.omega", 523.6)))
    result = ex.run(until=1.0)

Time is integer ticks of 1 ns; communication points are t0 + k*h computed from integers, so
10,000 steps of 1e-4 s end exactly at 1.0 s. A slave steps every ``decimation`` base steps (or
``sample_period`` seconds, an integer multiple of h) with step ``decimation * h``.

One base step k, from t_k: conditions of pending events are tested on the values at t_k, due
time events fire, running ramps are updated; then the slaves step (the algorithm's
``stepper``, see :mod:`cosim.master.algorithm` and :mod:`cosim.master.stepping`); then every
value on the bus is checked to be finite and the observers' ``step_complete`` runs at t_k+1.

Initialisation is exact: parameters and initial input values are set before initialisation
ends; FMUs enter initialisation mode, Python slaves initialise in stepping order from their
connected inputs (an FMU in initialisation mode already computes its outputs), the connections
are propagated again so the FMUs leave initialisation mode with consistent inputs, and once more
at t0 (details in ``Execution._initialize``).

Errors: anything wrong before the first step raises ``ConfigurationError`` (unknown names with
the closest valid ones, causality, units, a slave rejecting its parameters). A failure during
the run (exception or FMU error status in a step, a NaN/inf output) stops it: ``Result.error``
names slave and time, ``Result.partial`` is True, and the data recorded up to the last good
communication point is kept. Slaves are terminated when ``run`` returns; an Execution runs once.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from cosim.errors import ConfigurationError, SlaveError, StopRequested
from cosim.master.algorithm import Algorithm, GaussSeidel
from cosim.master.compiled import compiled_loop
from cosim.master.events import Event, EventRuntime, compile_event
from cosim.master.observers import Observer, Recorder, ValueBus
from cosim.master.stepping import Stage
from cosim.master.system import Connection, System, unit_scale
from cosim.master.ticks import TICKS_PER_SECOND, to_ticks
from cosim.slaves.base import Slave
from cosim.units import si_unit

#: Preallocated recordings larger than this are refused before the run.
_MAX_RECORDING_BYTES = 4e9


@dataclass
class Result:
    """Outcome of :meth:`Execution.run`.

    Attributes
    ----------
    df : pandas.DataFrame
        Column ``time`` (s) and ``slave.variable`` columns (SI) of the first Recorder (or empty);
        ``df.attrs["units"]`` = {column: SI unit}.
    events : list of cosim.master.events.FiredEvent
        Events that fired, in order, with their time.
    error : str or None
        Message naming slave and time if the run stopped early.
    partial : bool
        True if the run did not reach ``until``.
    steps : int
        Number of base steps done.
    end_time : float
        Time reached (s).
    wall_time : float
        Seconds spent in the time loop.
    loop_began, loop_ended : float
        ``time.perf_counter()`` when the time loop began and ended (after initialisation,
        before the recordings become DataFrames): what came before is set-up, what follows
        the run's finish.
    recordings : list of DataFrame
        One per Recorder, in the order added (``df`` is the first).
    stopped : str or None
        Why a slave ended the run early on its own request (FMI terminateSimulation): the
        run stopped cleanly, ``error`` is None.
    loop : str
        Which time loop ran: ``"compiled"`` (:mod:`cosim.master.compiled`) or ``"python
        (why)"``, the reason the compiled loop could not take the run.
    jit_time : float
        Seconds this run spent loading the compiled loop (0 when an earlier run of the
        process loaded it); part of the set-up before ``loop_began``.
    """

    df: object
    events: list = field(default_factory=list)
    error: str | None = None
    partial: bool = False
    steps: int = 0
    end_time: float = 0.0
    wall_time: float = 0.0
    recordings: list = field(default_factory=list)
    loop_began: float = 0.0
    loop_ended: float = 0.0
    stopped: str | None = None
    loop: str = ""
    jit_time: float = 0.0


@dataclass
class _Plan:
    """Everything resolved before the run: the value bus (``bus``, ``slot`` by qualified name,
    ``names``), the stepping ``order``, one ``_Stage`` per slave, the recorders set up."""

    bus: np.ndarray
    slot: dict
    names: list
    order: list
    stages: list
    recorders: list


class Execution:
    """A co-simulation run (OSP libcosim roles, see module docstring).

    Parameters
    ----------
    step : float or str
        Base communication step h (s), a whole number of nanoseconds (``1e-4``, ``"0.1 ms"``).
    start : float or str
        Start time t0 (s).
    algorithm : Algorithm
        :class:`~cosim.master.algorithm.GaussSeidel` (default) or
        :class:`~cosim.master.algorithm.Jacobi`.
    """

    def __init__(self, step: float | str, start: float | str = 0.0,
                 algorithm: Algorithm | None = None):
        self.step_ticks = to_ticks(step, "step")
        if self.step_ticks <= 0:
            raise ConfigurationError(f"step = {step!r} must be positive")
        self.start_ticks = to_ticks(start, "start")
        if algorithm is None:
            algorithm = GaussSeidel()
        if not isinstance(algorithm, Algorithm):
            raise ConfigurationError(f"algorithm must be GaussSeidel() or Jacobi(), got "
                                     f"{algorithm!r}")
        self.algorithm = algorithm
        self.system = System()
        self.observers: list[Observer] = []
        self.events: list[Event] = []
        self._compiled_events: list = []
        self._ran = False

    @property
    def step(self) -> float:
        """Base step h (s)."""
        return self.step_ticks / TICKS_PER_SECOND

    @property
    def start(self) -> float:
        """Start time t0 (s)."""
        return self.start_ticks / TICKS_PER_SECOND

    @property
    def warnings(self) -> list[str]:
        """Things accepted but worth telling the user (unchecked units, ...)."""
        return self.system.warnings

    def _multiple(self, seconds, what: str) -> int:
        ticks = to_ticks(seconds, what)
        if ticks <= 0 or ticks % self.step_ticks:
            raise ConfigurationError(f"{what} = {seconds!r} s must be a positive integer "
                                     f"multiple of the base step {self.step!r} s")
        return ticks // self.step_ticks

    # -- building -----------------------------------------------------------------------------

    def add_slave(self, name: str, slave: Slave, decimation: int | None = None,
                  sample_period: float | str | None = None,
                  parameters: dict[str, float | str] | None = None) -> Slave:
        """Add ``slave`` as ``name``; returns the slave.

        Parameters
        ----------
        decimation : int, optional
            Step every ``decimation`` base steps, with step ``decimation * h``.
        sample_period : float or str, optional
            The same in seconds; must be an integer multiple of h. If neither is given, a
            ``sample_period`` attribute of the slave (a controller's sampling period, s) is used,
            else 1.
        parameters : dict, optional
            Parameter and initial input values (SI floats or quantity strings), applied before
            initialisation ends.
        """
        own = getattr(slave, "sample_period", None)
        if sample_period is None and decimation is None and own is not None:
            sample_period = own
        if sample_period is not None:
            n = self._multiple(sample_period, f"slave {name!r}: sample period")
            if decimation is not None and decimation != n:
                raise ConfigurationError(f"slave {name!r}: decimation {decimation} disagrees "
                                         f"with sample period {sample_period!r} s = {n} steps")
            decimation = n
        self.system.add_slave(name, slave, 1 if decimation is None else decimation, parameters)
        return slave

    def connect(self, source: str, target: str, factor: float = 1.0) -> Connection:
        """Connect output ``source`` to input ``target`` (``"slave.variable"``); validated now
        (see :mod:`cosim.master.system`); ``target = factor * source`` after unit conversion."""
        return self.system.connect(source, target, factor)

    def add_observer(self, observer: Observer) -> Observer:
        """Add an observer (read only); returns it."""
        if not isinstance(observer, Observer):
            raise ConfigurationError(f"{observer!r} is not a cosim.master.observers.Observer")
        self.observers.append(observer)
        return observer

    def add_event(self, event: Event) -> Event:
        """Add a scenario event (see :mod:`cosim.master.events`); names, causality and values
        are validated now."""
        self._compiled_events.append(compile_event(self.system, event))
        self.events.append(event)
        return event

    # -- running ------------------------------------------------------------------------------

    def run(self, until: float | str) -> Result:
        """Initialise, step to ``until`` (s; t0 + k*h) and return the :class:`Result`.

        Raises ``ConfigurationError`` for anything wrong before the first step (including a
        slave that rejects its parameters during initialisation). A failure during the run is
        reported in the Result instead (``error``, ``partial``), with the data kept.
        """
        if self._ran:
            raise ConfigurationError("an Execution runs once; build a new one for another run")
        until_ticks = to_ticks(until, "until")
        span = until_ticks - self.start_ticks
        if span < 0 or span % self.step_ticks:
            raise ConfigurationError(f"until = {until!r} s must be start + k * step "
                                     f"(start {self.start!r} s, step {self.step!r} s)")
        n_steps = span // self.step_ticks
        if not self.system.slaves:
            raise ConfigurationError("the execution has no slaves")
        if not any(isinstance(o, Recorder) for o in self.observers):
            self.add_observer(Recorder())
        plan = self._plan(n_steps)
        self._ran = True
        try:
            self._initialize(plan)
            return self._loop(plan, n_steps)
        finally:
            for entry in self.system.slaves:
                try:
                    entry.slave.terminate()
                except Exception:  # noqa: BLE001 - a failing terminate must not hide the result
                    pass

    def _plan(self, n_steps: int) -> _Plan:
        system = self.system
        entries = system.slaves
        order = self.algorithm.stepping_order([e.name for e in entries], system.edges())
        wanted: list[set] = [set() for _ in entries]
        for entry in entries:
            wanted[entry.index].update(v.name for v in entry.slave.variables
                                       if v.causality == "output")
        extra = [n for o in self.observers if o.variables() for n in o.variables()]
        # A String output a condition reads is read from its FMU, not from the bus.
        extra += [n for c in self._compiled_events if c.condition
                  for n in c.condition.bus_variables]
        extra += [e.action.target for e in self.events]
        for name in extra:
            entry, var = system.resolve(name)
            wanted[entry.index].add(var.name)
        bus_names, slot, blocks = [], {}, []
        for entry in entries:
            names = [v.name for v in entry.slave.variables if v.name in wanted[entry.index]]
            a = len(bus_names)
            for n in names:
                slot[f"{entry.name}.{n}"] = len(bus_names)
                bus_names.append(f"{entry.name}.{n}")
            refs = np.array([entry.by_name[n].ref for n in names], dtype=np.int64)
            blocks.append((a, len(bus_names), refs, names))
        bus = np.zeros(len(bus_names))
        inputs = [[] for _ in entries]
        for conn in system.connections:
            dst_entry, dst = system.resolve(conn.target)
            inputs[dst_entry.index].append((dst.ref, slot[conn.source], conn.scale))
        stages = []
        owner = [0] * len(bus_names)
        for entry in entries:
            a, b, refs, names = blocks[entry.index]
            owner[a:b] = [entry.index] * (b - a)
            stages.append(Stage(entry, self.step_ticks, bus, a, b, refs, names,
                                 inputs[entry.index]))
        for stage in stages:
            stage.bind_sources(owner)
        recorders = []
        for obs in self.observers:
            if isinstance(obs, Recorder):
                columns = obs.variables()
                if columns is None:
                    columns = [f"{e.name}.{v.name}" for e in entries for v in e.slave.variables
                               if v.causality == "output"]
                every = 1 if obs.interval is None else self._multiple(obs.interval,
                                                                      "Recorder interval")
                units, scales = [], []
                for c in columns:
                    _, var = system.resolve(c)
                    scale = unit_scale(var)
                    scales.append(1.0 if scale is None else scale)
                    units.append(var.unit if scale in (None, 1.0) else si_unit(var.unit))
                rows = n_steps // every + 1
                need = rows * (len(columns) + 1) * 8
                if need > _MAX_RECORDING_BYTES:
                    raise ConfigurationError(
                        f"recording {len(columns)} variables in {rows} rows needs "
                        f"{need / 1e9:.3g} GB (limit {_MAX_RECORDING_BYTES / 1e9:g} GB); record "
                        "fewer variables or use a larger Recorder interval")
                obs.setup(columns, units, scales, bus, [slot[c] for c in columns], every,
                          rows, self.start_ticks, self.step_ticks)
                recorders.append(obs)
        return _Plan(bus, slot, bus_names, order, stages, recorders)

    def _initialize(self, plan: _Plan) -> None:
        """Exact initialisation at t0.

        1. Slaves with an FMI-like initialisation mode (``enter_initialization``, i.e.
           FmuSlave) instantiate, take their parameters and initial inputs, and enter it.
        2. In stepping order, each slave's connected inputs are set from its sources' current
           values (an FMU in initialisation mode computes its outputs on request); the other
           slaves (Python) then initialise from those inputs.
        3. Every connection is propagated once more, while the FMUs are still in initialisation
           mode, so that they leave it with the controllers' initial outputs at their inputs
           whatever the stepping order; then they exit initialisation mode.
        4. The values are read and every connection is propagated once more at t0.
        """
        t0 = self.start
        entries = self.system.slaves
        stages = plan.stages
        two_phase = [hasattr(e.slave, "enter_initialization") for e in entries]
        for i in plan.order:
            if two_phase[i]:
                entries[i].slave.enter_initialization(t0, dict(entries[i].parameters))
        for stage in stages:
            stage.bind()
        for i in plan.order:
            stage, entry = stages[i], entries[i]
            for j in stage.sources:
                stages[j].refresh()
            stage.set_inputs()
            if not two_phase[i]:
                self._initialize_single(entry, t0)
            stage.refresh()
        for i in plan.order:
            for j in stages[i].sources:
                stages[j].refresh()
            stages[i].set_inputs()
        for i in plan.order:
            if two_phase[i]:
                entries[i].slave.exit_initialization()
        for stage in stages:
            stage.refresh()
        for stage in stages:
            stage.set_inputs()
        for stage in stages:
            stage.refresh()
            try:
                stage.check(t0, "after initialisation")
            except SlaveError as exc:
                raise ConfigurationError(str(exc)) from None

    @staticmethod
    def _initialize_single(entry, t0: float) -> None:
        """Initial input values, then ``instantiate`` with the parameters (Python slaves)."""
        # (a String input's start text goes with the parameters: it is not a float)
        initial = {k: v for k, v in entry.parameters.items()
                   if entry.by_name[k].causality == "input" and entry.by_name[k].type != "String"}
        if initial:
            entry.slave.set_real(np.array([entry.by_name[k].ref for k in initial], dtype=np.int64),
                                 np.array(list(initial.values()), dtype=float))
        try:
            entry.slave.instantiate(t0, {k: v for k, v in entry.parameters.items()
                                         if k not in initial})
        except (ConfigurationError, SlaveError):
            raise
        except Exception as exc:  # a Python slave's own bug, reported with its name
            raise ConfigurationError(f"slave {entry.name!r} failed to initialise at "
                                     f"t = {t0:g} s: {type(exc).__name__}: {exc}") from exc

    def _loop(self, plan: _Plan, n_steps: int) -> Result:
        bus = plan.bus
        bus_view = ValueBus(bus, plan.slot, plan.names)
        events = EventRuntime(self._compiled_events, bus, plan.slot, self.system,
                              self.start_ticks)
        for obs in self.observers:
            obs.simulation_initialized(bus_view)
        ordered = [plan.stages[i] for i in plan.order]
        compiled, why = compiled_loop(self, plan, ordered, events)
        t0, h, per_second = self.start_ticks, self.step_ticks, TICKS_PER_SECOND
        error, stopped, k = None, None, 0
        if compiled is not None:
            began = _time.perf_counter()
            try:
                k = compiled.run(n_steps, t0, h)
            except (StopRequested, SlaveError, KeyboardInterrupt) as exc:
                k = compiled.k
                error, stopped = _ended_by(exc, (t0 + k * h) / per_second)
        else:
            began = _time.perf_counter()
            k, error, stopped = self._python_loop(ordered, events, n_steps, bus)
        ended = _time.perf_counter()
        wall = ended - began
        for obs in self.observers:
            obs.simulation_stopped(k, t0 + k * h)
        frames = [r.dataframe() for r in plan.recorders]
        return Result(df=frames[0] if frames else pd.DataFrame({"time": []}),
                      events=events.fired, error=error,
                      partial=error is not None or stopped is not None, steps=k,
                      stopped=stopped,
                      end_time=(t0 + k * h) / TICKS_PER_SECOND, wall_time=wall,
                      recordings=frames, loop_began=began, loop_ended=ended,
                      loop="compiled" if compiled is not None else f"python ({why})",
                      jit_time=compiled.jit_time if compiled is not None else 0.0)

    def _python_loop(self, ordered, events, n_steps: int, bus):
        """The time loop in Python (the reference; every scenario the compiled loop does
        not take): ``(steps done, error, stop request)``."""
        step = self.algorithm.stepper(ordered)
        observers = self.observers
        t0, h, per_second = self.start_ticks, self.step_ticks, TICKS_PER_SECOND
        # Finite values times zero sum to 0.0; a NaN or an infinity anywhere gives NaN: one
        # BLAS call instead of a reduction through numpy's Python-level sum.
        dot, zeros = bus.dot, np.zeros_like(bus)
        busy = events.busy
        error, stopped, k = None, None, 0
        try:
            for k in range(n_steps):
                tick = t0 + k * h
                if busy:
                    busy = events.apply(tick)
                t = tick / per_second
                try:
                    step(k, t)
                finally:
                    check = dot(zeros)
                    if check != check:
                        _blame(ordered, k, t)
                k1 = k + 1
                for obs in observers:
                    obs.step_complete(k1, tick + h)
            else:
                k = n_steps
        except (StopRequested, SlaveError, KeyboardInterrupt) as exc:
            error, stopped = _ended_by(exc, (t0 + k * h) / per_second)
        return k, error, stopped


def _ended_by(exc: BaseException, t: float) -> tuple[str | None, str | None]:
    """``(error, stop request)`` of a time loop that ``exc`` ended at ``t`` (s): a slave's
    request to terminate, a slave's failure, or Ctrl-C."""
    if isinstance(exc, StopRequested):
        return None, str(exc)
    if isinstance(exc, SlaveError):
        return str(exc), None
    return f"interrupted by the user at t = {t:.6g} s", None


def _blame(ordered, k: int, t: float) -> None:
    """Raise a SlaveError for the first slave (in stepping order) stepped at base step ``k``
    whose values are no longer finite: the origin, not the slaves its NaN flowed into."""
    for stage in ordered:
        if k % stage.decimation == 0:
            problem = stage.non_finite()
            if problem:
                raise SlaveError(stage.name, t, f"{problem} in the step from t = {t:.6g} s")
