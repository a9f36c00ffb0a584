"""Blocks shared by the digital controllers: sample clock, ADC model, filtered derivative, delay.

A digital AMB controller (the paper's TMS320F2812 at 10 kHz, paper 002 section 5) sees the rotor
through a position sensor and an ADC, differentiates the sampled position numerically, and applies
its output after the computation. These blocks model exactly that, per channel (axis). The
per-sample path works on short lists of Python floats: for three channels that is several times
faster than numpy calls, whose fixed overhead dominates at this size.

Signal order for one sample: true position -> + Gaussian sensor noise (seeded) -> ADC rounding to
the LSB -> control law (using a filtered derivative) -> optional one-sample computation delay ->
zero-order hold until the next sample.

The per-sample calls of the filter and the delay cost as much as a control law, so
``DecentralizedPID.step`` and the VSSVS law inline them with the same operations in the same order
(and ``kernels.c`` compiles them with the clock): a change here is made there too, and
``tests/test_controller_step.py`` holds the inlined steps equal to these blocks bit for bit.
"""
from __future__ import annotations

import math

import numpy as np

from cosim.errors import SlaveError


class SampleClock:
    """Decides at which communication points a controller with sample period ``Ts`` samples.

    The master normally steps the controller at its sample period (decimation), so every step is
    a sample. If it is stepped with a finer ``h`` the clock samples only at ``t0 + k*Ts`` and the
    outputs are held in between (zero-order hold). A step coarser than ``Ts`` would skip samples
    silently and change the discrete dynamics, so it is refused.

    Parameters
    ----------
    period : float
        Sample period Ts (s), > 0.
    owner : str
        Slave name used in error messages.
    """

    def __init__(self, period: float, owner: str):
        self.period = float(period)
        self.owner = owner
        self.t0 = 0.0
        self.next_k = 0
        self.count = 0
        # Communication points are t0 + k*h computed by the master; allow for rounding only.
        self._tol = 1e-9 * self.period
        self._longest = self.period * (1.0 + 1e-9)
        self._next = self.t0

    def reset(self, t0: float) -> None:
        self.t0 = float(t0)
        self.next_k = 0
        self.count = 0
        self._next = self.t0

    def due(self, t: float, h: float) -> bool:
        """True if a sample falls at communication point ``t`` (s) of a step of length ``h``."""
        if h > self._longest:
            raise SlaveError(self.owner, t, f"communication step h = {h:.6g} s is longer than the "
                             f"sample period {self.period:.6g} s; step this controller at its "
                             f"sample period (decimation) or a divisor of it")
        if t + self._tol >= self._next:
            self.next_k = math.floor((t + self._tol - self.t0) / self.period) + 1
            # The next sample time t0 + k Ts, computed once per sample instead of per call.
            self._next = self.t0 + self.next_k * self.period
            self.count += 1
            return True
        return False


class AdcSensor:
    """Position sensor with additive Gaussian noise and ADC quantisation, for ``n`` channels.

    Parameters
    ----------
    n : int
        Number of channels (axes).
    lsb : float
        Quantisation step of the ADC expressed in metres (m); 0 disables quantisation.
    noise_std : float
        Standard deviation of the sensor noise (m); 0 disables noise.
    seed : int
        Seed of the noise generator; the same seed gives the same noise sequence.
    """

    def __init__(self, n: int, lsb: float, noise_std: float, seed: int):
        self.n = n
        self.lsb = float(lsb)
        self.noise_std = float(noise_std)
        self.seed = int(seed)
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def measure(self, x) -> list[float]:
        """Measured values (m) of the true positions ``x`` (m, a sequence of n floats)."""
        if self.noise_std == 0.0 and self.lsb == 0.0:
            # The ideal sensor (the default): a list of floats passes through unchanged.
            return x if type(x) is list else [float(v) for v in x]
        values = [float(v) for v in x]
        if self.noise_std > 0.0:
            noise = self.rng.standard_normal(self.n).tolist()
            values = [v + self.noise_std * w for v, w in zip(values, noise)]
        if self.lsb > 0.0:
            # Mid-tread ADC: nearest code (ties to even, like numpy.round).
            lsb = self.lsb
            values = [lsb * round(v / lsb) for v in values]
        return values


class FilteredDerivative:
    """Discrete derivative with a first-order low-pass, D(s) = s / (tau s + 1), per channel.

    Backward-Euler discretisation, d_k = (tau d_{k-1} + (x_k - x_{k-1})) / (tau + Ts): stable for
    every tau >= 0 and equal to the plain backward difference for tau = 0. The first sample after a
    reset gives d = 0 (no derivative kick from the unknown previous position).

    Parameters
    ----------
    n : int
        Number of channels.
    tau : float
        Filter time constant (s), >= 0; the cutoff is 1/(2 pi tau) Hz.
    period : float
        Sample period Ts (s).
    """

    def __init__(self, n: int, tau: float, period: float):
        self.n = n
        self.a = tau / (tau + period)
        self.b = 1.0 / (tau + period)
        self.prev = [0.0] * n
        self.value = [0.0] * n
        self.started = False

    def reset(self) -> None:
        self.prev = [0.0] * self.n
        self.value = [0.0] * self.n
        self.started = False

    def update(self, x) -> list[float]:
        """Derivative estimates (unit of x per s) after sample ``x`` (sequence of n floats)."""
        if self.started:
            a, b = self.a, self.b
            if self.n == 3:
                # The bearing's three axes, unrolled: half the cost of the comprehension.
                d0, d1, d2 = self.value
                x0, x1, x2 = x
                p0, p1, p2 = self.prev
                self.value = [a * d0 + b * (x0 - p0), a * d1 + b * (x1 - p1),
                              a * d2 + b * (x2 - p2)]
            else:
                self.value = [a * d + b * (v - p) for d, v, p in zip(self.value, x, self.prev)]
        else:
            self.started = True
        self.prev = list(x)
        return self.value


class OutputDelay:
    """Optional one-sample computation delay: the value computed at sample k is applied at k+1.

    Parameters
    ----------
    n : int
        Number of channels.
    samples : int
        0 (no delay) or 1.
    initial : array_like
        Output applied before the first computed value arrives (A).
    """

    def __init__(self, n: int, samples: int, initial):
        if samples not in (0, 1):
            raise ValueError(f"delay must be 0 or 1 sample, got {samples}")
        self.samples = samples
        self.initial = [float(v) for v in np.asarray(initial, dtype=float).reshape(n)]
        self.held = list(self.initial)

    def reset(self) -> None:
        self.held = list(self.initial)

    def apply(self, u: list) -> list:
        """The value to apply now given the newly computed ``u`` (a list, returned as is when
        there is no delay, so that the caller writes its outputs in one go)."""
        if self.samples == 0:
            return u
        now, self.held = self.held, list(u)
        return now

    def push(self, u, out: np.ndarray) -> None:
        """Write the value to apply now into ``out`` given the newly computed ``u`` (sequence)."""
        out[:] = self.apply(list(u))
