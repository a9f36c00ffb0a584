"""Observers read, never write (OSP libcosim roles): life-cycle hooks ``simulation_initialized``
and ``step_complete``; :class:`Recorder` keeps time series in preallocated numpy arrays.

The recorded value of a variable at communication point t is the value read from its slave after
the step that ends at t (at t0: after initialisation). For an FMU that is the output at t; for a
zero-order-hold Python controller it is the output held over the interval that ends at t.
A decimated slave's values change only at the base points after its own steps (held between;
a decimated FMU's values after its step from t_k are those at t_k + n*h).
Recorded values are SI: ``df.attrs["units"]`` maps every column to its SI unit.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from cosim.errors import ConfigurationError


class ValueBus:
    """Read-only view of the current values seen by the master, for observers:
    ``values`` (raw, in each variable's declared unit), ``slot(name)`` -> index, ``names``."""

    def __init__(self, values: np.ndarray, slots: dict, names: list):
        self.values = values.view()
        self.values.flags.writeable = False
        self._slots = slots
        self.names = names

    def slot(self, name: str) -> int:
        return self._slots[name]


class Observer:
    """Base of observers. The Execution calls ``simulation_initialized(bus)`` once, after
    initialisation at t0, and ``step_complete(k, tick)`` after every base step (k = number of base
    steps done, tick = time in ns). ``bus`` is a read-only :class:`ValueBus`."""

    def variables(self) -> list[str] | None:
        """Names (``slave.variable``) this observer reads; ``None`` means all outputs."""
        return []

    def simulation_initialized(self, bus) -> None:
        """Called once at t0 after initialisation."""

    def step_complete(self, k: int, tick: int) -> None:
        """Called after base step k (time ``tick`` ns)."""

    def simulation_stopped(self, k: int, tick: int) -> None:
        """Called once when the run ends (normally or after an error)."""


class Recorder(Observer):
    """Record ``variables`` (``["plant.x", ...]``; ``None``: every output of every slave) every
    ``interval`` seconds (an integer multiple of the base step; ``None``: every base step).

    Rows are taken at t0 and at every communication point t0 + j*interval up to ``until``, into
    arrays preallocated by ``simulation_initialized``. ``dataframe()`` gives a pandas DataFrame
    with column ``time`` (s) and one column per variable (SI), units in ``df.attrs["units"]``;
    only the rows recorded so far (a failed run keeps its data up to the last good point).
    """

    def __init__(self, variables: list[str] | None = None, interval: float | str | None = None):
        if variables is not None and (isinstance(variables, str) or not all(
                isinstance(v, str) for v in variables)):
            raise ConfigurationError(f"Recorder variables must be a list of 'slave.variable' "
                                     f"names, got {variables!r}")
        self._names = None if variables is None else list(dict.fromkeys(variables))
        self.interval = interval
        self.columns: list[str] = []
        self.units: dict[str, str] = {}
        self._rows = 0
        self._data = np.zeros((0, 0))
        self._scales = np.zeros(0)
        self._start = self._step = 0

    def variables(self) -> list[str] | None:
        return self._names

    def setup(self, columns: list[str], units: list[str], scales: np.ndarray,
              source: np.ndarray, slots: np.ndarray, every: int, capacity: int,
              start_tick: int, step_ticks: int) -> None:
        """Called by the Execution before ``simulation_initialized``: resolved ``columns`` with
        their SI ``units``, ``scales`` to SI, the value array ``source`` and the ``slots`` read
        from it, a row every ``every`` base steps, ``capacity`` rows."""
        self.columns = list(columns)
        self.units = {"time": "s", **dict(zip(columns, units))}
        self._scales = np.asarray(scales, dtype=float)
        self._source = source
        self._slots = np.asarray(slots, dtype=np.intp)
        self._every = every
        self._start, self._step = start_tick, step_ticks
        self._data = np.zeros((capacity, len(columns)))
        self._rows = 0

    def simulation_initialized(self, bus) -> None:
        self._record(0)

    def step_complete(self, k: int, tick: int) -> None:
        if k % self._every == 0:
            self._record(k)

    #: The compiled loop (:mod:`cosim.master.compiled`) may take this class's rows into its
    #: array itself (row j: the values at the slots after base step j * every) and hand the
    #: count over with ``compiled_sync`` after each segment. Read from the class's own body,
    #: never inherited: a subclass that records differently takes the Python loop unless it
    #: says so too.
    compiled_rows = True

    def compiled_sync(self, rows: int) -> None:
        """The compiled loop has taken rows up to ``rows`` (exclusive)."""
        self._rows = rows

    def _record(self, k: int) -> None:
        # Row j is always base step j * every (rows are taken at every such step), so only
        # the values are stored.
        row = self._rows
        self._source.take(self._slots, out=self._data[row])
        self._rows = row + 1

    def dataframe(self) -> pd.DataFrame:
        """Recorded rows as a DataFrame (see class docstring); times t0 + k*h from integer
        ticks of 1 ns (``cosim.master.ticks.TICKS_PER_SECOND``)."""
        n = self._rows
        # One block, column by column (time first), made with one allocation and no copy:
        # a frame built from the rows and a time column inserted after cost two more copies.
        block = np.empty((len(self.columns) + 1, n))
        np.divide(self._start + np.arange(n, dtype=np.int64) * (self._every * self._step), 1e9,
                  out=block[0])
        np.multiply(self._data[:n].T, self._scales[:, None], out=block[1:])
        df = pd.DataFrame(block.T, columns=["time", *self.columns], copy=False)
        df.attrs["units"] = dict(self.units)
        return df
