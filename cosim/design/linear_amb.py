"""The AMB rotor linearised at the centre, as a Python plant slave (paper 002, eq 2).

Per axis ``m a = k q - k_i i`` (eq 2, sign convention of the paper: a negative current pushes in
+q), with gravity ``-m g`` on z, the coil current equal to its command (ideal amplifier) and no
auxiliary bearing. Each step is integrated exactly for a current held over the step (zero-order
hold, matrix exponential), so the result is independent of the step size. It is the reference a
third-party linear plant FMU is checked against, and a quick what-if plant for controller design.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from cosim.errors import ConfigurationError
from cosim.slaves.python_slave import Param, Port, PythonSlave

AXES = "xyz"


def zoh_transition(k: float, m: float, force: float, h: float) -> np.ndarray:
    """3x3 matrix ``Phi`` with ``[q, v, 1](t + h) = Phi [q, v, 1](t)`` for ``m a = k q + force``
    with ``force`` constant over the step (the current's ``-k_i i`` plus gravity).

    Parameters
    ----------
    k : float  Displacement stiffness (N/m).
    m : float  Rotor mass (kg).
    force : float  Constant force over the step (N).
    h : float  Step (s).
    """
    a = np.array([[0.0, 1.0, 0.0], [k / m, 0.0, force / m], [0.0, 0.0, 0.0]])
    return expm(a * h)


class LinearAmbPlant(PythonSlave):
    """Rotor on the linearised bearing: inputs current commands (A), outputs positions (m),
    velocities (m/s) and the positions an ideal sensor measures (``x_meas``: no runout).
    Defaults are paper 002 section 4.3: k_x = k_y = 250 N/mm, k_ix = k_iy = 42 N/A,
    k_z = 420 N/mm, k_iz = 60 N/A, m = 1 kg (Table 1)."""

    inputs = tuple(Port(f"i_cmd_{a}", "A", 0.0, f"coil current on {a}") for a in AXES)
    outputs = (tuple(Port(a, "m", 0.0, f"rotor position {a}") for a in AXES)
               + tuple(Port(f"v_{a}", "m/s", 0.0, f"rotor velocity {a}") for a in AXES)
               + tuple(Port(f"{a}_meas", "m", 0.0, f"measured position {a} (ideal sensor)")
                       for a in AXES))
    parameters = (
        Param("m", 1.0, "kg", "rotor mass"),
        Param("k_x", 250e3, "N/m", "displacement stiffness x"),
        Param("k_y", 250e3, "N/m", "displacement stiffness y"),
        Param("k_z", 420e3, "N/m", "displacement stiffness z"),
        Param("k_ix", 42.0, "N/A", "current stiffness x"),
        Param("k_iy", 42.0, "N/A", "current stiffness y"),
        Param("k_iz", 60.0, "N/A", "current stiffness z"),
        Param("g", 9.81, "m/s2", "gravity, acting on -z"),
        Param("x0", 0.0, "m", "initial x"),
        Param("y0", 0.0, "m", "initial y"),
        Param("z0", 0.0, "m", "initial z"),
    )

    def check_parameters(self):
        if not self.p.m > 0:
            raise ConfigurationError(f"slave {self.name!r}: parameter 'm' ({self.p.m} kg) must "
                                     "be positive")

    def initialize(self, start_time):
        p = self.p
        self.state = np.array([[p.x0, 0.0], [p.y0, 0.0], [p.z0, 0.0]])
        self._publish()

    def _publish(self):
        self.out[0:3] = self.state[:, 0]
        self.out[3:6] = self.state[:, 1]
        self.out[6:9] = self.state[:, 0]

    def step(self, t, h):
        p = self.p
        k = (p.k_x, p.k_y, p.k_z)
        k_i = (p.k_ix, p.k_iy, p.k_iz)
        weight = (0.0, 0.0, -p.m * p.g)
        for axis in range(3):
            force = -k_i[axis] * self.inp[axis] + weight[axis]
            phi = zoh_transition(k[axis], p.m, force, h)
            q, v = self.state[axis]
            self.state[axis] = (phi @ np.array([q, v, 1.0]))[:2]
        self._publish()
