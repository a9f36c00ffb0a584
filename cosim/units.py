"""Quantities with units at the edges, SI floats inside (docs/design.md section 8).

A small table-based unit parser: every unit is a scale to SI and a vector of SI base exponents
(m, kg, s, A, K, mol, cd). Radian and degree are dimensionless (rad = 1, deg = pi/180), so
``r/min`` and ``rpm`` are 2*pi/60 rad/s with the dimension of ``Hz`` (1/s).

Grammar of a unit: factors separated by ``*``, ``.``, ``/`` or spaces, each a symbol with an
optional SI prefix and an optional integer exponent (``^2``, ``^-1``, ``**2``, or a bare trailing
digit such as ``m2``); everything after a ``/`` divides, parentheses are not supported
(``kg/(m*s)`` -> write ``kg/m/s``). ``""`` and ``"1"`` are dimensionless. Offset units (degree
Celsius ``degC``/``°C``, degree Fahrenheit ``degF``) stand alone: ``T_K = T_degC + 273.15``,
see :func:`affine`; as a factor of a compound unit (``J/degC``) only their scale counts, as
for a temperature difference.

Examples::

    to_si("0.2 mm")                  -> 2e-4
    to_si("5000 r/min", "rad/s")     -> 523.598...
    to_si("10 kHz", "Hz")            -> 1e4
    to_si("100 km/h", "m/s")         -> 27.77...
    to_si("3 A", "m")                -> UnitError: dimension mismatch
    convert(1.0, "mm", "m")          -> 1e-3
    convert(20.0, "degC", "K")       -> 293.15

Every failure raises :class:`UnitError` (a ``ConfigurationError`` and a ``ValueError``), never
another exception.
"""
from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass

from cosim.errors import ConfigurationError

BASE = ("m", "kg", "s", "A", "K", "mol", "cd")


class UnitError(ConfigurationError, ValueError):
    """A unit or quantity string cannot be parsed, or its dimension is not the expected one."""


@dataclass(frozen=True)
class Unit:
    """``scale`` to SI and SI base exponents ``dims`` (m, kg, s, A, K, mol, cd)."""

    scale: float
    dims: tuple[int, ...]

    def __mul__(self, other: Unit) -> Unit:
        return Unit(self.scale * other.scale, tuple(a + b for a, b in zip(self.dims, other.dims)))

    def __pow__(self, n: int) -> Unit:
        return Unit(self.scale ** n, tuple(a * n for a in self.dims))


def _u(scale: float, m=0, kg=0, s=0, A=0, K=0, mol=0, cd=0) -> Unit:
    return Unit(float(scale), (m, kg, s, A, K, mol, cd))


#: Symbols that may take an SI prefix.
_PREFIXABLE = {
    "m": _u(1, m=1),
    "g": _u(1e-3, kg=1),
    "s": _u(1, s=1),
    "A": _u(1, A=1),
    "K": _u(1, K=1),
    "mol": _u(1, mol=1),
    "cd": _u(1, cd=1),
    "Hz": _u(1, s=-1),
    "N": _u(1, m=1, kg=1, s=-2),
    "Pa": _u(1, m=-1, kg=1, s=-2),
    "J": _u(1, m=2, kg=1, s=-2),
    "W": _u(1, m=2, kg=1, s=-3),
    "C": _u(1, s=1, A=1),
    "V": _u(1, m=2, kg=1, s=-3, A=-1),
    "F": _u(1, m=-2, kg=-1, s=4, A=2),
    "Ohm": _u(1, m=2, kg=1, s=-3, A=-2),
    "S": _u(1, m=-2, kg=-1, s=3, A=2),
    "Wb": _u(1, m=2, kg=1, s=-2, A=-1),
    "T": _u(1, kg=1, s=-2, A=-1),
    "H": _u(1, m=2, kg=1, s=-2, A=-2),
    "rad": _u(1),
    "l": _u(1e-3, m=3),
    "L": _u(1e-3, m=3),
    "t": _u(1e3, kg=1),
}
#: Units with an offset to SI, used alone: name -> (scale, offset), value_SI = scale * v + offset.
_OFFSET = {
    "degC": (1.0, 273.15),
    "°C": (1.0, 273.15),
    "degF": (5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
    "°F": (5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
}
#: Symbols used without prefix.
_PLAIN = {
    "degC": _u(1, K=1),
    "°C": _u(1, K=1),
    "degF": _u(5.0 / 9.0, K=1),
    "°F": _u(5.0 / 9.0, K=1),
    "1": _u(1),
    "%": _u(0.01),
    "deg": _u(math.pi / 180),
    "rev": _u(2 * math.pi),
    "r": _u(2 * math.pi),
    "rpm": _u(2 * math.pi / 60, s=-1),
    "min": _u(60, s=1),
    "h": _u(3600, s=1),
    "d": _u(86400, s=1),
    "ohm": _u(1, m=2, kg=1, s=-3, A=-2),
    "Ω": _u(1, m=2, kg=1, s=-3, A=-2),
    "°": _u(math.pi / 180),
}
_PREFIXES = {
    "p": 1e-12, "n": 1e-9, "u": 1e-6, "µ": 1e-6, "μ": 1e-6, "m": 1e-3, "c": 1e-2, "d": 1e-1,
    "k": 1e3, "M": 1e6, "G": 1e9,
}
_SYMBOL = re.compile(r"([^\W\d_]+|%|°|Ω|1)(?:(?:\^|\*\*)?([+-]?\d+))?$")
_NUMBER = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(.*?)\s*$")
# Compiled with the module, like the two above: a run's first FMU reads its units through
# them, and compiling them there cost 0.15 ms of every batch row's set-up.
_FACTORS = re.compile(r"(/|\*|(?<!\d)\.(?!\d)|\s+)")
_OVER_PARENTHESES = re.compile(r"(.*?)/\((.*)\)")
_PRODUCT = re.compile(r"[.*\s]+")

#: Named SI units tried, in order, when writing a dimension as a unit string.
_NAMED = ("m", "kg", "s", "A", "K", "N", "V", "T", "Wb", "H", "Ohm", "W", "J", "Pa", "C", "F")


def _symbol(sym: str) -> Unit:
    if sym in _PLAIN:
        return _PLAIN[sym]
    if sym in _PREFIXABLE:
        return _PREFIXABLE[sym]
    if len(sym) > 1 and sym[0] in _PREFIXES and sym[1:] in _PREFIXABLE:
        base = _PREFIXABLE[sym[1:]]
        return Unit(_PREFIXES[sym[0]] * base.scale, base.dims)
    raise UnitError(f"unknown unit symbol {sym!r}")


def parse_unit(unit: str) -> Unit:
    """Parse a unit string (see module docstring) into a :class:`Unit`.

    Raises
    ------
    UnitError
        If ``unit`` is not a string or contains an unknown symbol or malformed exponent.
    """
    if not isinstance(unit, str):
        raise UnitError(f"unit must be a string, got {type(unit).__name__}")
    return _parse_unit(unit)


@functools.lru_cache(maxsize=4096)
def _parse_unit(unit: str) -> Unit:
    """:func:`parse_unit` of a string, once per string in a process (a Unit is immutable): an
    FMU's 90 variables declare about 15 units, read at every run's set-up."""
    text = unit.strip()
    if text in ("", "1", "-"):
        return _u(1)
    text = text.replace("**", "^")
    result = _u(1)
    sign = 1
    # Tokens: separators "/" (divide from here on), "*" "." and spaces (multiply).
    for part in _FACTORS.split(text):
        if part in ("", None) or part.isspace() or part in ("*", "."):
            continue
        if part == "/":
            sign = -1
            continue
        match = _SYMBOL.match(part)
        if not match:
            raise UnitError(f"cannot parse unit {unit!r}: bad factor {part!r}")
        factor = _symbol(match.group(1))
        power = int(match.group(2)) if match.group(2) else 1
        if abs(power) > 12:
            raise UnitError(f"cannot parse unit {unit!r}: exponent {power} out of range")
        result = result * factor ** (sign * power)
    if not (math.isfinite(result.scale) and result.scale > 0):
        raise UnitError(f"cannot parse unit {unit!r}: scale out of range")
    return result


def normalise_unit(unit: str) -> str:
    """``"A/(m.s)"`` -> ``"A/m/s"``: the parser has no parentheses, a declared unit may."""
    m = _OVER_PARENTHESES.fullmatch(unit.strip())
    if m and "(" not in m.group(2):
        return m.group(1) + "".join("/" + f for f in _PRODUCT.split(m.group(2)) if f)
    return unit


def dimension(unit: str) -> tuple[int, ...]:
    """SI base exponents (m, kg, s, A, K, mol, cd) of ``unit``."""
    return parse_unit(unit).dims


def scale_to_si(unit: str) -> float:
    """Factor f with ``value_SI = f * value_in_unit``."""
    return parse_unit(unit).scale


def si_unit(unit: str | tuple[int, ...]) -> str:
    """The SI unit string of a unit or dimension: ``"mm"`` -> ``"m"``, ``"N/mm"`` -> ``"N/m"``,
    ``"r/min"`` -> ``"1/s"``; a named unit or named/base combination where one fits."""
    dims = parse_unit(unit).dims if isinstance(unit, str) else tuple(unit)
    if not any(dims):
        return ""
    for name in _NAMED:
        if _PREFIXABLE[name if name != "kg" else "g"].dims == dims:
            return name
    for name in _NAMED[5:]:   # a derived unit times or over one base unit: "N/m", "V*s"
        for base in BASE[:4]:
            for p in (1, -1):
                cand = _PREFIXABLE[name].dims
                extra = _u(1, **{base: p}).dims
                if tuple(a + b for a, b in zip(cand, extra)) == dims:
                    return f"{name}*{base}" if p == 1 else f"{name}/{base}"
    num = [f"{b}^{e}" if e != 1 else b for b, e in zip(BASE, dims) if e > 0]
    den = [f"{b}^{-e}" if e != -1 else b for b, e in zip(BASE, dims) if e < 0]
    return "*".join(num or ["1"]) + "".join("/" + d for d in den)


def affine(unit: str) -> tuple[float, float, tuple[int, ...]]:
    """``(scale, offset, dims)`` of ``unit`` with ``value_SI = scale * value + offset``; the
    offset is 0 except for the offset units (``degC``: 1, 273.15, K)."""
    if isinstance(unit, str) and unit.strip() in _OFFSET:
        scale, offset = _OFFSET[unit.strip()]
        return scale, offset, parse_unit(unit).dims
    u = parse_unit(unit)
    return u.scale, 0.0, u.dims


def convert(value: float, from_unit: str, to_unit: str) -> float:
    """``value`` in ``from_unit`` expressed in ``to_unit`` (offsets included: 20 degC is
    293.15 K); ``UnitError`` if dimensions differ."""
    sa, oa, da = affine(from_unit)
    sb, ob, db = affine(to_unit)
    if da != db:
        raise UnitError(f"cannot convert {from_unit!r} to {to_unit!r}: dimensions "
                        f"{_show(da)} and {_show(db)} differ")
    return (float(value) * sa + oa - ob) / sb


def parse_quantity(text: str | float | int) -> tuple[float, Unit]:
    """Split ``"0.2 mm"`` into (0.2 * scale) SI value and its :class:`Unit`; numbers pass through
    as dimensionless. Raises ``UnitError`` for anything else (never another exception)."""
    if isinstance(text, bool):
        raise UnitError(f"expected a number or quantity string, got {text!r}")
    if isinstance(text, (int, float)):
        if not math.isfinite(text):
            raise UnitError(f"value {text!r} is not finite")
        return float(text), _u(1)
    if not isinstance(text, str):
        raise UnitError(f"expected a number or quantity string, got {type(text).__name__}")
    match = _NUMBER.match(text)
    if not match:
        raise UnitError(f"cannot parse quantity {text!r}: expected '<number> [unit]'")
    unit = parse_unit(match.group(2))
    scale, offset, _ = affine(match.group(2))
    value = float(match.group(1)) * scale + offset
    if not math.isfinite(value):
        raise UnitError(f"quantity {text!r} is not finite")
    return value, unit


def to_si(value: str | float | int, expected_unit: str | None = None) -> float:
    """SI value of a quantity string or number.

    Parameters
    ----------
    value : str or float
        ``"0.2 mm"``, ``"5000 r/min"``, ``"10 kHz"``, or a plain number (already SI).
    expected_unit : str, optional
        Unit the value must have (``"m"``, ``"rad/s"``). A plain number is accepted for any
        expected unit (it is taken as already in that unit); a string with a unit must have the
        same dimension, and the result is expressed in ``expected_unit`` (SI for an SI unit).

    Raises
    ------
    UnitError
        Unparsable string, or a dimension other than ``expected_unit``'s.
    """
    si, unit = parse_quantity(value)
    plain = not isinstance(value, str) or _NUMBER.match(value).group(2) == ""
    if expected_unit is not None and not plain:
        want = parse_unit(expected_unit)
        if want.dims != unit.dims:
            raise UnitError(f"{value!r} has dimension {_show(unit.dims)}, expected "
                            f"{expected_unit!r} ({_show(want.dims)})")
        scale, offset, _ = affine(expected_unit)
        return (si - offset) / scale
    return si


def _show(dims: tuple[int, ...]) -> str:
    return si_unit(dims) or "dimensionless"
