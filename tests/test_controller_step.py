"""The controllers' Python steps with the sensing blocks inlined, against the blocks' calls.

``DecentralizedPID.step`` and ``VSSVS.step`` inline the per-sample work of the blocks of
:mod:`cosim.controllers.sensing` (the ideal sensor's pass-through, the filtered derivative, the
computation delay) and write their outputs through memoryviews of the slave's values
(``inp_items``, ``out_items``). The reference here is the step written with the blocks' own calls
(``SampleClock.due``, ``AdcSensor.measure``, ``FilteredDerivative.update``, ``OutputDelay.apply``)
and numpy writes: equal bit for bit, in every branch (ideal and noisy sensor, delay, clamping and
back-calculation, the clip, stepped at and finer than the sample period, gains changed and a
snapshot restored mid-run). Then the views: they follow the slave's values through a snapshot, a
deep copy and a pickle.
"""
import copy
import pickle
from pathlib import Path

import numpy as np
import pytest

from cosim.controllers.pid import DecentralizedPID
from cosim.controllers.vssvs import VSSVS
from cosim.errors import SlaveError
from tests.test_vssvs_fast import CASES as VSSVS_CASES  # the law's cases, one list

TS = 1e-4
REFERENCE = Path(__file__).parent / "fixtures" / "controller_reference.npz"


def _reference_pid_step(c, t, h):
    """The PID step with the blocks' calls (the step as it was before the inlining)."""
    if not c.clock.due(t, h):
        return
    q = c.sensor.measure(c.inp.tolist())
    d = c.deriv.update(q)
    for n, (kp, ki, kd, setpoint) in enumerate(c.axes):
        e = q[n] - setpoint
        v = kp * e + c.integral[n] + kd * d[n]
        un = c.i_max if v > c.i_max else (-c.i_max if v < -c.i_max else v)
        drive = ki * e
        if c.tracking_time > 0.0:
            c.integral[n] += c.ts * (drive + (un - v) / c.tracking_time)
        elif un == v or drive * v <= 0.0:
            c.integral[n] += c.ts * drive
        c.u[n] = un
    c.out[:] = c.delay.apply(c.u)


def _inputs(h):
    """The recorded orbit of every regime (resampled to the step ``h``), then steps that drive
    the integral and the clip."""
    data = np.load(REFERENCE)
    t = np.arange(len(data["t"]) * round(TS / h)) * h
    q = np.stack([np.interp(t, data["t"], data["q"][:, n]) for n in range(3)], axis=1)
    t2 = t[-1] + h * np.arange(1, 801)
    q2 = 1.5e-4 * np.sign(np.sin(60.0 * t2))[:, None] * np.array([1.0, -0.7, 0.4])
    return np.concatenate([t, t2]), np.concatenate([q, q2])


def _make(cls, params):
    c = cls(**params)
    c.name = "c"
    c.instantiate(0.0, {})
    return c


def _state(c):
    parts = {k: vars(getattr(c, k)).copy() for k in ("clock", "deriv", "delay")}
    parts["sensor_draws"] = c.sensor.rng.bit_generator.state
    return parts, list(c.integral), list(getattr(c, "u", []))


def _run(c, t, q, h, step, change_at=None, snapshot_at=None):
    """Outputs per step; at ``change_at`` the x gain drops by 20 % (a scenario event), at
    ``snapshot_at`` a snapshot is taken, 50 steps run and are thrown away, and it is restored."""
    out = np.zeros((len(t), len(c.out)))
    for k in range(len(t)):
        if k == change_at:
            ref = c._param_ref["kp_x"]
            c.set_real(np.array([ref]), np.array([0.8 * c.values[ref]]))
        if k == snapshot_at:
            snap = c.get_state()
            for j in range(k, k + 50):
                c.inp[:] = 3.0 * q[j]
                step(c, float(t[j]), h)
            c.set_state(snap)
        c.inp[:] = q[k]
        step(c, float(t[k]), h)
        out[k] = c.out
    return out


PID_CASES = {
    "defaults": {},
    "integral on every axis, setpoints, back-calculation": {
        "ki_x": 3e4, "setpoint_x": 2e-5, "setpoint_z": -1e-5, "tracking_time": 1e-3},
    "sensing, delay, tight clip": {"adc_lsb": 1e-6, "noise_std": 2e-7, "seed": 3, "delay": 1,
                                   "i_max": 1.0, "tau_d": 2e-4},
}


@pytest.mark.parametrize("h", [TS, TS / 4], ids=["at Ts", "Ts/4"])
@pytest.mark.parametrize("case", list(PID_CASES))
def test_pid_step_equals_the_blocks_calls_bit_for_bit(case, h):
    t, q = _inputs(h)
    fast, ref = _make(DecentralizedPID, PID_CASES[case]), _make(DecentralizedPID, PID_CASES[case])
    events = {"change_at": len(t) // 3, "snapshot_at": len(t) // 2}
    got = _run(fast, t, q, h, DecentralizedPID.step, **events)
    want = _run(ref, t, q, h, _reference_pid_step, **events)
    assert np.ptp(want[:, 0]) > 0.5 and (np.abs(want) == fast.i_max).any()  # the clip acts
    np.testing.assert_array_equal(got, want)
    assert _state(fast) == _state(ref)


def _loop_path(c, t, h):
    """VSSVS.step with the law as the loop over the axes and the blocks' calls."""
    c._law = None
    return VSSVS.step(c, t, h)


@pytest.mark.parametrize("h", [TS, TS / 4], ids=["at Ts", "Ts/4"])
@pytest.mark.parametrize("case", list(VSSVS_CASES))
def test_vssvs_step_equals_the_blocks_calls_bit_for_bit(case, h):
    t, q = _inputs(h)
    fast, ref = _make(VSSVS, VSSVS_CASES[case]), _make(VSSVS, VSSVS_CASES[case])
    got = _run(fast, t, q, h, VSSVS.step, snapshot_at=len(t) // 2)
    want = _run(ref, t, q, h, _loop_path, snapshot_at=len(t) // 2)
    assert callable(fast._law) and ref._law is None
    assert np.ptp(want[:, 0]) > 0.1 and ((want[:, 3:6] > 0) & (want[:, 3:6] < 1)).any()
    np.testing.assert_array_equal(got, want)
    assert _state(fast) == _state(ref)


@pytest.mark.parametrize("cls", [DecentralizedPID, VSSVS])
def test_a_step_longer_than_the_sample_period_is_refused_as_the_clock_refuses_it(cls):
    c = _make(cls, {})
    c.step(0.0, TS)
    before = c.out.copy()
    with pytest.raises(SlaveError, match="longer than the sample period"):
        c.step(TS, 2 * TS)         # due: still refused
    with pytest.raises(SlaveError, match="longer than the sample period"):
        c.step(1.5 * TS, 2 * TS)   # not due
    assert c.clock.count == 1
    np.testing.assert_array_equal(c.out, before)


@pytest.mark.parametrize("cls", [DecentralizedPID, VSSVS])
def test_the_memoryviews_follow_the_values_through_snapshot_copy_and_pickle(cls):
    c = _make(cls, {})
    outputs = np.arange(len(c.out)) + len(c.values) - len(c.out)
    c.inp[:] = [2e-5, -1e-5, 3e-5]
    c.step(0.0, TS)
    state = c.get_state()
    assert not {"inp", "out", "inp_items", "out_items"} & set(state)
    c.inp[:] = [9e-5, 9e-5, 9e-5]
    c.step(TS, TS)
    c.set_state(state)
    # Restored into the same values: the master's view and the slave's memoryviews still
    # write and read there.
    c.inp[:] = [3e-5, 1e-5, -2e-5]
    c.step(TS, TS)
    assert c.get_real(outputs).tolist() == c.out.tolist() == c.out_items.tolist()
    first = c.out.copy()
    # (The VSSVS's specialised law, made by exec, is not picklable: a deep copy only.)
    copies = [copy.deepcopy(c)] + ([pickle.loads(pickle.dumps(c))] if cls is DecentralizedPID
                                   else [])
    for other in copies:
        assert np.shares_memory(other.out, other.values)
        assert np.shares_memory(np.asarray(other.out_items), other.values)
        assert np.shares_memory(np.asarray(other.inp_items), other.values)
        assert not np.shares_memory(other.values, c.values)
        other.inp[:] = [-4e-5, 2e-5, 1e-5]
        other.step(2 * TS, TS)           # moves the copy only
        assert other.get_real(outputs).tolist() == other.out.tolist()
        assert not np.array_equal(other.out, first)
        np.testing.assert_array_equal(c.out, first)
    c.inp[:] = [-4e-5, 2e-5, 1e-5]
    c.step(2 * TS, TS)
    np.testing.assert_array_equal(c.out, other.out)   # the copy steps as the original
