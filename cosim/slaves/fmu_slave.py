"""An FMU as a slave: FMI 2.0 and FMI 3.0 Co-Simulation over fmpy (docs/design.md section 3).

::

    plant = FmuSlave("fmus/build/amb3dof.fmu")
    plant.variables             # every scalar variable the master can move, units in SI

The slave is split by role: :mod:`cosim.slaves.fmu_variables` reads the modelDescription into
variables (types, SI units, what cosim cannot use and why), :mod:`cosim.slaves.fmu_values`
moves their values (the per-step readers and writers), this module runs the FMU's life cycle.
``declared_units`` keeps the FMU's own unit names; a unit cosim does not know keeps its name as
``Variable.unit`` (listed in ``unknown_units``, its values unconverted): a scenario that uses
such a variable without a map entry saying what the unit is, is refused
(:func:`cosim.interop.mapping.unknown_unit`).

Life cycle (FMI): ``enter_initialization(t0, parameters)`` instantiates, sets the parameters
and initial values and enters initialisation mode; the master then sets connected inputs;
``exit_initialization()`` ends it. ``instantiate`` does both. ``do_step`` maps an FMU error
status to :class:`cosim.errors.SlaveError` quoting the FMU's last log messages; errors during
initialisation (an FMU rejecting a parameter) are :class:`cosim.errors.ConfigurationError`.

For the master's hot path, ``native_fmi2(refs)`` hands out the FMU's own C functions (all-Real
FMI 2.0 slaves); the others step through ``real_reader``/``real_writer``.

Model-Exchange-only FMUs are run by :class:`cosim.slaves.me_slave.ModelExchangeSlave`;
``open_fmu(path)`` picks the right class from the modelDescription.
"""
from __future__ import annotations

import ctypes
import logging
import math
import shutil
from collections import deque
from functools import partial
from pathlib import Path

import numpy as np

from cosim.errors import ConfigurationError, SlaveError, StopRequested
from cosim.names import unknown
from cosim.slaves import fmu_kept
from cosim.slaves.base import Slave, Variable
from cosim.slaves.fmu_binding import lazy_class
from cosim.slaves.fmu_values import FmuValues
from cosim.slaves.fmu_variables import _REAL_TYPES, ModelVariables
from cosim.slaves.typed import WIDE, ExactValues

#: FMU messages go to this logger (the run log, see cosim.scenario.run_resolved), one record
#: per message: "<slave> [<status>] <category>: <text>".
_LOG = logging.getLogger("cosim.fmu")
_LOG_LEVELS = {"OK": logging.INFO, "WARNING": logging.WARNING, "DISCARD": logging.WARNING,
               "ERROR": logging.ERROR, "FATAL": logging.CRITICAL, "PENDING": logging.INFO}
_LEVELS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]


def _check_archive(path: Path) -> None:
    """Refuse archives that are not zip files, exceed the limits of
    :class:`cosim.fmu_archive.ArchiveLimits` or whose members would land outside the extraction
    folder, before anything is parsed or extracted."""
    from cosim.fmu_archive import check_archive
    check_archive(path)


class FmuSlave(FmuValues, Slave):
    """An FMI 2.0 / 3.0 Co-Simulation FMU.

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file.
    instance_name : str, optional
        FMI instance name (default: the slave name given by the Execution, else the model name).
    model_description : fmpy.model_description.ModelDescription, optional
        The FMU's modelDescription.xml already read (by :func:`open_fmu`), so that it is read
        once per process.
    """

    #: Attribute of fmpy's ModelDescription holding the interface this class drives.
    interface = "coSimulation"
    interface_label = "Co-Simulation"

    def __init__(self, path: str | Path, instance_name: str | None = None,
                 model_description=None, kept=None):
        self.path = Path(path)
        if not self.path.is_file():
            raise ConfigurationError(f"FMU file {str(self.path)!r} does not exist")
        _check_archive(self.path)
        md, facts, table = _description(self.path, model_description, kept)
        if facts.fmiVersion not in _REAL_TYPES:
            raise ConfigurationError(f"FMU {self.path.name!r} is FMI {facts.fmiVersion}; "
                                     "FmuSlave supports FMI 2.0 and 3.0 Co-Simulation")
        if getattr(facts, self.interface) is None:
            offered = [label for attr, label in (("coSimulation", "Co-Simulation"),
                                                 ("modelExchange", "Model Exchange"))
                       if getattr(facts, attr, None) is not None]
            if getattr(facts, "scheduledExecution", None) is not None:
                offered.append("Scheduled Execution")
            if not offered or offered == ["Scheduled Execution"]:
                raise ConfigurationError(
                    f"FMU {self.path.name!r} offers "
                    f"{'only Scheduled Execution (FMI 3.0 clocks)' if offered else 'no interface'}"
                    ", which cosim does not drive; it runs FMUs with Co-Simulation or Model "
                    "Exchange")
            other = "me" if "Model Exchange" in offered else "cs"
            raise ConfigurationError(
                f"FMU {self.path.name!r} has no {self.interface_label} interface (it offers "
                f"{' and '.join(offered)}): use interface = \"{other}\"")
        self._model_description = md
        self.facts = facts
        self.fmi_version = facts.fmiVersion
        self._fmi3 = facts.fmiVersion == "3.0"
        self.guid = facts.guid
        self.instance_name = instance_name
        self.log: deque[str] = deque(maxlen=200)
        self._fmu = None
        self._unzip: str | None = None
        self._shared = False     # _unzip is the shared extraction (released, not removed)
        self.warnings, self.unknown_units = table.warnings, table.unknown_units
        self.declared_units = table.declared_units
        self._typed = table.typed            # ref -> (FMI type, value reference)
        self.strings = table.strings         # String parameter or input -> value reference
        self.unsupported = table.unsupported  # name -> why cosim cannot use it
        self._elements = table.elements      # ref -> (type, vr, index, size)
        self.arrays = table.arrays           # FMI 3.0 array -> its element names
        self._variables, self._scale, self._offset = table.variables, table.scale, table.offset
        self.string_outputs = table.string_outputs   # String output -> value reference
        self.exact = ExactValues(self._typed, self._elements)  # Int64/UInt64, unrounded
        self._links: dict[int, tuple] = {}     # Int64/UInt64 input -> exact source
        self._by_name = {v.name: v for v in self._variables}

    @property
    def model_description(self):
        """fmpy's parsed modelDescription, read when first asked for: a run's slave is built
        from the kept table and facts alone (:mod:`cosim.slaves.fmu_kept`)."""
        if self._model_description is None:
            from cosim.fmu_archive import read_model_description
            self._model_description = read_model_description(str(self.path))
        return self._model_description

    @property
    def variables(self) -> list[Variable]:
        return self._variables

    # -- life cycle ---------------------------------------------------------------------------

    def _log_fmi2(self, component, instance_name, status, category, message):
        self._log_message(status, category, message)

    def _log_fmi3(self, environment, status, category, message):
        self._log_message(status, category, message)

    def _log_message(self, status, category, message):
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        label = _LEVELS[status] if 0 <= status < len(_LEVELS) else str(status)
        self.log.append(f"[{label}] {text}")
        cat = category.decode("utf-8", "replace") if isinstance(category, bytes) else category
        _LOG.log(_LOG_LEVELS.get(label, logging.INFO), "%s [%s] %s: %s", self.name, label,
                 cat or "-", text)

    def last_messages(self, n: int = 5) -> str:
        """The FMU's last ``n`` log messages, for error reports."""
        return " | ".join(list(self.log)[-n:])

    def _fail(self, what: str, exc: Exception, named: bool = True) -> str:
        messages = self.last_messages()
        who = f"slave {self.name!r} (FMU {self.path.name!r})" if named and \
            self.name != "slave" else f"FMU {self.path.name!r}"
        return f"{who}: {what} failed ({exc})" + (
            f"; FMU says: {messages}" if messages else "")

    def _fmu_class(self):
        """The fmpy class of this interface and FMI version, binding each FMI function on its
        first call (:mod:`cosim.slaves.fmu_binding`: 1 ms less per instance)."""
        if self.fmi_version == "2.0":
            from fmpy.fmi2 import FMU2Slave
            return lazy_class(FMU2Slave)
        from fmpy.fmi3 import FMU3Slave
        return lazy_class(FMU3Slave)

    def enter_initialization(self, start_time: float, parameters: dict[str, float]) -> None:
        """Extract, instantiate, set ``parameters`` (name -> SI value; parameters and initial
        input values) and enter initialisation mode at ``start_time`` (s)."""
        from cosim.fmu_archive import shared_extraction

        missing = [k for k in parameters if k not in self._by_name]
        if missing and missing[0] in self.unsupported:
            raise ConfigurationError(f"FMU {self.path.name!r}: {missing[0]!r} is "
                                     f"{self.unsupported[missing[0]]}")
        if missing:
            raise ConfigurationError(unknown("parameter", missing[0], f"FMU {self.path.name!r}",
                                             self._by_name))
        try:
            # One extraction per FMU file content, shared between runs and processes.
            self._unzip, self._shared = shared_extraction(self.path)
            facts = self.facts
            name = self.instance_name or (self.name if self.name != "slave" else facts.modelName)
            common = dict(guid=facts.guid, unzipDirectory=self._unzip,
                          modelIdentifier=getattr(facts, self.interface).modelIdentifier,
                          instanceName=name)
            fmu_class = self._fmu_class()
            if self.fmi_version == "2.0":
                from fmpy.fmi2 import (calloc, fmi2CallbackAllocateMemoryTYPE,
                                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                                       fmi2CallbackLoggerTYPE, free)
                from fmpy.logging import addLoggerProxy

                callbacks = fmi2CallbackFunctions()
                callbacks.logger = fmi2CallbackLoggerTYPE(self._log_fmi2)
                callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
                callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
                addLoggerProxy(ctypes.byref(callbacks))
                self._callbacks = callbacks
                self._fmu = fmu_class(**common)
                # Logging on: the FMU's messages go to the run log and into every error.
                self._fmu.instantiate(callbacks=callbacks, loggingOn=True)
                self._fmu.setupExperiment(startTime=start_time)
            else:
                self._fmu = fmu_class(**common)
                self._fmu.instantiate(loggingOn=True, logMessage=self._log_fmi3)
        except Exception as exc:
            self.terminate()
            raise ConfigurationError(self._fail("instantiation", exc)) from None
        texts = {self.strings[k]: str(v) for k, v in parameters.items() if k in self.strings}
        parameters = {k: v for k, v in parameters.items() if k not in self.strings}
        if texts:
            try:
                self._access().set_strings(texts)
            except Exception as exc:
                self.terminate()
                raise ConfigurationError(self._fail("setting String parameters", exc)) from None
        # Int64/UInt64 values given as integers are set exactly (a float rounds beyond 2**53).
        exact = {self._by_name[k].ref: v for k, v in parameters.items()
                 if self._by_name[k].type in WIDE and isinstance(v, int)
                 and not isinstance(v, bool)}
        if exact:
            try:
                self._access().set_exact(exact)
            except Exception as exc:
                self.terminate()
                raise ConfigurationError(self._fail("setting 64-bit integer parameters",
                                                    exc)) from None
            parameters = {k: v for k, v in parameters.items()
                          if self._by_name[k].ref not in exact}
        if parameters:
            refs = np.array([self._by_name[k].ref for k in parameters], dtype=np.int64)
            try:
                self.real_writer(refs)(np.array([float(v) for v in parameters.values()]))
            except Exception as exc:
                names = ", ".join(parameters)
                self.terminate()
                raise ConfigurationError(self._fail(f"setting {names}", exc)) from None
        try:
            if self.fmi_version == "2.0":
                self._fmu.enterInitializationMode()
            else:
                self._fmu.enterInitializationMode(startTime=start_time)
        except Exception as exc:
            self.terminate()
            raise ConfigurationError(self._fail("enterInitializationMode", exc)) from None
        self._component = self._fmu.component

    def exit_initialization(self) -> None:
        """Leave initialisation mode (FMU ready to step)."""
        try:
            self._fmu.exitInitializationMode()
        except Exception as exc:
            self.terminate()
            raise ConfigurationError(self._fail("exitInitializationMode", exc)) from None
        # doStep through the FMU's own C function on preallocated ctypes arguments, our own
        # status check (fmpy's call wrapper allocates per call): nothing allocated per step
        from cosim.slaves.typed_access import raw_function

        self._t, self._h = ctypes.c_double(), ctypes.c_double()
        component = ctypes.c_void_p(self._fmu.component)
        if self._fmi3:
            # eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime
            self._flags = [ctypes.c_bool() for _ in range(3)]
            self._last_time = ctypes.c_double()
            self._flag_refs = tuple(ctypes.byref(f) for f in self._flags) + (
                ctypes.byref(self._last_time),)
            self._step_call = partial(raw_function(self._fmu, "fmi3DoStep"), component,
                                      self._t, self._h, ctypes.c_bool(True), *self._flag_refs)
        else:
            self._step_call = partial(raw_function(self._fmu, "fmi2DoStep"), component,
                                      self._t, self._h, ctypes.c_int(1))

    def instantiate(self, start_time: float, parameters: dict[str, float]) -> None:
        self.enter_initialization(start_time, parameters)
        self.exit_initialization()

    def do_step(self, t: float, h: float) -> None:
        self._t.value = t
        self._h.value = h
        status = self._step_call()
        if status > 1:
            from fmpy.fmi1 import FMICallException

            if self._terminated():
                raise self._stop_request(t)
            exc = FMICallException(function="fmi3DoStep" if self._fmi3 else "fmi2DoStep",
                                   status=status)
            raise SlaveError(self.name, t, self._fail(f"doStep(t={t:.9g}, h={h:.9g})", exc,
                                                      named=False))
        if self._fmi3 and self._flags[1].value:
            raise self._stop_request(t)

    def _terminated(self) -> bool:
        """True if an FMI 2.0 Co-Simulation FMU whose doStep returned fmi2Discard says it has
        terminated (fmi2GetBooleanStatus(fmi2Terminated)): a request, not a failure."""
        if self._fmi3 or self._fmu is None or self.interface != "coSimulation":
            return False
        try:
            from fmpy.fmi2 import fmi2Terminated
            return bool(self._fmu.getBooleanStatus(fmi2Terminated))
        except Exception:  # noqa: BLE001 - an FMU without the status query did not ask
            return False

    def _stop_request(self, t: float) -> StopRequested:
        messages = self.last_messages()
        return StopRequested(self.name, t, f"FMU {self.path.name!r} asked to terminate the "
                             "simulation" + (f"; FMU says: {messages}" if messages else ""))

    def terminate(self) -> None:
        fmu, self._fmu = self._fmu, None
        if fmu is not None:
            try:
                fmu.terminate()
            except Exception:  # noqa: BLE001 - a broken instance is still freed below
                pass
            try:
                fmu.freeInstance()
            except Exception:  # noqa: BLE001
                pass
        if self._unzip is not None:
            if self._shared:
                from cosim.fmu_archive import release_extraction
                release_extraction(self._unzip)
            else:
                shutil.rmtree(self._unzip, ignore_errors=True)
            self._unzip = None

    def __del__(self):
        try:
            self.terminate()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    def native_fmi2(self, refs) -> tuple | None:
        """``(component, fmi2GetReal, fmi2SetReal, fmi2DoStep)``: the FMU's own C functions
        for a master that calls them on its own preallocated buffers. They are fresh ctypes
        function pointers without argument types, so every argument must be a ctypes object
        (``c_void_p`` component, ``c_size_t``, ``c_double``, arrays, pointers): ctypes then
        passes them without conversion, about half the cost of fmpy's typed calls. They return
        the FMI status. ``None`` when the plain calls would be wrong for ``refs``: FMI 3.0, a
        subclass with its own stepping or value access, or a unit conversion on one of
        ``refs``."""
        cls = type(self)
        if self._fmi3 or self._fmu is None or cls.do_step is not FmuSlave.do_step or \
                cls.real_reader is not FmuSlave.real_reader or \
                cls.real_writer is not FmuSlave.real_writer or \
                self._conversion(refs)[0] is not None or self._split(refs) is not None:
            return None
        from cosim.slaves.typed_access import raw_function

        return (ctypes.c_void_p(self._fmu.component),
                *(raw_function(self._fmu, name)
                  for name in ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep")))

    def call_failed(self, function: str, status: int, t: float, what: str) -> SlaveError:
        """The error for an FMI ``function`` that returned ``status`` at ``t`` while doing
        ``what`` (``"doStep(t=..., h=...)"``), with the FMU's last log messages."""
        from fmpy.fmi1 import FMICallException

        if function == "fmi2DoStep" and status == 2 and self._terminated():
            return self._stop_request(t)
        exc = FMICallException(function=function, status=status)
        return SlaveError(self.name, t, self._fail(what, exc, named=False))

    # -- state --------------------------------------------------------------------------------

    def get_state(self):
        """FMU state handle (requires canGetAndSetFMUstate); free it with ``free_state``."""
        self._require_state()
        if self.fmi_version == "2.0":
            return self._fmu.getFMUstate()
        return self._fmu.getFMUState()

    def set_state(self, state) -> None:
        self._require_state()
        if self.fmi_version == "2.0":
            self._fmu.setFMUstate(state)
        else:
            self._fmu.setFMUState(state)

    def free_state(self, state) -> None:
        """Release a state handle returned by ``get_state``."""
        if self._fmu is None:
            return
        if self.fmi_version == "2.0":
            self._fmu.freeFMUstate(state)
        else:
            self._fmu.freeFMUState(state)

    def _require_state(self) -> None:
        if not getattr(self.facts, self.interface).canGetAndSetFMUstate:
            raise NotImplementedError(f"FMU {self.path.name!r} cannot get and set its state "
                                      "(canGetAndSetFMUstate is false)")
        if self._fmu is None:
            raise SlaveError(self.name, math.nan, f"FMU {self.path.name!r} is not instantiated")


def interface_problem(path: str | Path, interface: str, model_description=None) -> str | None:
    """Why the FMU at ``path`` cannot run through ``interface`` (``"cs"`` or ``"me"``), or
    None (``model_description``: the modelDescription.xml if already read, or its
    :class:`cosim.slaves.fmu_kept.Facts`)."""
    from cosim.fmu_archive import read_model_description

    if not Path(path).is_file():
        raise ConfigurationError(f"FMU file {str(path)!r} does not exist")
    _check_archive(Path(path))
    try:
        md = model_description or read_model_description(str(path), validate=False)
    except Exception:  # noqa: BLE001 - FmuSlave reports the unreadable archive properly
        return None
    offered = [k for k, a in (("cs", md.coSimulation), ("me", md.modelExchange)) if a is not None]
    if interface not in offered:
        names = {"cs": "Co-Simulation", "me": "Model Exchange"}
        return (f"FMU {Path(path).name!r} has no {names[interface]} interface (it offers "
                f"{' and '.join(names[k] for k in offered) or 'none'}); interface = "
                f"{' or '.join(repr(k) for k in offered) or '-'}")
    return None


def open_fmu(path: str | Path, instance_name: str | None = None,
             interface: str | None = None, model_description=None) -> FmuSlave:
    """The slave for ``path``: ``FmuSlave`` (Co-Simulation) or ``ModelExchangeSlave`` (the
    master integrates it with CVODE). ``interface`` ``"cs"`` or ``"me"`` chooses; by default
    Co-Simulation if the FMU has it. The modelDescription.xml is read once, here, unless
    ``model_description`` gives it already read or its table and facts are kept
    (:mod:`cosim.slaves.fmu_kept`)."""
    if interface is not None and interface not in ("cs", "me"):
        raise ConfigurationError(f"interface must be 'cs' or 'me', got {interface!r}")
    if not Path(path).is_file():
        raise ConfigurationError(f"FMU file {str(path)!r} does not exist")
    _check_archive(Path(path))
    kept = _description(Path(path), model_description)
    facts = kept[1]
    if interface is not None:
        problem = interface_problem(path, interface, facts)
        if problem:
            raise ConfigurationError(problem)
    elif facts.coSimulation is None and facts.modelExchange is not None:
        interface = "me"
    if interface == "me":
        from cosim.slaves.me_slave import ModelExchangeSlave
        # (it reads the description itself, when it leaves initialisation)
        return ModelExchangeSlave(path, instance_name, model_description=kept[0])
    return FmuSlave(path, instance_name, kept=kept)


def _description(path: Path, model_description=None, kept=None):
    """``(description or None, facts, variable table)`` of the FMU ``path``: from ``kept``
    (what :func:`open_fmu` found), from ``model_description`` (already read), from the kept
    table (:mod:`cosim.slaves.fmu_kept`; no description read) or else from the description
    read and validated now, whose table is then kept for the next process."""
    if kept is not None:
        return kept
    if model_description is not None:
        return (model_description, fmu_kept.Facts.of(model_description),
                ModelVariables(model_description))
    found = fmu_kept.load(path)
    if found is not None:
        return (None, *found)
    from cosim.fmu_archive import read_model_description
    try:
        md = read_model_description(str(path))
    except Exception as exc:  # fmpy raises many kinds for a bad archive or XML
        raise ConfigurationError(f"FMU {path.name!r}: cannot read modelDescription.xml: "
                                 f"{exc}") from None
    facts, table = fmu_kept.Facts.of(md), ModelVariables(md)
    fmu_kept.keep(path, facts, table)
    return md, facts, table
