"""cosim.units: quantity strings to SI, checked against hand-computed conversion factors."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim.errors import ConfigurationError
from cosim.units import (UnitError, convert, dimension, scale_to_si, si_unit,
                         to_si)

# (text, expected SI unit, SI value computed by hand)
CASES = [
    ("0.2 mm", "m", 2e-4),
    ("5000 r/min", "rad/s", 5000 * 2 * math.pi / 60),
    ("5000 rpm", "rad/s", 5000 * 2 * math.pi / 60),
    ("10 kHz", "Hz", 1e4),
    ("100 km/h", "m/s", 100 * 1000 / 3600),
    ("300 km/h", "m/s", 300 / 3.6),
    ("250 N/mm", "N/m", 250e3),
    ("42 N/A", "N/A", 42.0),
    ("2 um", "m", 2e-6),
    ("3 us", "s", 3e-6),
    ("4 ms", "s", 4e-3),
    ("90 deg", "rad", math.pi / 2),
    ("1.5 A", "A", 1.5),
    ("12 V", "V", 12.0),
    ("0.8 T", "T", 0.8),
    ("5 mT", "T", 5e-3),
    ("0.021 m^2", "m^2", 0.021),
    ("210 mm^2", "m^2", 210e-6),
    ("8.4e5 A/m", "A/m", 8.4e5),
    ("12.5 kg", "kg", 12.5),
    ("9.81 m/s2", "m/s^2", 9.81),
    ("2e6 N.s/m", "kg/s", 2e6),
    ("1 Ohm", "V/A", 1.0),
    ("7", "", 7.0),
]


@pytest.mark.parametrize("text,unit,value", CASES, ids=[c[0] for c in CASES])
def test_quantities_to_si(text, unit, value):
    assert to_si(text, unit or None) == pytest.approx(value, rel=1e-15)


def test_plain_numbers_pass_through():
    assert to_si(2e-4) == 2e-4
    assert to_si(3, "m") == 3.0
    assert to_si("-1.5e-3", "m") == -1.5e-3


def test_dimension_mismatch_is_a_clean_error():
    with pytest.raises(UnitError, match=r"'3 A'.*expected 'm'"):
        to_si("3 A", "m")
    with pytest.raises(ConfigurationError):
        to_si("5000 r/min", "m/s")
    with pytest.raises(UnitError, match="cannot convert"):
        convert(1.0, "mm", "A")


def test_dimension_scale_convert():
    assert dimension("N") == (1, 1, -2, 0, 0, 0, 0)
    assert dimension("r/min") == dimension("Hz") == dimension("rad/s")
    assert scale_to_si("mm") == 1e-3
    assert convert(1.0, "mm", "m") == 1e-3
    assert convert(100.0, "km/h", "m/s") == pytest.approx(27.777777777777779, rel=1e-15)
    assert convert(1.0, "mT", "T") == 1e-3
    assert si_unit("mm") == "m" and si_unit("N/mm") == "N/m" and si_unit("kN") == "N"


def test_not_finite_rejected():
    for bad in (math.nan, math.inf, "1e400 m", "nan m", "inf"):
        with pytest.raises(UnitError):
            to_si(bad)


UNITS = ["m", "mm", "um", "km", "s", "ms", "us", "A", "mA", "V", "T", "mT", "N", "kN", "Hz",
         "kHz", "rad/s", "r/min", "rpm", "deg", "m^2", "mm^2", "N/mm", "A/m", "kg", "g", "km/h"]


@given(st.floats(min_value=-1e12, max_value=1e12, allow_nan=False), st.sampled_from(UNITS))
def test_round_trip_through_si(value, unit):
    si = to_si(f"{value!r} {unit}")
    assert convert(si, si_unit(unit) or "1", unit) == pytest.approx(value, rel=1e-12, abs=1e-300)
    assert si == pytest.approx(value * scale_to_si(unit), rel=1e-15, abs=1e-300)


@given(st.sampled_from(UNITS), st.sampled_from(UNITS))
def test_convert_is_consistent_with_dimensions(a, b):
    if dimension(a) == dimension(b):
        assert convert(convert(1.0, a, b), b, a) == pytest.approx(1.0, rel=1e-12)
    else:
        with pytest.raises(UnitError):
            convert(1.0, a, b)


@settings(max_examples=500)
@given(st.one_of(st.text(max_size=30), st.binary(max_size=10), st.none(), st.lists(st.integers()),
                 st.floats()))
def test_garbage_gives_a_clean_error(text):
    """Any input either parses or raises UnitError -- never another exception."""
    try:
        value = to_si(text)
    except UnitError:
        return
    assert math.isfinite(value)


@settings(max_examples=300)
@given(st.text(alphabet="mkuAsNTVgh/^*.-0123456789 rpinHzd", max_size=12))
def test_unit_garbage_gives_a_clean_error(unit):
    try:
        scale = scale_to_si(unit)
    except UnitError:
        return
    assert math.isfinite(scale) and scale > 0
