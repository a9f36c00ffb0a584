"""Metrics against closed forms of signals whose answers are known analytically."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from cosim.errors import ConfigurationError
from cosim.metrics import (METRICS, compute_metrics, contact_time, control_power, far_side_contact,
                           far_side_margin, impacts, liftoff_time, max_current, metric_unit,
                           one_sided_fluctuation, orbit_radius, overshoot, peak_to_peak,
                           register, rms_current, settling_time, steady_offset,
                           time_at_current_limit, state_settling_time, limit_cycle_amplitude,
                           limit_cycle_frequency, control_effort, variable_structure_active)


def test_settling_time_of_exponential_decay_is_tau_log_ratio():
    # x = x0 exp(-t/tau) enters |x| <= band at t = tau ln(x0/band).
    tau, x0, band = 0.02, 0.2e-3, 10e-6
    t = np.arange(0, 0.3, 1e-4)
    x = x0 * np.exp(-t / tau)
    # Linear interpolation between samples 0.1 ms apart: error ~ dt^2 / (2 tau) = 2.5e-7 s.
    assert settling_time(t, x, band=band) == pytest.approx(tau * math.log(x0 / band), abs=1e-6)


def test_settling_time_counts_the_last_exit_from_the_band():
    # A damped oscillation re-leaves the band after its first entry: the later time counts.
    zeta, wn, x0, band = 0.2, 400.0, 0.2e-3, 10e-6
    t = np.arange(0, 0.2, 1e-5)
    wd, s = wn * math.sqrt(1 - zeta ** 2), zeta * wn
    x = x0 * np.exp(-s * t) * (np.cos(wd * t) + s / wd * np.sin(wd * t))
    ts = settling_time(t, x, band=band)
    after = t >= ts + 1e-5
    assert np.all(np.abs(x[after]) <= band)
    assert np.max(np.abs(x[(t > ts - 2e-3) & (t < ts - 1e-5)])) > band
    # The envelope bound x0 e^{-s t}/sqrt(1-zeta^2) reaches the band a little after ts.
    envelope = math.log(x0 / (band * math.sqrt(1 - zeta ** 2))) / s
    assert ts <= envelope


def test_settling_time_none_when_outside_at_end_and_relative_to_window():
    t = np.linspace(0, 1, 1001)
    assert settling_time(t, 1e-3 * np.ones_like(t)) is None
    assert settling_time(t, np.zeros_like(t)) == 0.0
    df = pd.DataFrame({"time": t, "p.x": np.where(t < 0.7, 1e-3, 0.0)})
    got = compute_metrics(df, {"settling_time": {"variables": ["p.x"], "window": [0.5, 1.0]}})
    # crossing between samples 0.699 (error 1 mm, outside) and 0.7 (0): interpolated at
    # 0.699 + (1e-3 - 1e-5)/1e-3 * 1e-3 s, measured from the window start 0.5 s.
    assert got["settling_time_x"] == pytest.approx(0.699 + 0.99e-3 - 0.5, abs=1e-12)


def test_overshoot_of_second_order_free_response_matches_closed_form():
    # Free response from x0 at rest: first peak past zero is -x0 exp(-zeta pi / sqrt(1-zeta^2)).
    zeta, wn, x0 = 0.3, 500.0, 0.2e-3
    t = np.arange(0, 0.1, 1e-6)
    wd, s = wn * math.sqrt(1 - zeta ** 2), zeta * wn
    x = x0 * np.exp(-s * t) * (np.cos(wd * t) + s / wd * np.sin(wd * t))
    expected = x0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))
    assert overshoot(t, x) == pytest.approx(expected, rel=1e-6)
    assert overshoot(t, -x) == pytest.approx(expected, rel=1e-6)
    # Monotone approach: no overshoot.
    assert overshoot(t, x0 * np.exp(-t / 0.01)) == 0.0


def test_contact_metrics_on_a_known_flag():
    t = np.arange(0, 1.0, 0.01)       # 100 samples, dt = 0.01 s
    c = np.zeros_like(t)
    c[:20] = 1.0                       # resting on the bearing until 0.2 s
    c[50:53] = 1.0                     # an impact lasting 0.03 s
    c[70:71] = 1.0                     # a second impact, 0.01 s
    assert contact_time(t, c) == pytest.approx(0.24)
    assert impacts(t, c) == 2.0
    # Placed exactly at the clearance: the flag reads 0 for one sample (10 ms here), then the
    # resting contact, which is not an impact if it starts within start_window.
    c[0] = 0.0
    assert impacts(t, c, start_window=0.015) == 2.0
    assert impacts(t, c) == 3.0
    assert liftoff_time(t, c) == pytest.approx(0.71)
    c[-1] = 1.0
    assert liftoff_time(t, c) is None
    assert liftoff_time(t, np.zeros_like(t)) == 0.0


def test_far_side_margin_and_contact():
    t = np.linspace(0, 1, 11)
    x = 0.2e-3 * np.array([1, 0.5, 0, -0.3, -0.1, 0, 0, 0, 0, 0, 0])
    assert far_side_margin(t, x, clearance=0.2e-3) == pytest.approx(0.14e-3)
    assert far_side_contact(t, x, clearance=0.2e-3) == 0.0
    x[3] = -0.2e-3
    assert far_side_contact(t, x, clearance=0.2e-3) == 1.0
    # An axis starting at the centre: either side counts.
    assert far_side_margin(t, np.array([0, 5e-5] + [0] * 9), clearance=0.2e-3) == \
        pytest.approx(1.5e-4)


def test_steady_state_metrics_of_a_sinusoid():
    # x = c + A sin(w t) over whole periods: one-sided = A, p-p = 2A, mean = c.
    A, c, f = 30e-6, 5e-6, 83.33
    t = np.linspace(0, 10 / f, 20001)
    x = c + A * np.sin(2 * math.pi * f * t)
    assert one_sided_fluctuation(t, x) == pytest.approx(A, rel=1e-6)
    assert peak_to_peak(t, x) == pytest.approx(2 * A, rel=1e-6)
    assert steady_offset(t, x) == pytest.approx(c, abs=1e-12)
    # Circular orbit of radius r about (c, -c).
    r = 12e-6
    ox = c + r * np.cos(2 * math.pi * f * t)
    oy = -c + r * np.sin(2 * math.pi * f * t)
    assert orbit_radius(t, ox, oy) == pytest.approx(r, rel=1e-9)


def test_current_metrics_and_control_power_eq18():
    # Paper 000 eq (18): mean of (I sin)^2 over whole periods is I^2/2.
    amp, f = 1.5, 50.0
    t = np.linspace(0, 4 / f, 40001)
    i = amp * np.sin(2 * math.pi * f * t)
    assert control_power(t, i) == pytest.approx(amp ** 2 / 2, rel=1e-8)
    assert rms_current(t, i) == pytest.approx(amp / math.sqrt(2), rel=1e-8)
    assert max_current(t, i) == pytest.approx(amp, rel=1e-8)
    # Clipped at 1 A: |sin| >= 0.99/1.5 for a fraction 1 - (2/pi) asin(0.66) of the time.
    frac = 1 - 2 / math.pi * math.asin(0.99 / amp)
    # Each of the 8 crossings of the limit in 4 periods counts to within one sample interval.
    clipped = np.clip(i, -1.0, 1.0)
    assert time_at_current_limit(t, clipped, limit=1.0) == pytest.approx(frac * t[-1],
                                                                         abs=8 * (t[1] - t[0]))


def test_compute_metrics_names_windows_nan_and_errors():
    t = np.linspace(0, 1, 101)
    df = pd.DataFrame({"time": t, "plant.x": np.sin(t), "plant.y": np.cos(t),
                       "plant.i_x": 2 * t, "plant.z": np.where(t > 0.5, np.nan, 0.0)})
    df.attrs["units"] = {"plant.x": "m", "plant.y": "m", "plant.i_x": "A", "plant.z": "m"}
    got = compute_metrics(df, {
        "max_current": {"variables": ["plant.i_x"], "window": [0.0, 0.5]},
        "peak_to_peak": {"variables": ["plant.x", "plant.z"]},
        "orbit_radius": {"variables": ["plant.x", "plant.y"]},
    })
    assert got["max_current_i_x"] == pytest.approx(1.0)
    assert got["peak_to_peak_x"] == pytest.approx(math.sin(1.0))
    assert got["peak_to_peak_z"] is None          # NaN in the data
    # (sin t, cos t) on [0, 1] about its mean centre (1 - cos 1, sin 1): farthest at both ends,
    # r^2 = 3 - 2 cos 1 - 2 sin 1; trapezoidal means on 101 samples are good to ~1e-5.
    assert got["orbit_radius"] == pytest.approx(math.sqrt(3 - 2 * math.cos(1) - 2 * math.sin(1)),
                                                rel=1e-5)
    with pytest.raises(ConfigurationError, match="settling_time"):
        compute_metrics(df, {"settling_tme": {"variables": ["plant.x"]}})
    with pytest.raises(ConfigurationError, match="band"):
        compute_metrics(df, {"settling_time": {"variables": ["plant.x"], "bnd": 1}})
    with pytest.raises(ConfigurationError, match="plant.x"):
        compute_metrics(df, {"settling_time": {"variables": ["plant.xx"]}})
    with pytest.raises(ConfigurationError, match="exactly 2"):
        compute_metrics(df, {"orbit_radius": {"variables": ["plant.x"]}})
    assert metric_unit("peak_to_peak_x", df.attrs["units"]) == "m"
    assert metric_unit("max_current_i_x") == "A"
    assert metric_unit("settling_time_z") == "s"


def test_registry_describes_every_value_name():
    assert METRICS["settling_time"].unit == "s"
    unit, text = METRICS["one_sided_fluctuation_z"]
    assert unit == "m" and "one-sided displacement fluctuation" in text and text.endswith("(z)")
    register("stiffness_test_only", "N/m", "a closed form registered by another module")
    assert METRICS["stiffness_test_only"] == ("N/m", "a closed form registered by another module")
    with pytest.raises(ValueError):
        register("stiffness_test_only", "N/m", "twice")
    with pytest.raises(KeyError):
        METRICS["no_such_metric"]


# --- chatter metrics -------------------------------------------------------------------------

def test_state_settling_time_waits_for_the_slowest_of_position_velocity_and_current():
    """q = q0 e^{-t/tq}, v = q', i = i0 e^{-t/ti}: each leaves its band for good at
    tau ln(amplitude / band); the metric is the latest of the three, to within one sample
    (it returns the first sample inside, no interpolation)."""
    dt = 1e-5
    t = np.arange(0, 0.2, dt)
    q0, tq, i0, ti = 0.2e-3, 5e-3, 3.0, 20e-3
    q = q0 * np.exp(-t / tq)
    v = -q / tq
    i = i0 * np.exp(-t / ti)
    bq, bv, bi = 10e-6, 6.5e-3, 0.1
    times = [tq * math.log(q0 / bq), tq * math.log(q0 / tq / bv), ti * math.log(i0 / bi)]
    got = state_settling_time(t, q, v, i, band_position=bq, band_velocity=bv, band_current=bi)
    assert max(times) <= got <= max(times) + dt
    # A current limit cycle that never decays: never settled, however quiet the position.
    chatter = 3.9 * np.sin(2 * math.pi * 1200 * t)
    assert state_settling_time(t, q, v, chatter) is None
    # The bias current of the z axis is the target, not an error.
    assert state_settling_time(t, q, v, i - 0.1635, current_target=-0.1635) == got


def test_state_settling_time_is_named_per_axis():
    t = np.linspace(0, 0.1, 1001)
    df = pd.DataFrame({"time": t, "plant.x": 0.0 * t, "plant.v_x": 0.0 * t,
                       "plant.i_x": np.where(t < 0.05, 1.0, 0.0),
                       "plant.z": 0.0 * t, "plant.v_z": 0.0 * t, "plant.i_z": -0.2 + 0.0 * t})
    got = compute_metrics(df, {"state_settling_time": [
        {"variables": ["plant.x", "plant.v_x", "plant.i_x"]},
        {"variables": ["plant.z", "plant.v_z", "plant.i_z"], "current_target": -0.2}]})
    assert got["state_settling_time_x"] == pytest.approx(0.05, abs=1e-12)
    assert got["state_settling_time_z"] == 0.0
    with pytest.raises(ConfigurationError, match="exactly 3 variables"):
        compute_metrics(df, {"state_settling_time": {"variables": ["plant.x", "plant.v_x"]}})


@pytest.mark.parametrize("amp, freq, bias", [(3.9, 1200.0, 0.0), (0.05, 333.0, -0.16)],
                         ids=["paper-gains-chatter", "small-with-bias"])
def test_limit_cycle_amplitude_and_frequency_of_a_sinusoid(amp, freq, bias):
    """A sin(2 pi f t + phase) + bias over a window that is not a whole number of periods.
    Amplitude: sampled at dt the peak is missed by at most A (1 - cos(pi f dt)). Frequency:
    the upward mean crossings are located by linear interpolation, error O((2 pi f dt)^2) per
    crossing, over a span of about f T periods: 1e-6 relative."""
    dt = 1e-6
    t = np.arange(0.2, 0.3, dt)
    i = amp * np.sin(2 * math.pi * freq * t + 0.3) + bias
    tol = amp * (1 - math.cos(math.pi * freq * dt))
    assert limit_cycle_amplitude(t, i) == pytest.approx(amp, abs=tol + 1e-15)
    assert limit_cycle_frequency(t, i, min_amplitude=0.0) == pytest.approx(freq, rel=1e-6)


def test_limit_cycle_frequency_none_without_a_limit_cycle():
    t = np.arange(0.0, 0.1, 1e-4)
    quiet = 1e-4 * np.sin(2 * math.pi * 1000 * t)         # 0.1 mA: below the 10 mA default
    assert limit_cycle_frequency(t, quiet) is None
    assert limit_cycle_amplitude(t, quiet, min_amplitude=0.01) is None
    assert limit_cycle_frequency(t, np.exp(-t / 0.01)) is None   # a decay crosses no mean twice


def test_control_effort_of_a_sinusoid_over_whole_periods():
    """int (A sin(w t))^2 dt over n periods = A^2 n T / 2; trapezoidal rule on a periodic
    integrand over whole periods is exact to rounding."""
    amp, f, n = 2.0, 50.0, 7
    t = np.linspace(0.0, n / f, 7001)
    i = amp * np.sin(2 * math.pi * f * t) - 0.16
    assert control_effort(t, i, target=-0.16) == pytest.approx(amp ** 2 * n / f / 2, rel=1e-12)
    # int of a constant bias c over T is c^2 T
    assert control_effort(t, np.full_like(t, 0.5)) == pytest.approx(0.25 * n / f, rel=1e-12)


def test_variable_structure_active_fraction():
    """p < 1 on [0, 2.2 ms) of a 300 ms window, sampled every 0.1 ms: 22 intervals of 3000."""
    t = np.round(np.arange(0, 3001) * 1e-4, 12)
    p = np.where(t < 2.2e-3 - 1e-9, 0.4, 1.0)
    assert variable_structure_active(t, p) == pytest.approx(22 / 3000, rel=1e-12)
    assert variable_structure_active(t, np.ones_like(t)) == 0.0


def test_compute_metrics_takes_a_recording_of_numbers_as_one_block_with_the_same_values(
        monkeypatch):
    """A recording of float columns only, built as the Recorder builds it (one 2-D block,
    columns its views), is read as views of that one array; every value equals the one read
    column by column, as a frame with an integer column (a second block) still is read."""
    from cosim.metrics import core

    t = np.linspace(0, 0.3, 301)
    block = np.stack([t, 1e-4 * np.exp(-t / 0.01) * np.cos(300 * t), np.sin(50 * t) + 1.5,
                      np.where(t > 0.2, np.nan, t), (t > 0.1).astype(float)])
    numbers = pd.DataFrame(block.T, columns=["time", "plant.x", "plant.i_x", "plant.z",
                                             "plant.contact"], copy=False)
    mixed = numbers.assign(**{"plant.mode": np.arange(301) % 3})
    spec = {"settling_time": {"variables": ["plant.x", "plant.z"]},
            "max_current": {"variables": ["plant.i_x"], "window": [0.05, 0.25]},
            "rms_current": {"variables": ["plant.i_x"]},
            "liftoff_time": {"variables": ["plant.contact"]},
            "steady_offset": [{"variables": ["plant.x"], "window": [0.2, 0.3]}]}
    values, where = core._float_block(numbers)
    assert values is not None and list(where) == list(numbers.columns)
    assert np.shares_memory(values, block)
    assert core._float_block(mixed) == (None, {})
    # A repeated label or no time column: column by column (a label would name two views).
    repeated = pd.DataFrame(block.T, columns=["time", "plant.x", "plant.x", "plant.z",
                                              "plant.contact"], copy=False)
    untimed = numbers.rename(columns={"time": "t"})
    assert core._float_block(repeated) == (None, {})
    assert core._float_block(untimed) == (None, {})
    got = compute_metrics(numbers, spec)
    assert got["settling_time_z"] is None and got["settling_time_x"] is not None
    assert compute_metrics(mixed, spec) == got
    monkeypatch.setattr(core, "_float_block", lambda df: (None, {}))
    assert compute_metrics(numbers, spec) == got
