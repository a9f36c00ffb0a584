"""The slave contract that the master relies on, for FMUs and Python objects alike.

Life cycle (mirrors FMI Co-Simulation):

    slave.instantiate(start_time, parameters)   # parameters and initial values set before
                                                # initialisation ends; outputs valid at start_time
    loop:  slave.set_real(refs, values)         # inputs
           slave.do_step(t, h)                  # advance from t to t + h
           slave.get_real(refs)                 # outputs at t + h
    slave.terminate()

Values are addressed by integer references (``Variable.ref``) so the per-step hot path does no
name look-ups; the master resolves names to references once, before the run.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

@dataclass(frozen=True, init=False)
class Variable:
    """One real-valued variable of a slave.

    Parameters
    ----------
    name : str
        Name inside the slave (``x``, ``i_cmd_x``, ``kp``).
    ref : int
        Reference used by ``get_real``/``set_real`` (an FMU value reference).
    causality : str
        One of ``parameter``, ``input``, ``output``, ``local``, ``independent``,
        ``calculatedParameter``.
    unit : str
        SI unit string as declared (``m``, ``A``, ``rad/s``); ``""`` for dimensionless.
    start : float or None
        Start value, if declared.
    variability : str
        ``fixed``, ``tunable``, ``discrete`` or ``continuous``.
    description : str
        One line for listings and reports.
    type : str
        FMI type (``Real``, ``Integer``, ``Boolean``, ``Enumeration``, ``String``; FMI 3.0
        ``Float64``, ``Float32``, ``Int8`` .. ``UInt64``); see :mod:`cosim.slaves.typed`.
    initial : str
        FMI ``initial`` (``exact``, ``approx``, ``calculated``) or ``""`` if not declared: an
        output or state with ``exact``/``approx`` takes a start value before initialisation.
    items : tuple of (str, int)
        The items (name, value) of an Enumeration variable's type, in declaration order;
        empty for the other types.
    """

    name: str
    ref: int
    causality: str
    unit: str = ""
    start: float | None = None
    variability: str = "continuous"
    description: str = ""
    initial: str = ""
    type: str = "Real"
    items: tuple = ()

    def __init__(self, name: str, ref: int, causality: str, unit: str = "",
                 start: float | None = None, variability: str = "continuous",
                 description: str = "", initial: str = "", type: str = "Real",
                 items: tuple = ()):
        # The fields in one update of the instance's dict, where the frozen dataclass's own
        # __init__ sets each through object.__setattr__ (2.3 us a variable, 0.8 us here; a
        # liftoff's set-up makes about 150). The defaults are the fields' (tested).
        self.__dict__.update(name=name, ref=ref, causality=causality, unit=unit, start=start,
                             variability=variability, description=description,
                             initial=initial, type=type, items=items)

    @property
    def settable_start(self) -> bool:
        """Whether a scenario may give this variable's start value: parameters and inputs, and
        (FMI 2.0 / 3.0) outputs and locals with ``initial="exact"`` or ``"approx"``."""
        if self.causality in ("parameter", "input"):
            return True
        return self.causality in ("output", "local") and self.initial in ("exact", "approx") \
            and self.variability != "constant"


class Slave(ABC):
    """A co-simulation participant. Subclasses: ``FmuSlave`` and ``PythonSlave``."""

    #: Name given by the System when the slave is added (used in error messages).
    name: str = "slave"

    @property
    @abstractmethod
    def variables(self) -> list[Variable]:
        """All variables of the slave, in a fixed order."""

    def variable(self, name: str) -> Variable:
        """The variable called ``name``; raises ``KeyError`` if there is none."""
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)

    @abstractmethod
    def instantiate(self, start_time: float, parameters: dict[str, float]) -> None:
        """Create the instance, apply ``parameters`` (name -> SI value) and initial values, and
        finish initialisation, so that outputs are valid at ``start_time``."""

    @abstractmethod
    def set_real(self, refs: np.ndarray, values: np.ndarray) -> None:
        """Set the variables ``refs`` to ``values`` (SI)."""

    @abstractmethod
    def get_real(self, refs: np.ndarray) -> np.ndarray:
        """Values of the variables ``refs`` (SI)."""

    @abstractmethod
    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` (s). Raises ``cosim.errors.SlaveError`` on failure."""

    def get_state(self):
        """An opaque snapshot of the full state (for rollback and linearisation)."""
        raise NotImplementedError(f"slave {self.name!r} cannot save its state")

    def set_state(self, state) -> None:
        """Restore a snapshot taken by ``get_state``."""
        raise NotImplementedError(f"slave {self.name!r} cannot restore its state")

    def terminate(self) -> None:
        """Release the instance. Safe to call twice."""
