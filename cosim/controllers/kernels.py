"""Compiled steps of the decentralised PID, the VSSVS controller and the zero-power PID, for
the compiled time loop (:mod:`cosim.master.compiled`): C functions in ``kernels.c`` beside this
module (compiled once per machine by :mod:`cosim.native_build`) doing the same floating-point
operations in the same order as :meth:`cosim.controllers.pid.DecentralizedPID.step`,
:meth:`cosim.controllers.vssvs.VSSVS.step` and
:meth:`cosim.controllers.zero_power.ZeroPowerPID.step` (which stay the reference;
``tests/test_compiled_loop.py`` holds the two equal bit for bit).

Each kernel is ``int64 step(t, h, double *values, double *state)``: ``values`` is the slave's
own value array (parameters, inputs, outputs), ``state`` everything else the Python object
keeps between samples, packed by :func:`pid_kernel` / :func:`vssvs_kernel` /
:func:`zero_power_kernel` and unpacked after the compiled steps. Offered for the ideal sensor
only (no noise, no ADC quantisation): the noise comes from numpy's ``default_rng``, which
compiled code would not reproduce.

State layout (float64), shared head: 0 first input and 1 first output in ``values``; the
sample clock 2 t0, 3 next_k, 4 count, 5 tolerance, 6 next sample time, 7 period; the
derivative filter 8 a, 9 b, 10 started, 11-13 previous sample, 14-16 derivative; 17-19 the
integrals; 20 delay samples, 21-23 the held output. PID from 24: i_max, tracking time, Ts,
u[3], then kp, ki, kd, setpoint per axis. VSSVS from 24: i_max, Ts, then per axis k1p, k1d,
k2p, k2d, r11, 2 r12, r22, k1'R^-1k1, u0, i_ff, ki, setpoint (:meth:`VSSVS._load`), then the
three commands held for the delay.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.master.compiled import Kernel, function_address
from cosim.native_build import library

_LIB = library(Path(__file__).with_suffix(".c"))
_HEAD = 24
_PID_AXES = _HEAD + 6
_VSSVS_AXES = _HEAD + 2

_PID_STEP, _VSSVS_STEP, _ZERO_POWER_STEP = (
    function_address(getattr(_LIB, name)) for name in ("pid_step", "vssvs_step",
                                                        "zero_power_step"))


def _pack_common(slave, s: np.ndarray) -> None:
    clock, deriv = slave.clock, slave.deriv
    n_p = len(slave.parameters)
    s[0], s[1] = n_p, n_p + len(slave.inputs)
    s[2:8] = (clock.t0, clock.next_k, clock.count, clock._tol, clock._next, clock.period)
    s[8:11] = (deriv.a, deriv.b, 1.0 if deriv.started else 0.0)
    s[11:14] = deriv.prev
    s[14:17] = deriv.value
    s[17:20] = slave.integral
    s[20] = slave.delay.samples
    s[21:24] = slave.delay.held


def _unpack_common(slave, s: np.ndarray) -> None:
    clock, deriv = slave.clock, slave.deriv
    clock.next_k, clock.count, clock._next = int(s[3]), int(s[4]), float(s[6])
    deriv.started = bool(s[10])
    deriv.prev = s[11:14].tolist()
    deriv.value = s[14:17].tolist()
    slave.integral = s[17:20].tolist()
    slave.delay.held = s[21:24].tolist()


def _ideal(slave, h: float) -> bool:
    """The kernel takes the ideal sensor only, and a step the sample clock accepts (the
    Python step raises for a longer one: that run keeps the Python loop)."""
    return slave.sensor.noise_std == 0.0 and slave.sensor.lsb == 0.0 and \
        h <= slave.clock._longest and len(slave.inputs) == 3


def pid_kernel(slave, h: float) -> Kernel | None:
    """The compiled step of a :class:`~cosim.controllers.pid.DecentralizedPID` stepped with
    ``h`` (s), or None where it does not apply (see module docstring)."""
    if not _ideal(slave, h):
        return None
    state = np.zeros(_PID_AXES + 12)

    def load():
        _pack_common(slave, state)
        state[_HEAD:_HEAD + 3] = (slave.i_max, slave.tracking_time, slave.ts)
        state[_HEAD + 3:_HEAD + 6] = slave.u
        state[_PID_AXES:] = [v for axis in slave.axes for v in axis]

    def store():
        _unpack_common(slave, state)
        slave.u = state[_HEAD + 3:_HEAD + 6].tolist()

    return Kernel(_PID_STEP, state, load, store, [_LIB])


def vssvs_kernel(slave, h: float) -> Kernel | None:
    """The compiled step of a :class:`~cosim.controllers.vssvs.VSSVS` stepped with ``h`` (s),
    or None where it does not apply (see module docstring)."""
    if not _ideal(slave, h):
        return None
    state = np.zeros(_VSSVS_AXES + 36 + 3)

    def load():
        _pack_common(slave, state)
        state[_HEAD:_HEAD + 2] = (slave.i_max, slave.ts)
        state[_VSSVS_AXES:_VSSVS_AXES + 36] = [v for axis in slave.axes for v in axis]

    def store():
        _unpack_common(slave, state)

    return Kernel(_VSSVS_STEP, state, load, store, [_LIB])


#: Zero-power PID state: 0 first input, 1 first output; 2 clocked (0: every step), the sample
#: clock 3 t0, 4 next_k, 5 count, 6 tolerance, 7 next sample time, 8 period; 9 kp, 10 kd,
#: 11 integral gain, 12 delta_e, 13 i_max, 14 use_delta_dot, 15 tau_d; 16 integral of the
#: command, 17 has a previous gap, 18 previous gap, 19 its time, 20 filtered gap rate.
_ZP_SIZE = 21


def zero_power_kernel(slave, h: float) -> Kernel | None:
    """The compiled step of a :class:`~cosim.controllers.zero_power.ZeroPowerPID` (or its
    :class:`~cosim.controllers.zero_power.PD`) stepped with ``h`` (s); None when its sample
    clock would refuse ``h`` (the Python step raises then)."""
    clock = slave._clock
    if clock is not None and h > clock._longest:
        return None
    state = np.zeros(_ZP_SIZE)

    def load():
        p = slave.p
        n_p = len(slave.parameters)
        state[0], state[1] = n_p, n_p + len(slave.inputs)
        if clock is not None:
            state[2:9] = (1.0, clock.t0, clock.next_k, clock.count, clock._tol, clock._next,
                          clock.period)
        state[9:16] = (p.kp, p.kd, slave.integral_gain(), p.delta_e, p.i_max, p.use_delta_dot,
                       p.tau_d)
        has_prev = slave._delta_prev is not None
        state[16:21] = (slave._integral, 1.0 if has_prev else 0.0,
                        slave._delta_prev if has_prev else 0.0, slave._t_prev, slave._rate)

    def store():
        if clock is not None:
            clock.next_k, clock.count, clock._next = int(state[4]), int(state[5]), float(state[7])
        slave._integral = float(state[16])
        slave._delta_prev = float(state[18]) if state[17] else None
        slave._t_prev, slave._rate = float(state[19]), float(state[20])

    return Kernel(_ZERO_POWER_STEP, state, load, store, [_LIB])
