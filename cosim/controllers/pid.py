"""Decentralised digital PID controller of the 3-DOF magnetic bearing (paper 002, Fig. 5 and 8).

Sign convention of paper 002 eq (2): F = k_s q - k_i i, so a positive displacement q needs a
positive current to be pulled back: the law is i = +kp e + ki int(e) dt + kd de/dt with
e = q - setpoint (the error in that sign), not the usual -kp e.

Per axis and per sample k (period Ts):

    e_k  = q_k - r                       q_k: measured position (noise, ADC)
    d_k  = (tau d_{k-1} + kd (q_k - q_{k-1})) / (tau + Ts)   derivative of the measurement,
                                                              backward Euler of kd s/(tau s + 1)
    v_k  = kp e_k + I_k + d_k,   u_k = clip(v_k, -i_max, i_max)
    I_{k+1} = I_k + Ts ki e_k                     (integral in A, forward Euler)

Anti-windup (``tracking_time``): 0 selects clamping, i.e. conditional integration: the integral
is frozen while the output is clipped and ki e would drive it further into the clip; > 0 selects
back-calculation, I_{k+1} = I_k + Ts (ki e_k + (u_k - v_k) / tracking_time).
The derivative acts on the measurement so that a setpoint step gives no derivative kick.
"""
from __future__ import annotations

import math

import numpy as np

from cosim.controllers.sensing import AdcSensor, FilteredDerivative, OutputDelay, SampleClock
from cosim.design.linearize import AXES
from cosim.design.pid import default_pid_gains
from cosim.errors import ConfigurationError
from cosim.slaves.python_slave import Param, Port, PythonSlave

DEFAULT_SAMPLE_PERIOD = 1e-4
DEFAULT_TAU_D = 5e-5


def _axis_params(gains: dict[str, tuple[float, float, float]]) -> tuple[Param, ...]:
    out = []
    for a in AXES:
        kp, ki, kd = gains[a]
        out += [Param(f"kp_{a}", kp, "A/m", f"proportional gain, axis {a}"),
                Param(f"ki_{a}", ki, "A/(m.s)", f"integral gain, axis {a}"),
                Param(f"kd_{a}", kd, "A.s/m", f"derivative gain, axis {a}"),
                Param(f"setpoint_{a}", 0.0, "m", f"position setpoint, axis {a}")]
    return tuple(out)


COMMON_PARAMS = (
    Param("sample_period", DEFAULT_SAMPLE_PERIOD, "s", "controller sample period (10 kHz default)"),
    Param("tau_d", DEFAULT_TAU_D, "s", "derivative filter time constant (cutoff 1/(2 pi tau_d))"),
    Param("i_max", 4.0, "A", "output clip +-i_max (rated current, paper 002 Table 1)"),
    Param("delay", 0.0, "", "computation delay in samples: 0 or 1"),
    Param("adc_lsb", 0.0, "m", "ADC quantisation step in metres; 0 = off"),
    Param("noise_std", 0.0, "m", "standard deviation of the sensor noise; 0 = off"),
    Param("seed", 0.0, "", "seed of the sensor noise (non-negative integer)"),
)


def check_common(slave: PythonSlave) -> None:
    """Validate the shared sampling/sensing parameters of a controller slave."""
    p = slave.p
    rules = [("sample_period", p.sample_period > 0, "> 0"),
             ("tau_d", p.tau_d >= 0, ">= 0"),
             ("i_max", p.i_max > 0, "> 0"),
             ("delay", p.delay in (0.0, 1.0), "0 or 1"),
             ("adc_lsb", p.adc_lsb >= 0, ">= 0"),
             ("noise_std", p.noise_std >= 0, ">= 0"),
             ("seed", p.seed >= 0 and float(p.seed).is_integer(), "a non-negative integer")]
    for name, ok, rule in rules:
        value = getattr(p, name)
        if not ok or not math.isfinite(value):
            raise ConfigurationError(f"slave {slave.name!r}: parameter {name!r} = {value!r} "
                                     f"must be {rule}")


def start_sensing(slave: PythonSlave, start_time: float) -> None:
    """Create the sample clock, ADC sensor and derivative filter of ``COMMON_PARAMS`` on
    ``slave`` (three channels x, y, z), sampling from ``start_time`` (s)."""
    p = slave.p
    slave.clock = SampleClock(p.sample_period, slave.name)
    slave.clock.reset(start_time)
    slave.sensor = AdcSensor(3, p.adc_lsb, p.noise_std, int(p.seed))
    slave.deriv = FilteredDerivative(3, p.tau_d, p.sample_period)


def retune_sensing(slave: PythonSlave) -> None:
    """Apply changed sensing parameters during a run (a scenario event): ADC step, noise level
    and derivative filter take effect at the next sample; the sample period and the delay fix
    the structure of the discrete controller and cannot change once instantiated."""
    p = slave.p
    for name, now in (("sample_period", slave.clock.period), ("delay", slave.delay.samples)):
        if getattr(p, name) != now:
            raise ConfigurationError(f"slave {slave.name!r}: parameter {name!r} cannot change "
                                     f"during a run (was {now!r}, set to {getattr(p, name)!r})")
    slave.sensor.lsb = p.adc_lsb
    slave.sensor.noise_std = p.noise_std
    slave.deriv.a = p.tau_d / (p.tau_d + p.sample_period)
    slave.deriv.b = 1.0 / (p.tau_d + p.sample_period)


class DecentralizedPID(PythonSlave):
    """Three independent digital PID loops (x, y, z) with sensing, anti-windup and output clip.

    Inputs x, y, z (m): positions as the sensors see them (connect ``x_meas`` for runout).
    Outputs i_cmd_x, i_cmd_y, i_cmd_z (A). Parameters per axis kp_*, ki_*, kd_*, setpoint_*
    and the shared ones of ``COMMON_PARAMS`` plus ``tracking_time`` (s, anti-windup). The default
    gains come from ``cosim.design.pid.default_pid_gains``; gravity on z is taken up by the integrator.
    Runs at ``sample_period``; stepped with a finer step it samples at t0 + k Ts and holds.
    """

    inputs = tuple(Port(a, "m", 0.0, f"measured position {a}") for a in AXES)
    outputs = tuple(Port(f"i_cmd_{a}", "A", 0.0, f"current command {a}") for a in AXES)
    parameters = _axis_params(default_pid_gains()) + COMMON_PARAMS + (
        Param("tracking_time", 0.0, "s", "anti-windup: 0 = clamping, > 0 = back-calculation "
                                         "with this tracking time"),)

    def check_parameters(self) -> None:
        check_common(self)
        for a in AXES:
            for g in ("kp", "ki", "kd"):
                v = getattr(self.p, f"{g}_{a}")
                if not math.isfinite(v):
                    raise ConfigurationError(f"slave {self.name!r}: parameter {g}_{a} = {v!r} "
                                             f"must be finite")
        if self.p.tracking_time < 0:
            raise ConfigurationError(f"slave {self.name!r}: parameter 'tracking_time' = "
                                     f"{self.p.tracking_time!r} must be >= 0")

    def initialize(self, start_time: float) -> None:
        start_sensing(self, start_time)
        self.delay = OutputDelay(3, int(self.p.delay), np.zeros(3))
        self.integral = [0.0, 0.0, 0.0]
        self.u = [0.0, 0.0, 0.0]
        self._load_gains()
        self.out[:] = 0.0

    def parameters_changed(self) -> None:
        self.check_parameters()
        retune_sensing(self)
        self._load_gains()

    def _load_gains(self) -> None:
        p = self.p
        self.axes = [tuple(getattr(p, f"{g}_{a}") for g in ("kp", "ki", "kd", "setpoint"))
                     for a in AXES]
        self.i_max = p.i_max
        self.tracking_time = p.tracking_time
        self.ts = p.sample_period
        self._ideal_sensor = self.sensor.noise_std == 0.0 and self.sensor.lsb == 0.0

    def compiled_kernel(self, h: float):
        """This step compiled (:func:`cosim.controllers.kernels.pid_kernel`) for the compiled
        time loop, stepped with ``h`` (s); None for a subclass with its own step, or where the
        kernel does not apply (a noisy or quantising sensor)."""
        if type(self).step is not DecentralizedPID.step:
            return None
        from cosim.controllers.kernels import pid_kernel
        return pid_kernel(self, h)

    def step(self, t: float, h: float) -> None:
        # The filter's update (FilteredDerivative.update) and the delay (OutputDelay.apply) are
        # inlined, as their calls cost as much as the law, with the same floating-point
        # operations in the same order (tests/test_controller_step.py holds this step equal to
        # the blocks' calls bit for bit); an ideal sensor passes its samples through.
        if not self.clock.due(t, h):
            return
        q = self.inp_items.tolist()
        if not self._ideal_sensor:
            q = self.sensor.measure(q)
        deriv = self.deriv
        if deriv.started:
            a, b = deriv.a, deriv.b
            d0, d1, d2 = deriv.value
            q0, q1, q2 = q
            p0, p1, p2 = deriv.prev
            d = deriv.value = [a * d0 + b * (q0 - p0), a * d1 + b * (q1 - p1),
                               a * d2 + b * (q2 - p2)]
        else:
            deriv.started = True
            d = deriv.value
        deriv.prev = q  # a list of its own (tolist or the sensor's)
        i_max, tt, ts = self.i_max, self.tracking_time, self.ts
        integral, u = self.integral, self.u
        for n, (kp, ki, kd, setpoint) in enumerate(self.axes):
            e = q[n] - setpoint
            v = kp * e + integral[n] + kd * d[n]
            un = i_max if v > i_max else (-i_max if v < -i_max else v)
            drive = ki * e
            if tt > 0.0:
                integral[n] += ts * (drive + (un - v) / tt)
            elif un == v or drive * v <= 0.0:
                # Clamping: frozen while clipped and the integral would push further in.
                integral[n] += ts * drive
            u[n] = un
        out = self.out_items
        if self.delay.samples:
            delay = self.delay
            out[0], out[1], out[2] = delay.held
            delay.held = u[:]
        else:
            out[0], out[1], out[2] = u
