"""Every FMI 2.0 and 3.0 scalar type on the master's float bus.

The master moves values as float64 (one bus, allocation-free per step). Every numeric FMI type
fits in a float64 exactly, except 64-bit integers beyond 2**53: those travel exactly beside the
bus (:class:`ExactValues`), for recording, conditions and Int64/UInt64-to-Int64/UInt64
connections, while the bus (other connections) carries their nearest float64:

=============  ===========================================  =========================
kind           FMI 2.0 / FMI 3.0 types                       on the bus, in a column
=============  ===========================================  =========================
``real``       Real / Float64, Float32                       the value (float64/32)
``integer``    Integer, Enumeration / Int8..UInt64, Enum.    the integer (intN)
``boolean``    Boolean / Boolean                             0.0 or 1.0 (bool)
=============  ===========================================  =========================

String parameters are set before initialisation (and recorded in run.json), String outputs
are read at the recording points and carried by String connections, beside the bus; Binary
and Clock variables, and variables clocked by a Clock, are named in a refusal
(:data:`UNSUPPORTED`, :func:`clocked`). The per-step readers and writers are in
:mod:`cosim.slaves.typed_access`. A fixed-size FMI 3.0 array is
one bus entry per element (``name[i]``), read and written whole by one FMI call. A Real
variable keeps the FMU's value reference as its ``ref`` (the native hot path calls fmi2GetReal
with it); a variable of another type gets ``TYPED_BASE * (code + 1) + vr``, so references
stay unique per slave.

Conversions between kinds are explicit in a connection (``convert = "round"`` to an integer,
``"nonzero"`` to a Boolean, ``"nearest"`` from an Int64/UInt64 to a float64, or an Int32/UInt32
to a Float32, which cannot hold all its values); other widening (Boolean -> integer -> real)
is exact and implicit. The writers apply the conversion itself: an integer input takes
``rint(value)``, a Boolean
``value != 0``.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

#: Reference offset of non-Real variables (FMI value references are 32-bit).
TYPED_BASE = 1 << 32

#: FMI type name -> (kind, ctypes type, FMI function suffix, numpy dtype of its column).
TYPES_2 = {
    "Integer": ("integer", ctypes.c_int32, "Integer", "int32"),
    "Enumeration": ("integer", ctypes.c_int32, "Integer", "int32"),
    "Boolean": ("boolean", ctypes.c_int32, "Boolean", "bool"),
}
TYPES_3 = {
    "Float64": ("real", ctypes.c_double, "Float64", "float64"),   # arrays only: scalars are Real
    "Float32": ("real", ctypes.c_float, "Float32", "float32"),
    "Int8": ("integer", ctypes.c_int8, "Int8", "int8"),
    "UInt8": ("integer", ctypes.c_uint8, "UInt8", "uint8"),
    "Int16": ("integer", ctypes.c_int16, "Int16", "int16"),
    "UInt16": ("integer", ctypes.c_uint16, "UInt16", "uint16"),
    "Int32": ("integer", ctypes.c_int32, "Int32", "int32"),
    "UInt32": ("integer", ctypes.c_uint32, "UInt32", "uint32"),
    "Int64": ("integer", ctypes.c_int64, "Int64", "int64"),
    "UInt64": ("integer", ctypes.c_uint64, "UInt64", "uint64"),
    "Enumeration": ("integer", ctypes.c_int64, "Int64", "int64"),
    "Boolean": ("boolean", ctypes.c_bool, "Boolean", "bool"),
}
#: Types a master cannot move on a float bus, with the reason given when one is named.
UNSUPPORTED = {
    "Binary": "a Binary (byte string) variable, which cosim does not exchange",
    "Clock": "a Clock variable (FMI 3.0 clocks tick in Event Mode or Scheduled Execution, "
             "which cosim's master does not drive)",
}


def clocked(name: str, clocks: list[str]) -> str:
    """Why the variable ``name``, clocked by the FMI 3.0 Clocks ``clocks`` (its ``clocks``
    attribute), is refused: its value changes only when one of them ticks, in Event Mode,
    which cosim's master never enters; recorded, connected or measured it would read a value
    that never updates."""
    which = " or ".join(repr(c) for c in clocks)
    return (f"clocked by the Clock {which}: its value changes only when that clock ticks (in "
            "FMI 3.0 Event Mode), and cosim's master drives no clock, so it would read a value "
            f"that never updates; leave {name!r} out of the scenario")


_CODES = {name: i for i, name in enumerate(sorted(set(TYPES_2) | set(TYPES_3)))}
_EXACT = 2.0 ** 53
#: FMI 3.0 types whose values a float64 does not always hold exactly.
WIDE = ("Int64", "UInt64")


class ExactValues:
    """The last values read of one slave's Int64/UInt64 variables (scalars and array elements),
    exactly (the float bus rounds beyond 2**53): ``int64``/``uint64`` arrays and
    ``slot[ref] = (array, index)``. Filled by the readers of
    :class:`cosim.slaves.typed_access.TypedAccess` every time they read, so it holds what the
    bus holds, unrounded."""

    def __init__(self, types: dict[int, tuple[str, int]],
                 elements: dict[int, tuple[str, int, int, int]] | None = None):
        wide = [(r, name) for r, (name, _) in types.items() if name in WIDE]
        wide += [(r, spec[0]) for r, spec in (elements or {}).items() if spec[0] in WIDE]
        self.int64 = np.zeros(sum(name == "Int64" for _, name in wide), dtype=np.int64)
        self.uint64 = np.zeros(sum(name == "UInt64" for _, name in wide), dtype=np.uint64)
        self.slot: dict[int, tuple[np.ndarray, int]] = {}
        counts = {"Int64": 0, "UInt64": 0}
        for r, name in wide:
            self.slot[r] = (self.int64 if name == "Int64" else self.uint64, counts[name])
            counts[name] += 1

    def value(self, ref: int) -> int:
        """The exact value of ``ref`` (a Python int)."""
        array, i = self.slot[ref]
        return int(array[i])


def exact_integer(type_name: str, value, what: str) -> int:
    """``value`` (an int, an integer text such as ``"18446744073709551615"``, or a float holding a
    whole number below 2**53) as the exact integer an FMI integer type ``type_name`` holds.

    Raises
    ------
    ValueError
        Not a whole number, or outside the type's range (the message names ``what``).
    """
    spec = TYPES_3.get(type_name) or TYPES_2.get(type_name)
    info = np.iinfo(spec[3])
    number = None
    if isinstance(value, int) and not isinstance(value, bool):
        number = value
    elif isinstance(value, str) and value.strip().lstrip("+-").isdigit():
        number = int(value.strip())
    elif isinstance(value, (int, float, str)) and not isinstance(value, bool):
        try:
            x = float(value)
        except ValueError:
            x = math.nan
        if x.is_integer() and abs(x) <= _EXACT:
            number = int(x)
        elif math.isfinite(x) and x.is_integer():
            raise ValueError(f"{what}: {value!r} is beyond 2**53, where a decimal or float "
                             f"value is not exact; write the {type_name} as a whole number "
                             "(digits only)")
    if number is None:
        raise ValueError(f"{what}: {type_name} takes a whole number, got {value!r}")
    if not info.min <= number <= info.max:
        raise ValueError(f"{what}: {number} cannot be represented as an {type_name} "
                         f"[{info.min}, {info.max}]")
    return number


def kind(type_name: str) -> str:
    """``real``, ``integer``, ``boolean`` or ``string`` for an FMI type name (``Real`` and
    ``Float64`` are ``real``)."""
    if type_name in ("Real", "Float64", "Float32"):
        return "real"
    if type_name == "String":
        return "string"
    spec = TYPES_2.get(type_name) or TYPES_3.get(type_name)
    return spec[0] if spec else "unsupported"


#: FMI types recorded as float64 whatever the FMI version ("": no type declared).
FLOAT64_TYPES = frozenset(("Real", "Float64", ""))


def column_dtype(type_name: str, fmi3: bool = False) -> str:
    """The Parquet/numpy dtype of a recorded column of this FMI type (an FMI 2.0 Enumeration
    is an int32, an FMI 3.0 one an int64)."""
    if type_name in FLOAT64_TYPES:
        return "float64"
    spec = (TYPES_3 if fmi3 else TYPES_2).get(type_name)
    return spec[3] if spec else "float64"


def typed_ref(type_name: str, vr: int) -> int:
    """The slave reference of a non-Real variable with value reference ``vr``."""
    return TYPED_BASE * (_CODES[type_name] + 1) + int(vr)


def enumeration_value(var, value) -> int:
    """The value of an Enumeration parameter or start value given as an item name (``"hold"``,
    case as declared) or as one of the items' numbers.

    Raises
    ------
    ValueError
        A name or number that is not an item of the variable's type; the message lists them.
    """
    items = dict(var.items)
    valid = ", ".join(f"{name!r} ({number})" for name, number in var.items)
    if isinstance(value, str) and value.strip() in items:
        return items[value.strip()]
    number = None
    if not isinstance(value, bool):
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = None
    if number is not None and number.is_integer() and int(number) in items.values():
        return int(number)
    raise ValueError(f"Enumeration {var.name!r} takes one of its items by name or number: "
                     f"{valid}; got {value!r}")


#: Bits of an integer type's magnitude and of a float type's significand: every value of the
#: integer is exact in the float when its bits are no more (Int64 in Float64: 63 > 53, not).
_MAGNITUDE_BITS = {"Int32": 31, "UInt32": 32, "Int64": 63, "UInt64": 64}
_SIGNIFICAND_BITS = {"Real": 53, "Float64": 53, "Float32": 24}


def conversion_needed(source: str, target: str) -> str | None:
    """The ``convert`` a connection from a ``source``-typed output to a ``target``-typed
    input must declare (``round``, ``nonzero``, ``nearest``), or None if the value passes
    exactly. ``nearest``: an integer type with values its target float cannot hold (Int64 or
    UInt64 into a Real/Float64, Int32 or UInt32 into a Float32) takes the nearest float, which
    must be asked for; nothing proves before the run that an output's values fit."""
    order = {"boolean": 0, "integer": 1, "real": 2}
    a, b = kind(source or "Real"), kind(target or "Real")
    if a not in order or b not in order:
        return "unsupported"
    if a == "integer" and b == "real" and _MAGNITUDE_BITS.get(source, 0) > \
            _SIGNIFICAND_BITS.get(target or "Real", 53):
        return "nearest"
    if order[a] <= order[b]:
        return None
    return "round" if b == "integer" else "nonzero"


def typed_frame(df, dtypes: dict[str, str]):
    """``df`` with each recorded column in the dtype of its FMI type (``dtypes``: column ->
    :func:`column_dtype`), in place. The bus carried them exactly as floats; a column with a
    non-finite value (a failed run) stays float."""
    for column in df.columns:
        dtype = dtypes.get(column, "float64")
        if dtype == "float64" or df[column].dtype != np.float64:   # text, exact integers
            continue
        values = df[column].to_numpy()
        if not np.all(np.isfinite(values)):
            continue
        df[column] = values != 0.0 if dtype == "bool" else values.astype(dtype)
    return df
