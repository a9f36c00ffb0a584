"""A scenario file (or parsed data) -> its resolved form: plain JSON data, all SI, every check
that can be done before the run done here, each error naming the file, slave and variable."""
from __future__ import annotations

import contextlib
import contextvars
import copy
import re
from pathlib import Path

from cosim.errors import ConfigurationError
from cosim.master.algorithm import ALGORITHMS
from cosim.master.system import Drivers
from cosim.names import split_ref, unknown
from cosim.resolved import ResolvedScenario
from cosim.run_facts import resolve_facts
from cosim.scenario.model import Scenario
from cosim.scenario.overrides import Overrides, blame
from cosim.scenario.resolve_links import LinkResolution
from cosim.scenario.resolve_slaves import SlaveResolution
from cosim.scenario.schema import _EXPERIMENT_KEYS, _TOP_KEYS, _as_list, _blank, si_value
from cosim.slaves.base import Variable
from cosim.toml_compat import tomllib
from cosim.units import UnitError

# --- loading ----------------------------------------------------------------------------------

#: What resolutions inside :func:`shared_reads` share (None outside it); per thread (and
#: task), so that a resolution elsewhere in the process is not drawn into a batch's block.
_SHARED: contextvars.ContextVar[dict | None] = contextvars.ContextVar("cosim_shared_reads",
                                                                       default=None)


@contextlib.contextmanager
def shared_reads():
    """Resolutions inside the block share what does not depend on the scenario or its
    overrides: each built-in plant's FMU (its sources are hashed once, not once a scenario:
    about 1 ms a row) and each FMU file's modelDescription (kept per file version).

    For many resolutions in a moment, as a batch plans its rows (the paper batch: 86 rows,
    71 of one scenario file); outside the block every resolution builds and reads for itself,
    so an edited plant source is seen by the next ``cosim run``. Re-entering is allowed (the
    outer block's reads stay shared).
    """
    if _SHARED.get() is not None:
        yield
        return
    token = _SHARED.set({"plants": {}, "descriptions": {}})
    try:
        yield
    finally:
        _SHARED.reset(token)


def load_scenario(path: str | Path, overrides: dict | None = None,
                  override_base: str | Path | None = None) -> Scenario:
    """Read, override, check and resolve a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    overrides : dict, optional
        ``{dotted key: value}``; values are numbers (SI) or strings (with units). Empty strings
        keep the file's value (an empty batch cell).
    override_base : str or Path, optional
        Folder that relative FMU paths given by override are taken from (default: the current
        folder).

    Raises
    ------
    ConfigurationError
        Unreadable or malformed file, unknown keys, names or units; the message names the file.
    """
    path = Path(path)
    if path.suffix in (".ssp", ".ssd") or path.is_dir():
        # An SSP package is a scenario of its system alone (cosim.ssp.package).
        return load_data({"system": str(path.resolve())}, path=path, overrides=overrides,
                         override_base=override_base)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigurationError(f"cannot read scenario {str(path)!r}: {exc.strerror or exc}") \
            from exc
    except UnicodeDecodeError as exc:
        raise ConfigurationError(f"cannot read scenario {str(path)!r}: not UTF-8 text (byte "
                                 f"{exc.start})") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"{path}: not valid TOML: {exc}") from exc
    return load_data(raw, path=path, overrides=overrides, override_base=override_base)


def load_data(raw: dict, path: Path | None = None, overrides: dict | None = None,
              override_base: str | Path | None = None) -> Scenario:
    """Like :func:`load_scenario` for a scenario already parsed into a dict (``path`` is used
    for messages and for FMU paths relative to the file)."""
    where = str(path) if path is not None else "<scenario>"
    base = path.parent.resolve() if path is not None else Path.cwd()
    raw = copy.deepcopy(raw)
    if isinstance(raw, dict) and "system" in raw:
        from cosim.ssp.package import merge_system
        try:
            raw = merge_system(raw, base, overrides)
        except ConfigurationError as exc:
            raise ConfigurationError(f"{where}: {exc}") from None
    overrides = {str(k): v for k, v in (overrides or {}).items()}
    resolver = _Resolver(where, base, Path(override_base or Path.cwd()).resolve())
    # Each error carries the key at fault (ConfigurationError.key): the override being
    # applied, the overrides that swapped the slave being resolved, else the file.
    with blame("scenario"):
        resolver.apply_structural_overrides(raw, overrides)
        resolved = resolver.resolve(raw)
        resolver.apply_overrides(resolved, overrides)
        timing = [k for k in overrides if k.startswith(("experiment.", "events."))
                  and not _blank(overrides[k])]
        with blame(", ".join(timing) or "scenario"):
            resolver.check_event_times(resolved)
        resolver.check_drivers(resolved)
    typed = ResolvedScenario.of(resolved, where)
    return Scenario(path=path, resolved=typed.to_data(), overrides=overrides,
                    variables=resolver.variables, typed=typed)


class _Resolver(SlaveResolution, LinkResolution, Overrides):
    """Turns the raw TOML data into the resolved form, keeping what it learnt about slaves."""

    def __init__(self, where: str, base: Path, override_base: Path):
        self.where = where
        self.base = base
        self.override_base = override_base
        self.variables: dict[str, list[Variable]] = {}
        shared = _SHARED.get() or {"plants": {}, "descriptions": {}}
        # FMU (path, size, mtime) -> its modelDescription; plant name -> its built FMU
        self.model_descriptions: dict[tuple, object] = shared["descriptions"]
        self.plants: dict[str, Path] = shared["plants"]
        # Slaves swapped by an override (another FMU in the plant's place): what the scenario
        # records or measures of the old slave and the new one lacks is dropped, not an error,
        # and listed in the resolved scenario's "dropped".
        self.swapped: dict[str, str] = {}   # slave -> what it is now, for messages
        self.drops: dict[str, list[str]] = {}
        self.ports: dict[str, dict] = {}   # slave -> the interface of the slave it replaced
        self.unsupported: dict[str, dict] = {}   # slave -> {variable: why cosim cannot use it}
        self.string_outputs: dict[str, dict] = {}  # slave -> {String output: value reference}
        self.string_connections: list[dict] = []   # String output -> String input (text)
        self.interfaces: dict[str, str] = {}       # FMU slave -> "coSimulation" / "modelExchange"
        self.arrays: dict[str, dict] = {}        # slave -> {FMI 3.0 array: element names}
        self.dropped: list[str] = []
        # Slaves whose `seed` parameter comes from experiment.seed (not given on their own):
        # an override of experiment.seed must reach them too.
        self.seeded: set[str] = set()
        self.structural: dict[str, list[str]] = {}   # slave -> the overrides that swapped it
        self.drivers = Drivers()   # one driver per input (cosim.master.system)
        self.start_keys: dict[tuple, str] = {}   # (slave, name) -> the override giving a start

    def lacks(self, ref, what: str) -> bool:
        """True if ``ref`` ("slave.variable") is one the scenario drops explicitly
        (``slaves.S.drop``) and its slave lacks; an error with the fix if a swapped slave lacks
        it without the drop."""
        try:
            sname, vname = split_ref(ref)
        except ConfigurationError:
            return False
        if sname not in self.variables or any(v.name == vname for v in self.variables[sname]):
            return False
        if vname in self.drops.get(sname, ()):
            return True
        if sname in self.swapped:
            from cosim.interop.swap import missing_message
            self.fail(missing_message(sname, vname, what, self.swapped[sname],
                                      self.candidates(sname, vname)), self.swap_key(sname))
        return False

    def fail(self, message: str, key: str | None = None):
        """Raise the ``ConfigurationError`` naming the file; ``key``: the override at fault,
        if known here (see :func:`cosim.scenario.overrides.blame`)."""
        exc = ConfigurationError(f"{self.where}: {message}")
        exc.key = key
        raise exc

    def resolve(self, raw: dict) -> dict:
        if not isinstance(raw, dict):
            self.fail("a scenario must be a TOML table")
        for key in raw:
            if key not in _TOP_KEYS:
                self.fail(unknown("top-level key", key, "the scenario", _TOP_KEYS))
        name = raw.get("name", Path(self.where).stem if self.where != "<scenario>" else None)
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}", name):
            self.fail(f"'name' must be a short identifier (letters, digits, . _ -), got {name!r}")
        description = raw.get("description", "")
        if not isinstance(description, str):
            self.fail("'description' must be a string")
        experiment = self.experiment(raw.get("experiment", {}))
        slaves_raw = raw.get("slaves")
        if not isinstance(slaves_raw, dict) or not slaves_raw:
            self.fail("the scenario needs at least one slave: [slaves.<name>]")
        slaves = {}
        for sname, spec in slaves_raw.items():
            with blame(self.swap_key(sname) or "scenario"):
                slaves[sname] = self.slave(sname, spec, experiment)
        experiment["order"] = self.order(experiment["order"], list(slaves))
        connections = self.connections(raw.get("connections", []))
        resolved = {
            "name": name,
            "description": description,
            "experiment": experiment,
            "slaves": slaves,
            "connections": connections,
        }
        if self.string_connections:   # absent otherwise, so other scenarios' hashes keep
            resolved["string_connections"] = self.string_connections
        resolved["events"] = [self.event(i, e) for i, e in
                              enumerate(_as_list(raw.get("events", []), self.where, "events"))]
        resolved["record"] = self.record(raw.get("record", {}), experiment)
        resolved["metrics"] = self.metrics_table(raw.get("metrics", {}), resolved["record"])
        if self.dropped:
            resolved["dropped"] = self.dropped
        resolved["facts"] = resolve_facts(raw.get("facts"), self.where)
        if self.swapped:
            resolved["swapped"] = sorted(self.swapped)
        return resolved

    def experiment(self, exp) -> dict:
        if not isinstance(exp, dict):
            self.fail("[experiment] must be a table")
        for key in exp:
            if key not in _EXPERIMENT_KEYS:
                self.fail(unknown("key", key, "[experiment]", _EXPERIMENT_KEYS))
        if "stop" in exp and "stop_time" in exp:
            self.fail("[experiment] gives both 'stop' and 'stop_time'; keep one")
        stop = exp.get("stop_time", exp.get("stop"))
        if stop is None:
            self.fail("[experiment] needs stop_time")
        out = {
            "start": self.quantity(exp.get("start", 0.0), "s", "experiment.start"),
            "stop_time": self.quantity(stop, "s", "experiment.stop_time"),
            "step": self.quantity(exp.get("step", 1e-4), "s", "experiment.step"),
            "algorithm": exp.get("algorithm", "gauss-seidel"),
            "seed": exp.get("seed", 0),
            "order": exp.get("order"),
        }
        return self.check_experiment(out)

    def check_experiment(self, out: dict) -> dict:
        if out["step"] <= 0:
            self.fail(f"experiment.step must be > 0 s, got {out['step']!r}")
        if out["stop_time"] <= out["start"]:
            self.fail(f"experiment.stop_time ({out['stop_time']} s) must be after start "
                      f"({out['start']} s)")
        n = (out["stop_time"] - out["start"]) / out["step"]
        if n > 1e9:
            self.fail("experiment: more than 1e9 base steps; use a larger step")
        # Loose enough for steps written in other units ("0.1 ms"); the Execution checks the
        # exact grid in integer nanoseconds, this check names the file.
        if abs(n - round(n)) > 1e-6:
            self.fail(f"experiment: stop_time - start ({out['stop_time'] - out['start']:g} s) is "
                      f"not a whole number of base steps ({out['step']:g} s)")
        alg = out["algorithm"]
        if not isinstance(alg, str) or alg.lower() not in ALGORITHMS:
            self.fail(f"experiment.algorithm must be one of {', '.join(ALGORITHMS)}, got {alg!r}")
        out["algorithm"] = alg.lower()
        seed = out["seed"]
        if isinstance(seed, str):
            seed = seed.strip()
            if not re.fullmatch(r"[+-]?\d+(\.0*)?", seed):
                self.fail(f"experiment.seed must be an integer, got {seed!r}")
            seed = int(float(seed))
        if isinstance(seed, float) and seed.is_integer():
            seed = int(seed)
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            self.fail(f"experiment.seed must be an integer >= 0, got {seed!r}")
        out["seed"] = seed
        return out

    def order(self, order, names: list[str]) -> list[str] | None:
        """Gauss-Seidel stepping order: every slave exactly once (None: the algorithm's
        default, dependency order with cycles in file order)."""
        if order is None:
            return None
        if isinstance(order, str):
            order = [p.strip() for p in order.split(",") if p.strip()]
        if not isinstance(order, list) or sorted(map(str, order)) != sorted(names):
            self.fail(f"experiment.order must list every slave exactly once ({', '.join(names)}), "
                      f"got {order!r}")
        return [str(n) for n in order]

    def typed_value(self, var: Variable, value, what: str):
        """A parameter or start value for ``var`` by its FMI type: text for a String, 0/1 for a
        Boolean (true/false), a whole number for an integer type, else a quantity (SI)."""
        from cosim.slaves.typed import kind
        k = kind(var.type)
        if k == "string":
            if not isinstance(value, str):
                self.fail(f"{what}: a String parameter takes text, got {value!r}")
            return value
        if k == "boolean":
            text = str(value).strip().lower()
            if isinstance(value, bool) or text in ("true", "false", "1", "0", "1.0", "0.0"):
                return 1.0 if value is True or text in ("true", "1", "1.0") else 0.0
            self.fail(f"{what}: a Boolean takes true or false, got {value!r}")
        if var.items:   # an Enumeration: an item by name or number
            from cosim.slaves.typed import enumeration_value
            try:
                return float(enumeration_value(var, value))
            except ValueError as exc:
                self.fail(f"{what}: {exc}")
        if k == "integer":   # exact, in the type's range (Int64/UInt64 kept as int)
            from cosim.slaves.typed import WIDE, exact_integer
            if isinstance(value, str) and not value.strip().lstrip("+-").isdigit():
                value = self.quantity(value, None, what)
            try:
                number = exact_integer(var.type, value, repr(var.name))
            except ValueError as exc:
                self.fail(f"{what}: {exc}")
            return number if var.type in WIDE else float(number)
        return self.quantity(value, var.unit, what)

    def quantity(self, value, unit: str | None, what: str) -> float:
        """SI value of a number (taken as SI) or unit string whose dimension must be that of
        ``unit`` (None: any unit)."""
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            self.fail(f"{what}: expected a number or a quantity string such as '0.2 mm', "
                      f"got {value!r}")
        try:
            return si_value(value, unit)
        except UnitError as exc:
            self.fail(f"{what}: {exc}")

    # -- slaves ---------------------------------------------------------------------------------
