"""Variable-saturation soft variable-structure (VSSVS) controller, paper 002 eqs (9)-(15), (26).

Per axis, with the paper's state convention (eq 32) s = [-e, -e'] where e = q - setpoint (m) and
e' its filtered derivative (m/s), and u = i (A):

    v(s)   = s' R s                                      Lyapunov function of eq (17)
    u_s(s) = max(0, u0 - sqrt(v(s) k1' R^-1 k1))         variable saturation limit, eq (26)
    p      = min(1, u_s / |k2' s|)  (p = 1 if k2's = 0)  selection parameter in [0, 1], eqs (14)-(15)
    u      = -k1' s - p k2' s                            eq (13), = u1 + u2 of eqs (9)-(12)

Regimes (section 4.1): large states (u_s = 0) give u = -k1's; medium states give
u = -k1's -/+ u_s (the saturated variable part); small states (|k2's| < u_s) give
u = -(k1 + k2)'s.

Bound |u| <= u0 (condition A1, eq 22). Inside G = {v <= v_G}, v_G = u0^2/(k1'R^-1k1), it holds by
construction: |k1's| <= sqrt(v k1'R^-1k1) (Cauchy-Schwarz in the R metric, eq 24) and
|p k2's| <= u_s, so |u| <= u0 (eq 25). Outside G the paper relies on the linear part alone, whose
magnitude can exceed u0; the constraint of eq (6) is then enforced by clipping u to [-u0, u0]
(the amplifier would clip anyway). The clip never acts inside G (tested).

Gravity on z (the paper is silent): the rotor weight m g is carried by a bias current added
outside the VSSVS law, i = i_ff + I + u, with the feed-forward i_ff = -m g / k_iz (F = k_z z -
k_iz i, so an upward force needs a negative current; -0.1635 A for 1 kg and 60 N/A) and a slow
integral I (ki, clamping anti-windup) that removes the static error left by an inexact k_iz. The
VSSVS part keeps its own bound u0; the total is clipped to +-i_max. The default u0_z is i_max minus
|i_ff| so that the law's budget fits inside the amplifier range at the operating point.

Gains and R are SI (k in [A/m, A s/m], R for s in [m, m/s]). R set to 0 (the default) is solved
at instantiation from eq (29) on the axis model (k_s, k_i, m parameters) with Q(0) = the paper's
Q(0) = I mapped to SI (``cosim.design.vssvs.paper_q0_si``); u_s and p depend only on the shape
of R, not its scale.
"""
from __future__ import annotations

import math
import struct

import numpy as np

from cosim.cache_file import keep_file
from cosim.controllers.pid import COMMON_PARAMS, check_common, retune_sensing, start_sensing
from cosim.controllers.sensing import OutputDelay
from cosim.design.linearize import AXES, PAPER_002_AXES, STANDARD_GRAVITY
from cosim.design.vssvs import (PAPER_U0, SMALL_SIGNAL_OMEGA, axis_gains, controller_r,
                                design_cache_dir)
from cosim.errors import ConfigurationError
from cosim.slaves.python_slave import Param, Port, PythonSlave

#: Integral pole of the z axis (rad/s). The feed-forward carries the weight, so the integral only
#: trims the error of an inexact k_iz and can be slow: ki = m omega^2 omega_i / k_iz places a pole
#: near omega_i on the p = 1 loop. 20 rad/s costs < 1 deg of phase margin in either regime
#: (the p = 0 loop of the paper's k1 pattern has only about 24 deg on z; 70 rad/s would take 3 deg).
Z_INTEGRAL_POLE = 20.0


def vssvs_law(s: np.ndarray, k1: np.ndarray, k2: np.ndarray, R: np.ndarray, u0: float,
              k1_rinv_k1: float | None = None) -> tuple[float, float, float]:
    """The VSSVS law for one state s (2,), without the outer clip: returns (u, p, u_s).

    Implements eqs (13)-(15) and (26) of paper 002; see the module docstring.
    """
    if k1_rinv_k1 is None:
        k1_rinv_k1 = float(k1 @ np.linalg.solve(R, k1))
    v = max(float(s @ R @ s), 0.0)
    u_s = max(u0 - math.sqrt(v * k1_rinv_k1), 0.0)
    k2s = float(k2 @ s)
    p = 1.0 if abs(k2s) <= u_s else u_s / abs(k2s)
    return -float(k1 @ s) - p * k2s, p, u_s


def _defaults() -> dict[str, dict[str, float]]:
    out = {}
    for a in AXES:
        model = PAPER_002_AXES[a]
        i_ff = -model.m * STANDARD_GRAVITY / model.k_i if a == "z" else 0.0
        u0 = PAPER_U0 - abs(i_ff)
        k1, k2 = axis_gains(model)  # the gains only: the design's R is solved per run
        out[a] = {"k1p": k1[0], "k1d": k1[1], "k2p": k2[0], "k2d": k2[1], "u0": u0,
                  "i_ff": i_ff, "ki": (model.m * SMALL_SIGNAL_OMEGA ** 2 * Z_INTEGRAL_POLE / model.k_i
                        if a == "z" else 0.0),
                  "k_s": model.k_s, "k_i": model.k_i}
    return out


DEFAULTS = _defaults()


def _axis_params() -> tuple[Param, ...]:
    out = []
    for a in AXES:
        d = DEFAULTS[a]
        out += [Param(f"k1p_{a}", d["k1p"], "A/m", f"k1 position gain (eq 10), axis {a}"),
                Param(f"k1d_{a}", d["k1d"], "A.s/m", f"k1 velocity gain (eq 10), axis {a}"),
                Param(f"k2p_{a}", d["k2p"], "A/m", f"k2 position gain (eq 11), axis {a}"),
                Param(f"k2d_{a}", d["k2d"], "A.s/m", f"k2 velocity gain (eq 11), axis {a}"),
                Param(f"u0_{a}", d["u0"], "A", f"bound |u| <= u0 of the law (eq 6), axis {a}"),
                Param(f"r11_{a}", 0.0, "1/m2", f"R11 of v = s'Rs; 0 = solve eq (29), axis {a}"),
                Param(f"r12_{a}", 0.0, "s/m2", f"R12, axis {a}"),
                Param(f"r22_{a}", 0.0, "s2/m2", f"R22, axis {a}"),
                Param(f"k_s_{a}", d["k_s"], "N/m", f"model displacement stiffness for R, axis {a}"),
                Param(f"k_i_{a}", d["k_i"], "N/A", f"model current stiffness for R, axis {a}"),
                Param(f"i_ff_{a}", d["i_ff"], "A", f"bias current feed-forward, axis {a}"),
                Param(f"ki_{a}", d["ki"], "A/(m.s)", f"integral gain of the bias, axis {a}"),
                Param(f"setpoint_{a}", 0.0, "m", f"position setpoint, axis {a}")]
    return tuple(out)


class VSSVS(PythonSlave):
    """Per-axis VSSVS controller (x, y, z) with sensing, derivative filter and output clip.

    Inputs x, y, z (m). Outputs i_cmd_x/y/z (A) and the internal signals p_x/y/z (selection
    parameter, eq 14) and u_s_x/y/z (variable saturation limit, eq 26, A) of the latest sample,
    for recording. Defaults: ``DEFAULTS`` (from ``cosim.design.vssvs.axis_gains``).
    """

    inputs = tuple(Port(a, "m", 0.0, f"measured position {a}") for a in AXES)
    outputs = (tuple(Port(f"i_cmd_{a}", "A", 0.0, f"current command {a}") for a in AXES)
               + tuple(Port(f"p_{a}", "", 1.0, f"selection parameter p (eq 14), {a}") for a in AXES)
               + tuple(Port(f"u_s_{a}", "A", 0.0, f"saturation limit u_s (eq 26), {a}")
                       for a in AXES))
    parameters = _axis_params() + COMMON_PARAMS + (
        Param("m", 1.0, "kg", "rotor mass of the model used for R"),)

    def check_parameters(self) -> None:
        check_common(self)
        p = self.p
        for a in AXES:
            for key, rule, ok in ((f"u0_{a}", "> 0", getattr(p, f"u0_{a}") > 0),
                                  (f"k_i_{a}", "> 0", getattr(p, f"k_i_{a}") > 0),
                                  (f"ki_{a}", ">= 0", getattr(p, f"ki_{a}") >= 0)):
                if not ok:
                    raise ConfigurationError(f"slave {self.name!r}: parameter {key!r} = "
                                             f"{getattr(p, key)!r} must be {rule}")
        if p.m <= 0:
            raise ConfigurationError(f"slave {self.name!r}: parameter 'm' = {p.m!r} must be > 0")

    def initialize(self, start_time: float) -> None:
        p = self.p
        start_sensing(self, start_time)
        self._load()
        i0 = np.clip(self.i_ff, -p.i_max, p.i_max)
        self.delay = OutputDelay(3, int(p.delay), i0)
        self.integral = [0.0, 0.0, 0.0]
        self.i = [0.0, 0.0, 0.0]
        self.out[0:3] = i0
        self.out[3:6] = 1.0
        self.out[6:9] = self.u0
        self._signals = [0.0] * 6

    def parameters_changed(self) -> None:
        self.check_parameters()
        retune_sensing(self)
        self._load()

    def _load(self) -> None:
        p = self.p
        g = {k: np.array([getattr(p, f"{k}_{a}") for a in AXES])
             for k in ("k1p", "k1d", "k2p", "k2d", "u0", "r11", "r12", "r22", "k_s", "k_i",
                       "i_ff", "ki", "setpoint")}
        self.k1 = np.stack([g["k1p"], g["k1d"]], axis=1)
        self.k2 = np.stack([g["k2p"], g["k2d"]], axis=1)
        self.u0, self.i_ff, self.ki, self.setpoint = g["u0"], g["i_ff"], g["ki"], g["setpoint"]
        self.R = np.zeros((3, 2, 2))
        for n, a in enumerate(AXES):
            if g["r11"][n] == 0.0 and g["r12"][n] == 0.0 and g["r22"][n] == 0.0:
                # Solved once per exact input (in process and on disk): 0.2 ms an axis.
                r, hurwitz = controller_r(g["k_s"][n], g["k_i"][n], p.m, self.k1[n])
                if not hurwitz:
                    raise ConfigurationError(
                        f"slave {self.name!r}: k1_{a} = {list(self.k1[n])} does not stabilise "
                        f"the axis model (k_s_{a} = {g['k_s'][n]:g} N/m, k_i_{a} = "
                        f"{g['k_i'][n]:g} N/A); eq (29) has no positive definite R")
                self.R[n] = r
            else:
                self.R[n] = [[g["r11"][n], g["r12"][n]], [g["r12"][n], g["r22"][n]]]
                if np.any(np.linalg.eigvalsh(self.R[n]) <= 0):
                    raise ConfigurationError(f"slave {self.name!r}: R of axis {a} "
                                             f"(r11_{a}, r12_{a}, r22_{a}) must be positive "
                                             f"definite, got {self.R[n].tolist()}")
        self.k1_rinv_k1 = np.array([self.k1[n] @ np.linalg.solve(self.R[n], self.k1[n])
                                    for n in range(3)])
        self.axes = [(float(self.k1[n, 0]), float(self.k1[n, 1]), float(self.k2[n, 0]),
                      float(self.k2[n, 1]), float(self.R[n, 0, 0]), 2.0 * float(self.R[n, 0, 1]),
                      float(self.R[n, 1, 1]), float(self.k1_rinv_k1[n]), float(self.u0[n]),
                      float(self.i_ff[n]), float(self.ki[n]), float(self.setpoint[n]))
                     for n in range(3)]
        self.i_max = p.i_max
        self.ts = p.sample_period
        self._ideal_sensor = self.sensor.noise_std == 0.0 and self.sensor.lsb == 0.0
        # Built at the first step in Python (:meth:`step`): a run on the compiled loop steps
        # the C kernel instead and never calls it (0.15 ms of its set-up).
        self._law = _Unbuilt

    def compiled_kernel(self, h: float):
        """This step compiled (:func:`cosim.controllers.kernels.vssvs_kernel`) for the
        compiled time loop, stepped with ``h`` (s); None for a subclass with its own step, or
        where the kernel does not apply (a noisy or quantising sensor)."""
        if type(self).step is not VSSVS.step:
            return None
        from cosim.controllers.kernels import vssvs_kernel
        return vssvs_kernel(self, h)

    def step(self, t: float, h: float) -> None:
        # As DecentralizedPID.step: the filter and the delay are inlined, inside the law.
        law = self._law
        if law is _Unbuilt:
            law = self._law = _specialised_law(self.axes, self.i_max, self.ts, self.deriv,
                                               self.delay)
        if law is None:
            return self._loop_step(t, h)
        if not self.clock.due(t, h):
            return
        q = self.inp_items.tolist()
        if not self._ideal_sensor:
            q = self.sensor.measure(q)
        law(q, self.deriv, self.integral, self.delay, self.out_items)

    def _loop_step(self, t: float, h: float) -> None:
        """The step with the law as a loop over the axes (where a constant is not finite)."""
        if not self.clock.due(t, h):
            return
        q = self.sensor.measure(self.inp.tolist())
        d = self.deriv.update(q)
        i_max, ts, integral, i_out = self.i_max, self.ts, self.integral, self.i
        signals = self._signals
        sqrt = math.sqrt
        # Written in e = q - setpoint and d rather than s = [-e, -d] of eq (32): the law is
        # odd in s (v even), so the signs cancel exactly and two negations per axis go.
        for n, (k1p, k1d, k2p, k2d, r11, r12x2, r22, k1rk1, u0, i_ff, ki, sp) in \
                enumerate(self.axes):
            e = q[n] - sp
            dn = d[n]
            v = r11 * e * e + r12x2 * e * dn + r22 * dn * dn
            u_s = u0 - sqrt(v * k1rk1) if v > 0.0 else u0
            if u_s < 0.0:
                u_s = 0.0
            k2e = k2p * e + k2d * dn                 # = -k2's
            mag = k2e if k2e >= 0.0 else -k2e
            p = 1.0 if mag <= u_s else u_s / mag
            u = (k1p * e + k1d * dn) + p * k2e       # = -k1's - p k2's, eq (13)
            u = u0 if u > u0 else (-u0 if u < -u0 else u)     # acts only outside G
            total = i_ff + integral[n] + u
            i = i_max if total > i_max else (-i_max if total < -i_max else total)
            if ki != 0.0:
                drive = ki * e
                if i == total or drive * total <= 0.0:
                    integral[n] += ts * drive
            i_out[n] = i
            signals[n] = p
            signals[3 + n] = u_s
        # One write of all nine outputs: numpy item writes cost more than the arithmetic.
        self.out[:] = self.delay.apply(i_out) + signals


#: One axis of :meth:`VSSVS.step`'s law with the axis' constants as literals (see
#: :func:`_specialised_law`): the same floating-point operations in the same order, less two
#: that give their operand back bit for bit: ``q - 0.0`` for a setpoint of +0.0 (``{error}``)
#: and ``1.0 * k2e`` where p = 1.
_AXIS_CODE = """
    e = {error}
    dn = d{n}
    v = {r11!r} * e * e + {r12x2!r} * e * dn + {r22!r} * dn * dn
    us{n} = {u0!r} - sqrt(v * {k1rk1!r}) if v > 0.0 else {u0!r}
    if us{n} < 0.0:
        us{n} = 0.0
    k2e = {k2p!r} * e + {k2d!r} * dn
    mag = k2e if k2e >= 0.0 else -k2e
    if mag <= us{n}:
        sel{n} = 1.0
        u = ({k1p!r} * e + {k1d!r} * dn) + k2e
    else:
        sel{n} = us{n} / mag
        u = ({k1p!r} * e + {k1d!r} * dn) + sel{n} * k2e
    u = {u0!r} if u > {u0!r} else ({neg_u0!r} if u < {neg_u0!r} else u)
    total = {i_ff!r} + integral[{n}] + u
    i{n} = {i_max!r} if total > {i_max!r} else ({neg_i_max!r} if total < {neg_i_max!r} else total)
"""
_DERIVATIVE_CODE = """
    q0, q1, q2 = q
    if deriv.started:
        d0, d1, d2 = deriv.value
        r0, r1, r2 = deriv.prev
        d0, d1, d2 = ({a!r} * d0 + {b!r} * (q0 - r0), {a!r} * d1 + {b!r} * (q1 - r1),
                      {a!r} * d2 + {b!r} * (q2 - r2))
        deriv.value = [d0, d1, d2]
    else:
        deriv.started = True
        d0, d1, d2 = deriv.value
    deriv.prev = q
"""
#: The nine outputs in one write (one ``pack_into`` costs half of nine item writes): the
#: currents now, or (the computation delay) the held ones, keeping these
#: (:meth:`~cosim.controllers.sensing.OutputDelay.apply` inlined).
_WRITE = """
    pack(out, 0, i0, i1, i2, sel0, sel1, sel2, us0, us1, us2)
"""
_DELAYED_WRITE = """
    h0, h1, h2 = delay.held
    delay.held = [i0, i1, i2]
    pack(out, 0, h0, h1, h2, sel0, sel1, sel2, us0, us1, us2)
"""
_PACK_OUTPUTS = struct.Struct("9d").pack_into  # ``pack`` above: nine native doubles
_INTEGRAL_CODE = """
    drive = {ki!r} * e
    if i{n} == total or drive * total <= 0.0:
        integral[{n}] += {ts!r} * drive
"""


def _specialised_law(axes, i_max: float, ts: float, deriv, delay):
    """The derivative filter, the three-axis law and the output delay of :meth:`VSSVS.step`
    compiled with this controller's constants as literals: ``law(q, deriv, integral, delay,
    out)`` takes the sample ``q`` (m, a list of three floats the filter then keeps as its
    previous sample), updates the filter ``deriv`` (a
    :class:`~cosim.controllers.sensing.FilteredDerivative`, its ``update`` inlined) and
    ``integral``, and writes the nine outputs (i_cmd, p, u_s of x, y, z) into ``out`` (a
    memoryview of them), the currents through ``delay`` (an
    :class:`~cosim.controllers.sensing.OutputDelay`, its ``apply`` inlined: the law is built
    for its number of samples, fixed for the run). None if a constant is not finite (the
    loop, :meth:`VSSVS._loop_step`, then runs).

    Why: in the loop, unpacking twelve constants per axis and indexing cost as much as the
    arithmetic. Each axis here is the loop's body with the constants written out (``repr`` of
    a float reads back as the same float), so the results are the loop's bit for bit (tested
    against the loop and against the paper's law, ``tests/test_vssvs_fast.py`` and
    ``tests/test_controller_step.py``). Rebuilt whenever the parameters change
    (:meth:`VSSVS._load`).
    """
    values = [v for a in axes for v in a] + [i_max, ts, deriv.a, deriv.b]
    if not all(math.isfinite(v) for v in values):
        return None
    body = []
    for n, (k1p, k1d, k2p, k2d, r11, r12x2, r22, k1rk1, u0, i_ff, ki, sp) in enumerate(axes):
        # q - (-0.0) is q + 0.0, which turns q = -0.0 into +0.0: only +0.0 is left out.
        plain = sp == 0.0 and math.copysign(1.0, sp) > 0.0
        body.append(_AXIS_CODE.format(
            n=n, error=f"q{n}" if plain else f"q{n} - {sp!r}", r11=r11, r12x2=r12x2, r22=r22,
            u0=u0, neg_u0=-u0, k1rk1=k1rk1, k2p=k2p, k2d=k2d, k1p=k1p, k1d=k1d, i_ff=i_ff,
            i_max=i_max, neg_i_max=-i_max))
        if ki != 0.0:
            body.append(_INTEGRAL_CODE.format(n=n, ki=ki, ts=ts))
    source = "def law(q, deriv, integral, delay, out):" \
        + _DERIVATIVE_CODE.format(a=deriv.a, b=deriv.b) + "".join(body) \
        + (_DELAYED_WRITE if delay.samples else _WRITE)
    namespace = {"sqrt": math.sqrt, "pack": _PACK_OUTPUTS}
    exec(_compiled(source), namespace)  # noqa: S102 - our own template
    return namespace["law"]


class _Unbuilt:
    """``VSSVS._law`` before its first step in Python: the specialised law is not built yet
    (the class itself, which a snapshot's deep copy keeps as it is)."""


_LAWS: dict[str, object] = {}


def _compiled(source: str):
    """``compile(source)`` of a specialised law, once per source text: kept in this process
    and, as ``.pyc`` files keep a module's, marshalled on disk under
    :func:`cosim.design.vssvs.design_cache_dir` (compiling costs 0.6 ms of a run's set-up,
    loading 0.05 ms). The file is named after the source's sha256 and the interpreter's
    bytecode magic number, so another law or another Python never reads it."""
    code = _LAWS.get(source)
    if code is not None:
        return code
    import hashlib
    import importlib.util
    import marshal

    key = hashlib.sha256(importlib.util.MAGIC_NUMBER + source.encode()).hexdigest()
    path = design_cache_dir() / f"vssvs-law-{key}.marshal"
    try:
        code = marshal.loads(path.read_bytes())
        if code.co_filename != "<VSSVS law>":
            raise ValueError("not a law")
    except (OSError, ValueError, EOFError, TypeError, AttributeError):
        code = compile(source, "<VSSVS law>", "exec")
        keep_file(path, marshal.dumps(code))
    _LAWS[source] = code
    return code
