"""Base class of controllers (and small helpers such as the track) written in Python.

A subclass declares its ports and parameters with units and implements ``step``:

    class Gain(PythonSlave):
        inputs = (Port("x", "m"),)
        outputs = (Port("i_cmd_x", "A"),)
        parameters = (Param("k", 1000.0, "A/m", "gain"),)

        def step(self, t, h):
            self.out[0] = -self.p.k * self.inp[0]

``self.inp`` and ``self.out`` are numpy views in declaration order; ``self.p`` holds parameter
values (SI floats) by name. ``step(t, h)`` runs once per communication step of this slave: it
samples the inputs at ``t`` and sets outputs that are held until the next step (zero-order hold).

``self.inp_items`` and ``self.out_items`` are memoryviews of the same memory, for a step that
reads and writes single Python floats (an item of a memoryview costs half a numpy item's
access; making a memoryview costs as much as six item writes, so it is made once). All four
views are made with the slave's ``values`` array, which the slave keeps for its life
(``set_state`` restores into it; a deep copy or pickle makes them again on the copy's).

A String port (``Port("mode", type="String", start="idle")``) carries text, beside the float
bus: its current text is ``self.text["mode"]`` (the step reads its String inputs there and
writes its String outputs there; the dict is the slave's for the whole run). String inputs and
outputs connect to String outputs and inputs of FMUs and other Python slaves
(:mod:`cosim.interop.string_links`); String outputs are recorded as text columns.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from functools import partial
from types import SimpleNamespace

import numpy as np

from cosim.errors import ConfigurationError
from cosim.names import unknown
from cosim.slaves.base import Slave, Variable


@dataclass(frozen=True)
class Port:
    """An input or output of a Python slave: name, SI unit, start value (SI, or the start text
    of a String port), description, type (``"Real"`` or ``"String"``)."""

    name: str
    unit: str = ""
    start: float | str = 0.0
    description: str = ""
    type: str = "Real"


@dataclass(frozen=True)
class Param:
    """A parameter of a Python slave: name, default (SI), SI unit, description."""

    name: str
    default: float
    unit: str = ""
    description: str = ""


class PythonSlave(Slave):
    """A slave implemented in Python with the FMU life cycle. Subclasses set ``inputs``,
    ``outputs``, ``parameters`` and implement ``step``; optionally ``initialize`` (outputs at the
    start time) and ``check_parameters`` (raise ``ConfigurationError`` naming the parameter)."""

    inputs: tuple[Port, ...] = ()
    outputs: tuple[Port, ...] = ()
    parameters: tuple[Param, ...] = ()

    @classmethod
    def declared_variables(cls) -> list[Variable]:
        """The variables the class declares, known without constructing a slave (the scenario
        resolver reads them here, so a run constructs each Python slave once): parameters,
        numeric inputs, numeric outputs in that order of value references, then the String
        inputs with negative references (never on the bus, as an FMU's). String outputs are
        not variables: :meth:`declared_string_outputs`."""
        for q in cls.inputs + cls.outputs:
            if q.type not in ("Real", "String"):
                raise ConfigurationError(f"{cls.__name__} port {q.name!r}: type must be "
                                         f"'Real' or 'String', got {q.type!r}")
        params = list(cls.parameters)
        inputs = [q for q in cls.inputs if q.type != "String"]
        outputs = [q for q in cls.outputs if q.type != "String"]
        text_in = [q for q in cls.inputs if q.type == "String"]
        return (
            [Variable(p.name, i, "parameter", p.unit, float(p.default), "tunable", p.description)
             for i, p in enumerate(params)]
            + [Variable(q.name, len(params) + i, "input", q.unit, float(q.start), "continuous",
                        q.description) for i, q in enumerate(inputs)]
            + [Variable(q.name, len(params) + len(inputs) + i, "output", q.unit,
                        float(q.start), "continuous", q.description)
               for i, q in enumerate(outputs)]
            + [Variable(q.name, -1 - i, "input", "", _text(q.start), "discrete",
                        q.description, "", "String") for i, q in enumerate(text_in)]
        )

    @classmethod
    def declared_string_outputs(cls) -> dict[str, int]:
        """String output name -> its index among the String outputs (listed apart from the
        variables, as an FMU's are)."""
        return {q.name: i for i, q in enumerate(q for q in cls.outputs if q.type == "String")}

    def __init__(self, **parameters: float):
        params = list(self.parameters)
        self._variables = self.declared_variables()
        self.values = np.array([v.start for v in self._variables if v.type != "String"],
                               dtype=float)
        self._bind_views()
        text = [q for q in self.inputs + self.outputs if q.type == "String"]
        self.strings = {v.name: v.ref for v in self._variables if v.type == "String"}
        self.string_outputs = self.declared_string_outputs()
        self.text = {q.name: _text(q.start) for q in text}
        self._param_ref = {p.name: i for i, p in enumerate(params)}
        self._set_parameters(parameters)

    def _bind_views(self) -> None:
        """``inp``, ``out`` and their memoryviews ``inp_items``, ``out_items`` on ``values``."""
        n_p = len(self.parameters)
        n_i = sum(1 for q in self.inputs if q.type != "String")
        self.inp = self.values[n_p:n_p + n_i]
        self.out = self.values[n_p + n_i:]
        self.inp_items = memoryview(self.inp)
        self.out_items = memoryview(self.out)

    def __getstate__(self):
        # A deep copy or pickle of the whole slave: the views are made again on the copy's
        # own values (a memoryview cannot be copied, and a copied numpy view would be
        # detached from the copied values).
        return {k: v for k, v in self.__dict__.items() if k not in _VIEWS}

    def __setstate__(self, state) -> None:
        self.__dict__.update(state)
        self._bind_views()

    @property
    def variables(self) -> list[Variable]:
        return self._variables

    def _set_parameters(self, parameters: dict[str, float]) -> None:
        for key, value in parameters.items():
            if key in self.strings:   # a String input's start text
                self.text[key] = str(value)
                continue
            if key not in self._param_ref:
                raise ConfigurationError(unknown("parameter", key, f"slave {self.name!r}",
                                                 self._param_ref))
            self.values[self._param_ref[key]] = float(value)
        self._refresh_p()

    def _refresh_p(self) -> None:
        self.p = SimpleNamespace(**{k: float(self.values[i]) for k, i in self._param_ref.items()})

    def instantiate(self, start_time: float, parameters: dict[str, float]) -> None:
        self._set_parameters(parameters)
        self.check_parameters()
        self.initialize(start_time)

    def check_parameters(self) -> None:
        """Raise ``ConfigurationError`` naming the parameter if a value is invalid."""

    def initialize(self, start_time: float) -> None:
        """Set outputs valid at ``start_time`` (default: the declared start values)."""

    def set_real(self, refs: np.ndarray, values: np.ndarray) -> None:
        self.values[refs] = values
        if len(refs) and np.min(refs) < len(self._param_ref):
            self._refresh_p()
            self.parameters_changed()

    def parameters_changed(self) -> None:
        """Called after a parameter was set during the run (a scenario event)."""

    def get_real(self, refs: np.ndarray) -> np.ndarray:
        return self.values[refs]

    def do_step(self, t: float, h: float) -> None:
        self.step(t, h)

    def step(self, t: float, h: float) -> None:
        """Sample ``self.inp`` at ``t`` and set ``self.out`` for the interval [t, t + h)."""
        raise NotImplementedError

    def string_reader(self, names: list[str]):
        """A function returning the current texts of the String outputs ``names``."""
        for n in names:
            self._text_port(n, self.string_outputs, "output")
        text = self.text
        return lambda: [text[n] for n in names]

    def text_reader(self, name: str):
        """A function returning the current text of the String output ``name`` (the str
        itself: nothing is allocated)."""
        self._text_port(name, self.string_outputs, "output")
        return partial(self.text.__getitem__, name)

    def bytes_reader(self, name: str):
        """A function returning the current text of the String output ``name`` as UTF-8
        bytes (for the conditions of :mod:`cosim.master.conditions`), encoded only when the
        step wrote another str."""
        read, last = self.text_reader(name), [None, b""]

        def read_bytes() -> bytes:
            text = read()
            if text is not last[0]:
                last[0], last[1] = text, text.encode()
            return last[1]
        return read_bytes

    def text_writer(self, name: str):
        """A function ``write(text)`` setting the String input ``name`` in ``self.text``."""
        self._text_port(name, self.strings, "input")
        return partial(self.text.__setitem__, name)

    def _text_port(self, name: str, table: dict, what: str) -> None:
        if name not in table:
            raise ConfigurationError(unknown(f"String {what}", name, f"slave {self.name!r}",
                                             table))

    def get_state(self):
        return copy.deepcopy({k: v for k, v in self.__dict__.items() if k not in _VIEWS})

    def set_state(self, state) -> None:
        # Restored into the same ``values`` array and ``text`` dict: the master holds views of
        # them for the run, and so do ``inp``, ``out`` and their memoryviews.
        values, text = self.values, self.text
        self.__dict__.update(copy.deepcopy(state))
        values[:] = self.values
        text.clear()
        text.update(self.text)
        self.values, self.text = values, text


#: The attributes that are views of ``values`` (made by ``_bind_views``, never snapshotted).
_VIEWS = ("inp", "out", "inp_items", "out_items")


def _text(start) -> str:
    """The start text of a String port (a numeric default start counts as none)."""
    return start if isinstance(start, str) else ""
