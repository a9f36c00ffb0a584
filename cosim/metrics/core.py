"""The metric registry: ``@metric`` registers a function as a metric named after it, with its
unit and the units of its options; ``register`` adds a value computed elsewhere (a closed form);
``compute_metrics`` evaluates a scenario's resolved ``[metrics]`` table on a recorded result.

The definitions themselves are in :mod:`cosim.metrics.definitions` (the AMB metrics) and
:mod:`cosim.metrics.maglev` (the run metrics of the hybrid maglev); the conventions they share
are in :mod:`cosim.metrics`.
"""
from __future__ import annotations

import importlib
import inspect
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from cosim.errors import ConfigurationError
from cosim.names import split_target, unknown

if TYPE_CHECKING:  # annotations only: resolving a scenario's metrics needs no pandas
    import pandas as pd


class MetricInfo(NamedTuple):
    """Unit (SI, ``""`` for dimensionless) and one-line definition of a metric."""

    unit: str
    description: str


#: Name of the plant output that flags auxiliary-bearing contact (docs/design.md section 5).
CONTACT_FLAG = "contact"

#: Unit marker of an option whose unit is that of the metric's variable (e.g. a settling band).
SAME_AS_VARIABLE = "<variable>"

#: Unit marker of an option that is a value of the variable's own type (a state: the text of a
#: String output, an integer or Enumeration item, a Boolean), compared exactly.
STATE = "<state>"

#: Integers up to this size are exact in float64 (and so in a metric that reads numbers).
_EXACT = 2 ** 53


@dataclass(frozen=True)
class MetricDefinition:
    """A metric computed from recorded columns.

    ``arity`` is the number of variables one value is computed from: 1 for per-variable metrics
    (one value per listed variable), 2 for a pair (``orbit_radius``), 0 for a run metric (see
    :func:`metric`). ``options`` maps each
    keyword option of ``func`` to ``(default, unit)``; ``unit`` is the unit of the value, or
    ``SAME_AS_VARIABLE``. ``reads`` says what its columns hold: ``"number"`` (float64 SI
    values; an integer column is given as float64 where that is exact, within 2**53) or
    ``"state"`` (each column as recorded: text for a String output, exact int64/uint64 for an
    Int64/UInt64, Booleans, numbers).
    """

    name: str
    unit: str
    description: str
    func: Callable
    arity: int = 1
    options: dict = field(default_factory=dict)
    named_by_first: bool = False
    reads: str = "number"


class _Registry(Mapping):
    """``name -> MetricInfo``. Looks up per-variable names (``settling_time_x``) through the
    metric they come from, so the report can describe every column of ``metrics.json``."""

    def __init__(self):
        self._info: dict[str, MetricInfo] = {}

    def add(self, name: str, unit: str, description: str) -> None:
        if name in self._info:
            raise ValueError(f"metric {name!r} is registered twice")
        self._info[name] = MetricInfo(unit, description)

    def __getitem__(self, name: str) -> MetricInfo:
        if name in self._info:
            return self._info[name]
        # Longest registered prefix wins: "max_current_i_x" -> "max_current".
        for base in sorted(self._info, key=len, reverse=True):
            if name.startswith(base + "_"):
                unit, text = self._info[base]
                return MetricInfo(unit, f"{text} ({name[len(base) + 1:]})")
        raise KeyError(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self._info)

    def __len__(self) -> int:
        return len(self._info)


METRICS = _Registry()
DEFINITIONS: dict[str, MetricDefinition] = {}


def register(name: str, unit: str, description: str) -> None:
    """Register a metric computed elsewhere (e.g. a closed-form comparison such as
    ``stiffness_eq9``) so that reports can show its unit and definition."""
    METRICS.add(name, unit, description)


def metric(unit: str, arity: int = 1, named_by_first: bool = False, reads: str = "number",
           **option_units: str):
    """Register ``func`` as a metric named after it; its description is the first paragraph of
    its docstring. Keyword-only arguments of ``func`` are its options (``option_units`` gives
    their units, for unit strings in scenario files).

    ``arity`` 1 or 2: ``func(t, *columns, **options) -> float | None`` on the window's samples
    (t in s). ``arity`` 0: a run metric ``func(df, scenario, **options) -> float | dict | None``
    with the whole result and the resolved scenario (for closed forms evaluated at the run's
    parameters); a dict maps value names (each ``register``-ed) to values. A scenario uses a
    metric defined outside this module with ``function = "package.module:name"`` in its table.
    ``named_by_first``: a metric of several variables names its value after the first one
    (``state_settling_time_x`` for ``plant.x, plant.v_x, plant.i_x``), so one metric can be
    listed once per axis. ``reads = "state"``: the columns as recorded instead of float64
    (see :class:`MetricDefinition`); an option in unit :data:`STATE` is a value of the
    variable's type.
    """

    def wrap(func):
        sig = inspect.signature(func)
        options = {k: (p.default, option_units.get(k, ""))
                   for k, p in sig.parameters.items() if p.kind is p.KEYWORD_ONLY}
        if arity:
            options["window"] = (None, "s")
        description = inspect.getdoc(func).split("\n\n")[0].replace("\n", " ")
        DEFINITIONS[func.__name__] = MetricDefinition(func.__name__, unit, description, func,
                                                      arity, options, named_by_first, reads)
        # Registered as metres: every such metric in our scenarios is taken of a position or a
        # gap; ``metric_unit`` gives the exact unit from the recorded column's unit.
        METRICS.add(func.__name__, "m" if unit == SAME_AS_VARIABLE else unit, description)
        return func

    return wrap


def state_value(type_name: str, value, items=()):
    """The value of an option in unit :data:`STATE` for a variable of FMI type ``type_name``
    (``"String"`` for a String output): a text for a String, an item name or number for an
    Enumeration (``items``: its (name, value) pairs), a whole number in range for the other
    integer types (exactly, beyond 2**53 too), true/false for a Boolean, a number for a Real.

    Raises
    ------
    ValueError
        A value of another type; the message says what the variable takes.
    """
    from cosim.slaves.typed import exact_integer, kind

    sort = kind(type_name)
    if sort == "string":
        if not isinstance(value, str):
            raise ValueError(f"the variable is a String output, so the state is a text in "
                             f"quotes, got {value!r}")
        return value
    if type_name == "Enumeration" and isinstance(value, str) and value.strip() in dict(items):
        return dict(items)[value.strip()]
    if isinstance(value, str) and sort != "integer":
        raise ValueError(f"the variable is a {type_name or 'Real'}, so the state is a number, "
                         f"got the text {value!r}")
    if sort == "boolean":
        if value in (0, 1) or isinstance(value, bool):
            return bool(value)
        raise ValueError(f"the variable is a Boolean, so the state is true or false, got "
                         f"{value!r}")
    if sort == "integer":
        names = ", ".join(f"{n!r} ({v})" for n, v in items)
        try:
            number = exact_integer(type_name, value, "state")
        except ValueError:
            if type_name != "Enumeration":
                raise
            number = None
        if type_name == "Enumeration" and items and number not in dict(items).values():
            raise ValueError(f"the variable is an Enumeration of {names}; got {value!r}")
        return number
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise ValueError(f"the state of a {type_name or 'Real'} is a finite number, got "
                         f"{value!r}")
    return float(value)


# --- evaluation ----------------------------------------------------------------------------

def value_name(metric_name: str, variables: tuple[str, ...],
               options: Mapping | None = None) -> str:
    """Name of one metric value: ``<metric>_<variable>`` for per-variable metrics, except for
    the plant's contact flag (``contact``), the natural subject of contact metrics:
    ``liftoff_time``, not ``liftoff_time_contact``; a metric of a state adds it
    (``time_in_state_mode_contact``), so that one variable's states each have a value."""
    definition = DEFINITIONS[metric_name]
    if definition.arity == 1 or definition.named_by_first:
        short = variables[0].split(".", 1)[-1]
        name = metric_name if short == CONTACT_FLAG else f"{metric_name}_{short}"
        states = [k for k, (_, unit) in definition.options.items() if unit == STATE]
        return "_".join([name] + [str((options or {})[k]) for k in states
                                  if k in (options or {})])
    return metric_name


def groups(metric_name: str, variables: list[str]) -> list[tuple[str, ...]]:
    """Split the ``variables`` of a metric into the tuples one value is computed from."""
    arity = DEFINITIONS[metric_name].arity
    if arity == 0:
        return []
    if arity == 1:
        return [(v,) for v in variables]
    if len(variables) != arity:
        raise ConfigurationError(f"metric {metric_name!r} takes exactly {arity} variables, "
                                 f"got {list(variables)!r}")
    return [tuple(variables)]


def load_definition(name: str, function: str | None = None) -> MetricDefinition:
    """The definition of metric ``name``; ``function = "package.module:name"`` imports the
    module that defines (and registers) it first."""
    if function is not None:
        parts = split_target(str(function))
        if parts is None:
            raise ConfigurationError(f"metric {name!r}: function must be 'package.module:name', "
                                     f"got {function!r}")
        module, attr = parts
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ConfigurationError(f"metric {name!r}: cannot import {module!r}: {exc}") from exc
        if attr not in DEFINITIONS:
            raise ConfigurationError(f"metric {name!r}: {function!r} is not a metric registered "
                                     "with cosim.metrics.metric")
        if attr != name:
            raise ConfigurationError(f"metric table {name!r} names function {function!r}; "
                                     f"the table must be called {attr!r}")
    if name not in DEFINITIONS:
        raise ConfigurationError(unknown("metric", name, "cosim.metrics", DEFINITIONS))
    return DEFINITIONS[name]


def compute_metrics(df: pd.DataFrame, spec: Mapping[str, Mapping],
                    scenario: Mapping | None = None) -> dict[str, float | None]:
    """Evaluate the metrics of a scenario's resolved ``[metrics]`` table on a result.

    Parameters
    ----------
    df : pandas.DataFrame
        Recorded result: column ``time`` (s) and ``slave.variable`` columns (SI).
    spec : mapping
        ``{metric: {"variables": [...], "window": [t0, t1] or None, option: SI value}}``,
        optionally ``"function": "module:name"`` for a metric defined elsewhere; a list of
        such dicts computes the metric once per entry (e.g. a clearance per axis).
    scenario : mapping, optional
        The resolved scenario, passed to run metrics (arity 0).

    Returns
    -------
    dict
        ``{value name: float or None}``; ``None`` where a metric is undefined (never settled,
        empty window, NaN in the data).
    """
    out: dict[str, float | None] = {}
    arrays: dict[str, np.ndarray] = {}
    whole_finite: dict[str, bool] = {}
    block, where = _float_block(df)
    if block is not None:
        # A recording of numbers only (the common case): every column is a view of one array,
        # and the finiteness of all of them one pass over it.
        def column(name: str) -> np.ndarray:
            return block[:, where[name]]

        def finite(name: str, values: np.ndarray) -> bool:
            if not whole_finite:
                whole_finite.update(zip(where, np.isfinite(block).all(axis=0).tolist()))
            return whole_finite[name]
        time = column("time")
    else:
        # Each column once, from a shallow view without attrs: a column lookup on ``df``
        # deep-copies df.attrs (the units, one entry per recorded column) into the Series it
        # makes, and a scenario's metrics read the same columns dozens of times. The view
        # shares the columns.
        plain = df.copy(deep=False)
        plain.attrs = {}
        where = set(df.columns)

        def column(name: str) -> np.ndarray:
            if name not in arrays:
                arrays[name] = plain[name].to_numpy()
            return arrays[name]

        def finite(name: str, values: np.ndarray) -> bool:
            if name not in whole_finite:
                whole_finite[name] = bool(np.all(np.isfinite(values)))
            return whole_finite[name]
        time = df["time"].to_numpy(dtype=float)
    entries = [(name, o) for name, entry in spec.items()
               for o in (entry if isinstance(entry, list) else [entry])]
    for name, opts in entries:
        opts = dict(opts)
        definition = load_definition(name, opts.pop("function", None))
        variables = list(opts.pop("variables", []))
        # Run metrics (arity 0) have no window: one given is reported as an unknown option.
        window = opts.pop("window", None) if definition.arity else None
        bad = set(opts) - set(definition.options)
        if bad:
            raise ConfigurationError(unknown("option", sorted(bad)[0], f"metric {name!r}",
                                             definition.options))
        if definition.arity == 0:
            value = definition.func(df, scenario or {}, **opts)
            values = value if isinstance(value, Mapping) else {name: value}
            out.update({k: _finite_or_none(v) for k, v in values.items()})
            continue
        # Without a window the workbench's own metrics read the whole columns (read-only
        # views: the same values a mask of all True would copy out) and a column's finiteness
        # is checked once; a metric defined outside cosim gets its own copies, as it always did.
        if window is None and not definition.func.__module__.startswith("cosim."):
            window = (-math.inf, math.inf)
        mask = None if window is None else (time >= window[0]) & (time <= window[1])
        t = time if mask is None else time[mask]
        for group in groups(name, variables):
            missing = [v for v in group if v not in where]
            if missing:
                raise ConfigurationError(
                    unknown("recorded column", missing[0], f"metric {name!r}", df.columns))
            columns = [_as_read(definition, v, column(v) if mask is None else column(v)[mask])
                       for v in group]
            key = value_name(name, group, opts)
            if len(t) == 0 or any(c.dtype.kind == "f" and not (
                    finite(v, c) if mask is None else np.all(np.isfinite(c)))
                    for v, c in zip(group, columns)):
                out[key] = None
                continue
            out[key] = _finite_or_none(definition.func(t, *columns, **opts))
    return out


def _float_block(df: pd.DataFrame) -> tuple[np.ndarray | None, dict[str, int]]:
    """``(values, column -> index)``: the frame's columns as views of the one float64 array
    pandas keeps them in, or ``(None, {})`` when it keeps anything else (typed or text
    columns, more than one block, repeated names). Taking a column from it costs an index
    where a Series per column costs about 20 us (a third of a liftoff's metrics)."""
    manager = getattr(df, "_mgr", None)
    # pandas' own flag; without it (another pandas) the columns are taken one by one.
    if not getattr(manager, "is_single_block", False):
        return None, {}
    # The labels as a list: asking the frame's Index whether it holds "time" or repeats a
    # label builds its hash table first (about 0.2 ms, more than the rest of this function),
    # and nothing in a run's metrics looks a label up in it.
    labels = df.columns.tolist()
    where = {name: i for i, name in enumerate(labels)}
    if "time" not in where or len(where) != len(labels):
        return None, {}
    values = df.to_numpy(copy=False)
    if values.dtype != np.float64 or not np.may_share_memory(values, manager.blocks[0].values):
        return None, {}
    return values, where


def _as_read(definition: MetricDefinition, name: str, values: np.ndarray) -> np.ndarray:
    """A recorded column as ``definition`` reads it (see :class:`MetricDefinition`).

    Raises
    ------
    ConfigurationError
        Text for a metric of numbers, or an integer beyond 2**53 that float64 would round
        (the metric and the column named): never a rounded value in its place.
    """
    if definition.reads == "state":
        return values
    if values.dtype.kind == "O":
        raise ConfigurationError(
            f"metric {definition.name!r} computes on numbers and {name} is text (a String "
            "output); measure a state with time_in_state, time_to_state or state_changes")
    if values.dtype.kind in "iu" and len(values):
        wide = values[(values > _EXACT) | (values < -_EXACT)] if values.dtype.kind == "i" \
            else values[values > _EXACT]
        if len(wide):
            raise ConfigurationError(
                f"metric {definition.name!r} computes on float64 numbers, which do not hold "
                f"{name} = {int(wide[0])} exactly (beyond 2**53); the column itself is exact: "
                "measure it with a metric that reads values as recorded (time_in_state, "
                "time_to_state, state_changes)")
    return values.astype(float, copy=False)


def _finite_or_none(value) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def metric_unit(name: str, units: Mapping[str, str] | None = None) -> str:
    """SI unit of a metric value name such as ``overshoot_x``; metrics measured in the unit of
    their variable take it from ``units`` (the result's ``df.attrs["units"]``) when given."""
    for base in sorted(DEFINITIONS, key=len, reverse=True):
        if name == base or name.startswith(base + "_"):
            d = DEFINITIONS[base]
            if d.unit != SAME_AS_VARIABLE:
                return d.unit
            if units:
                suffix = name[len(base) + 1:]
                for col, u in units.items():
                    if col.split(".", 1)[-1] == suffix:
                        return u
            return ""
    return METRICS[name].unit
