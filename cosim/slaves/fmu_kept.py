"""What a run needs of an FMU's modelDescription, kept for the next process: the variable table
(:class:`cosim.slaves.fmu_variables.ModelVariables`) and the few facts instantiation reads
(:class:`Facts`).

A ``cosim run`` child or a batch row builds its plant slave from these instead of loading the
whole parsed description (fmpy's objects for every variable, about 0.9 ms for amb3dof) and
working the table out of it again (0.45 ms): loading them costs about 0.2 ms. They are kept
beside the shared extractions (:func:`cosim.fmu_archive.extraction_root`, which this user
owns) as ``sha256-<FMU digest>.slave-table-<code tag>.pickle``, written whole or not at all,
and only from a description fmpy read and validated. The code tag (:data:`CODE_TAG`) is the
source of the modules that work the table out, fmpy's version and Python's: a file kept by
other code is never read. The full description stays one attribute away
(:attr:`cosim.slaves.fmu_slave.FmuSlave.model_description`, read when asked for).
"""
from __future__ import annotations

import hashlib
import pickle
import sys
from dataclasses import dataclass
from pathlib import Path

from cosim.cache_file import keep_file
from cosim.slaves.fmu_variables import ModelVariables


@dataclass(frozen=True)
class Interface:
    """An FMU interface as instantiation reads it (fmpy's attribute names)."""
    modelIdentifier: str
    canGetAndSetFMUstate: bool


@dataclass(frozen=True)
class Facts:
    """The modelDescription's facts a slave reads before and at instantiation, under fmpy's
    attribute names (so ``getattr(facts, "coSimulation")`` reads like the description)."""
    fmiVersion: str
    guid: str
    modelName: str
    coSimulation: Interface | None
    modelExchange: Interface | None
    scheduledExecution: Interface | None

    @classmethod
    def of(cls, md) -> "Facts":
        def interface(name):
            found = getattr(md, name, None)
            return None if found is None else Interface(
                found.modelIdentifier, bool(getattr(found, "canGetAndSetFMUstate", False)))
        return cls(md.fmiVersion, md.guid, md.modelName, interface("coSimulation"),
                   interface("modelExchange"), interface("scheduledExecution"))


def _code_tag() -> str:
    """The source of the modules that work the table out, fmpy's version and Python's (read
    once, at import: the code the process runs)."""
    import fmpy

    from cosim import units
    from cosim.slaves import base, fmu_variables, typed
    h = hashlib.sha256()
    for module in (fmu_variables, units, typed, base, sys.modules[__name__]):
        h.update(Path(module.__file__).read_bytes())
    h.update(f"{fmpy.__version__} {sys.version}".encode())
    return h.hexdigest()[:32]


CODE_TAG = _code_tag()


def kept_path(path: str | Path) -> Path:
    """Where the table of the FMU file ``path`` is kept (named by its content's sha256)."""
    from cosim.fmu_archive import kept_beside
    return kept_beside(path, f"slave-table-{CODE_TAG}.pickle")


def load(path: str | Path) -> tuple[Facts, ModelVariables] | None:
    """The kept facts and a fresh variable table of the FMU ``path``; None if none is kept
    for this content and this code (or the file is unreadable)."""
    try:
        kept = kept_path(path)
        tag, facts, state = pickle.loads(kept.read_bytes())
    except Exception:  # noqa: BLE001 - missing, truncated or foreign: work it out again
        return None
    if tag != CODE_TAG or not isinstance(facts, Facts) or not isinstance(state, dict):
        return None
    table = ModelVariables.__new__(ModelVariables)
    table.__dict__.update(state)
    return facts, table


def keep(path: str | Path, facts: Facts, table: ModelVariables) -> None:
    """Keep ``facts`` and ``table`` (worked out from the validated description of ``path``) for
    the next process; a table that cannot be kept is only slower next time."""
    try:
        kept = kept_path(path)
        data = pickle.dumps((CODE_TAG, facts, dict(table.__dict__)),
                            protocol=pickle.HIGHEST_PROTOCOL)
    except (OSError, pickle.PicklingError):
        return
    keep_file(kept, data, folder_mode=0o700)
