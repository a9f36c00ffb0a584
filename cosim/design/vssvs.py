"""Design procedure of the variable-saturation soft variable-structure (VSSVS) controller.

Paper 002 (Yuan, Sun et al.), section 4, steps 1-4, eqs (27)-(31), for a plant x' = A x + B u,
|u| <= u0 (eq 6) and the law u = -k1'x - p k2'x (eq 13):

1. ``A_hat(0) = A - B k1'`` must be Hurwitz.
2. Solve eq (29), ``A_hat(0)' R + R A_hat(0) = -Q(0)``, for R > 0 (Q(0) > 0 "arbitrary").
   Eq (29) is printed as ``A'(0) R + R (A'(0))' = -Q(0)``, i.e. the Lyapunov equation of
   v = x'Rx along x' = A_hat x; eq (31) is printed without transposes, ``A(1) R + R A(1)``; the
   derivative of v is x'(A' R + R A) x, so the transposed form is used for both (the derivation
   wins over the print).
3. With p_min = 0, eq (27) reduces to eq (30), u0 >= sqrt(v k1' R^-1 k1); the largest region
   G = {x'Rx <= v_G} on which it holds has v_G = u0^2 / (k1' R^-1 k1).
4. ``A_hat(1) = A - B (k1' + k2')`` must be Hurwitz and Q(1) = -(A_hat(1)' R + R A_hat(1)) > 0
   (with Q(0) > 0 this makes Q(p) > 0 for all p in [0, 1], since A_hat is affine in p).

Units. The paper's model of eq (33)-(34) uses A21 = k_x/m = 250 with k_x in N/mm and B = k_ix/m =
42. With position in mm that model is consistent only if time is measured in T0 = sqrt(1e-3) s
= 31.6 ms (``cosim.design.linearize.PAPER_TIME_UNIT``). With Q(0) = I in those units, eq (29)
gives exactly the printed R of eq (34) (see ``paper_design``). Gains then map to SI as
k_SI = [k[0] / 1 mm, k[1] T0 / 1 mm]: k1 = [16, 0.5] -> [16000 A/m, 15.8 A s/m]. Read literally
as A/mm and A s/mm (time in s), k1 would be [16000 A/m, 500 A s/m]; ``paper_gain_check`` shows
what each reading does on the sampled plant.

With u0 = 4 A (rated current; the paper does not print u0) the region G of the paper's design
reaches |x| <= 0.2105 mm, just covering the 0.2 mm radial auxiliary clearance of the liftoff
experiment.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy

from cosim.cache_file import keep_file
from cosim.design.linearize import (AXES, PAPER_002_AXES, PAPER_LENGTH_UNIT, PAPER_TIME_UNIT,
                                    AxisModel, linearize_fmu, loop_margins, parse_value)
from cosim.design.pid import pid_realisation
from cosim.errors import ConfigurationError
from cosim.names import unknown

#: Eq (34) of paper 002, in the paper's normalised units (mm, A, time unit T0).
PAPER_K1 = np.array([16.0, 0.5])
PAPER_K2 = np.array([5.0, 15.0])
PAPER_R = np.array([[10.0963, 0.0012], [0.0012, 0.0239]])

#: u0 of eq (6) used for the paper's design: the rated current of Table 1 (4 A). The paper does not
#: print u0; R does not depend on it, v_G does.
PAPER_U0 = 4.0

#: Diagonal D with x_paper = D x_SI for the state (-q, -q'): mm, and mm per time unit T0.
PAPER_STATE_SCALE = np.diag([1.0 / PAPER_LENGTH_UNIT, PAPER_TIME_UNIT / PAPER_LENGTH_UNIT])


@dataclass
class VssvsDesign:
    """Outcome of the design steps 1-4. Matrices in the units of ``units``."""

    A: np.ndarray
    B: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    Q0: np.ndarray
    u0: float
    R: np.ndarray
    Q1: np.ndarray
    eig0: np.ndarray
    eig1: np.ndarray
    checks: dict[str, bool]
    k1_Rinv_k1: float
    v_G: float
    units: str

    @property
    def ok(self) -> bool:
        """All checks of steps 1-4 pass."""
        return all(self.checks.values())

    def region_extent(self) -> np.ndarray:
        """Largest |x_j| over G = {x'Rx <= v_G}: sqrt(v_G (R^-1)_jj), per state."""
        return np.sqrt(self.v_G * np.diag(np.linalg.inv(self.R)))

    def format(self) -> str:
        def mat(m):
            return "[" + ", ".join("[" + ", ".join(f"{v:.6g}" for v in row) + "]"
                                   for row in np.atleast_2d(m)) + "]"
        ext = self.region_extent()
        lines = [f"VSSVS design, paper 002 steps 1-4 (eqs 27-31); units: {self.units}",
                 f"  A  = {mat(self.A)}", f"  B  = {mat(self.B.T)}'",
                 f"  k1 = {mat(self.k1)}'   k2 = {mat(self.k2)}'   u0 = {self.u0:g} A",
                 f"  Q(0) = {mat(self.Q0)}",
                 f"  step 1: eig(A - B k1') = {', '.join(f'{e:.6g}' for e in self.eig0)}",
                 f"  step 2: R = {mat(self.R)}   (eq 29; paper eq 34: {mat(PAPER_R)})",
                 f"  step 3: k1' R^-1 k1 = {self.k1_Rinv_k1:.6g}, v_G = u0^2/(k1' R^-1 k1) = "
                 f"{self.v_G:.6g}; G reaches |x1| <= {ext[0]:.4g}, |x2| <= {ext[1]:.4g}",
                 f"  step 4: eig(A - B(k1 + k2)') = {', '.join(f'{e:.6g}' for e in self.eig1)}",
                 f"          Q(1) = {mat(self.Q1)}, eigenvalues "
                 f"{', '.join(f'{e:.6g}' for e in np.linalg.eigvalsh(self.Q1))}"]
        lines += [f"  [{'ok' if v else 'FAILED'}] {k}" for k, v in self.checks.items()]
        return "\n".join(lines)


def design_vssvs(A, B, k1, k2, Q0=None, u0: float = PAPER_U0, units: str = "") -> VssvsDesign:
    """Run steps 1-4 of the VSSVS design (paper 002, eqs 27-31).

    Parameters
    ----------
    A : array (n, n)
        System matrix of eq (6) in the state convention of eq (32).
    B : array (n, 1)
        Input matrix (u = coil current, A).
    k1, k2 : array (n,)
        Linear gain and variable-structure gain of eq (13).
    Q0 : array (n, n), optional
        Q(0) of eq (29), positive definite; identity if omitted.
    u0 : float
        Control bound of eq (6) (A).
    units : str
        Description of the units of A, B, k, for the printout.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    k1 = np.asarray(k1, dtype=float).ravel()
    k2 = np.asarray(k2, dtype=float).ravel()
    n = A.shape[0]
    Q0 = np.eye(n) if Q0 is None else np.asarray(Q0, dtype=float)
    a0 = A - B @ k1[None, :]
    a1 = A - B @ (k1 + k2)[None, :]
    eig0 = np.linalg.eigvals(a0)
    eig1 = np.linalg.eigvals(a1)
    # Here, not at the top: a VSSVS row whose R is cached on disk needs no scipy.linalg
    # (about 0.15 s to import with the scipy._lib machinery it pulls in).
    import scipy.linalg

    # scipy solves a X + X a^H = q; with a = A_hat' this is eq (29).
    R = scipy.linalg.solve_continuous_lyapunov(a0.T, -Q0)
    R = 0.5 * (R + R.T)
    Q1 = -(a1.T @ R + R @ a1)
    r_pd = bool(np.all(np.linalg.eigvalsh(R) > 0))
    k1rk1 = float(k1 @ np.linalg.solve(R, k1)) if r_pd else math.nan
    checks = {
        "step 1: A - B k1' is Hurwitz": bool(np.all(eig0.real < 0)),
        "step 2: Q(0) > 0 and R > 0": bool(np.all(np.linalg.eigvalsh(Q0) > 0)) and r_pd,
        "step 4: A - B(k1 + k2)' is Hurwitz": bool(np.all(eig1.real < 0)),
        "step 4: Q(1) = -(A(1)'R + R A(1)) > 0": bool(np.all(np.linalg.eigvalsh(Q1) > 0)),
    }
    v_g = u0 ** 2 / k1rk1 if r_pd else math.nan
    return VssvsDesign(A, B, k1, k2, Q0, float(u0), R, Q1, eig0, eig1, checks, k1rk1, v_g, units)


_R_SOLVED: dict[tuple[str, ...], tuple[np.ndarray, bool]] = {}


def design_cache_dir() -> Path:
    """Where solved designs are kept between processes: ``$COSIM_DESIGN_CACHE_DIR`` or
    ``~/.cache/cosim/design``."""
    env = os.environ.get("COSIM_DESIGN_CACHE_DIR")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "cosim" / "design"


def _code_tag() -> str:
    """What else R depends on: this module's and the axis model's source, numpy's and
    scipy's versions (LAPACK), Python's. Read once, when this module is imported
    (:data:`_CODE_TAG`): the source of the code the process runs (a file edited later is not
    what runs), and a constant of the process, so a batch's rows forked from its fork server,
    which imported the controllers, do not read and hash the two files again in every row
    (about 0.15 ms of each row's set-up)."""
    from cosim.design import linearize
    h = hashlib.sha256()
    for module in (sys.modules[__name__], linearize):
        h.update(Path(module.__file__).read_bytes())
    h.update(f"{np.__version__} {scipy.__version__} {sys.version}".encode())
    return h.hexdigest()


def controller_r(k_s: float, k_i: float, m: float, k1) -> tuple[np.ndarray, bool]:
    """R of eq (29) for one axis of :class:`cosim.controllers.vssvs.VSSVS`: the axis model
    (``k_s`` N/m, ``k_i`` N/A, ``m`` kg; A, B of eq 33 in SI), the gain ``k1`` [A/m, A s/m]
    and Q(0) = :func:`paper_q0_si`, as :func:`design_vssvs` solves it; with whether step 1
    holds (A - B k1' Hurwitz; if not, R is not positive definite). Nothing else enters R.

    Solved once per exact input: kept in this process and on disk under
    :func:`design_cache_dir` (about 0.2 ms a solve and scipy's checks, 0.65 ms for the
    three axes of a run, against a small file read), keyed by the inputs' exact bits
    (``float.hex``) and :data:`_CODE_TAG`. A file whose recorded inputs differ from the
    asked ones is not used; R is stored in ``float.hex``, so a cached R is the solved R bit
    for bit (tested).
    """
    inputs = [float(v).hex() for v in (k_s, k_i, m, *np.asarray(k1, dtype=float).ravel())]
    # In this process an answer is found by the inputs' bits themselves; the digest names
    # the file (Q(0) and the code are the same for every call of a process).
    memo = tuple(inputs)
    hit = _R_SOLVED.get(memo)
    if hit is not None:
        return hit[0].copy(), hit[1]
    inputs += [v.hex() for v in paper_q0_si().ravel().tolist()] + [_CODE_TAG]
    key = hashlib.sha256(json.dumps(inputs).encode()).hexdigest()
    path = design_cache_dir() / f"vssvs-r-{key}.json"
    try:
        data = json.loads(path.read_text())
        if data["inputs"] != inputs:
            raise ValueError("another input")
        r = np.array([float.fromhex(v) for v in data["R"]]).reshape(2, 2)
        solved = (r, bool(data["hurwitz"]))
    except (OSError, ValueError, KeyError, TypeError):
        a, b = AxisModel(k_s, k_i, m).paper_state_space("SI")
        d = design_vssvs(a, b, k1, np.zeros(2), paper_q0_si())
        solved = (d.R, d.checks["step 1: A - B k1' is Hurwitz"])
        keep_file(path, json.dumps({"inputs": inputs, "hurwitz": solved[1],
                                         "R": [v.hex() for v in d.R.ravel().tolist()]}))
    _R_SOLVED[memo] = solved
    return solved[0].copy(), solved[1]


def paper_design(u0: float = PAPER_U0, Q0=None, k1=None, k2=None) -> VssvsDesign:
    """The design of paper 002 section 4.3 on its normalised model, eqs (33)-(34).

    A = [[0, 1], [k_x/m, 0]], B = [[0], [k_ix/m]] with k_x = 250 (N/mm), k_ix = 42 N/A, m = 1 kg,
    k1 = [16, 0.5], k2 = [5, 15] (``k1``, ``k2`` replace them, in the same units). Q(0) = I
    reproduces the printed R = [[10.0963, 0.0012], [0.0012, 0.0239]] to all printed digits: with
    A_hat = [[0, 1], [-w, -d]], w = 422, d = 21, eq (29) gives R12 = 1/(2w) = 0.0011848,
    R22 = (1 + 2 R12)/(2d) = 0.023866, R11 = w R22 + d R12 = 10.0963. u0 does not enter R;
    4 A (rated current) is the default.
    """
    a, b = PAPER_002_AXES["x"].paper_state_space("paper")
    return design_vssvs(a, b, PAPER_K1 if k1 is None else k1, PAPER_K2 if k2 is None else k2,
                        Q0, u0, units="paper 002 normalised: x in mm, time unit T0 = 31.6 ms, "
                                      "u in A")


def paper_gains_to_si(k, reading: str = "consistent") -> np.ndarray:
    """SI gains [A/m, A s/m] of a gain vector of the paper's normalised model (state -q, -q').

    ``reading="consistent"``: position in mm and time in T0 (the reading under which eq 33 is
    dimensionally right and eq 34's R follows), k_SI = [k0 / 1 mm, k1 T0 / 1 mm].
    ``reading="literal"``: k in A/mm and A s/mm with time in s, k_SI = [k0, k1] / 1 mm.
    """
    k = np.asarray(k, dtype=float)
    if reading == "consistent":
        return PAPER_STATE_SCALE.diagonal() * k
    if reading == "literal":
        return k / PAPER_LENGTH_UNIT
    raise ValueError(f"reading must be 'consistent' or 'literal', got {reading!r}")


def paper_q0_si() -> np.ndarray:
    """Q(0) in SI equivalent to the paper's Q(0) = I (so that R_SI = D R_paper D, same v_G)."""
    return PAPER_STATE_SCALE @ PAPER_STATE_SCALE / PAPER_TIME_UNIT


def gains_by_pole_placement(model: AxisModel, omega: float, zeta: float) -> np.ndarray:
    """k (state -q, -q'; u = -k's = k0 q + k1 q') placing the rigid-body closed loop
    m q'' = k_s q - k_i u at s^2 + 2 zeta omega s + omega^2 (omega in rad/s)."""
    return np.array([(model.m * omega ** 2 + model.k_s) / model.k_i,
                     2.0 * zeta * omega * model.m / model.k_i])


#: Closed-loop poles of the paper's k1 on the x axis under the consistent reading (SI):
#: s^2 + 664 s + 422000, omega = 649.6 rad/s, zeta = 0.511. Reused for every axis.
PAPER_K1_OMEGA = math.sqrt(PAPER_002_AXES["x"].k_i * paper_gains_to_si(PAPER_K1)[0]
                           - PAPER_002_AXES["x"].k_s)
PAPER_K1_ZETA = PAPER_002_AXES["x"].k_i * paper_gains_to_si(PAPER_K1)[1] / (2 * PAPER_K1_OMEGA)

#: Small-signal loop (p = 1) of the default design, s^2 + 2 zeta omega s + omega^2. Step 4 with the
#: R of the paper's Q(0) binds hard: writing A(1) = [[0, 1], [-w1, -d1]] and R = [[a, b], [b, c]],
#: Q(1) > 0 needs 4 w1 b (d1 c - b) > ((w1 - w0) c + (d1 - d0) b)^2, so every bit of added
#: stiffness (w1 - w0, i.e. k2[0]) must be paid for by a quadratically larger damping d1 (k2[1]).
#: That is why the paper's k2[1] (15) is 30 times its k1[1]; mapped to SI (490 A s/m total) it is
#: far beyond a 10 kHz loop with a 2 kHz amplifier. Scanning omega in 650..1000 rad/s and zeta in
#: 0.7..3 on the sampled x axis (10 kHz, 2 kHz amplifier, 50 us derivative filter), omega = 700
#: rad/s (+16 % stiffness over k1) is the stiffest loop that passes step 4 and keeps a phase
#: margin above 45 deg; zeta = 1.5 (step 4 first passes at 1.2) keeps a distance from the edge:
#: PM 54 deg, gain margins -9.4 / +13.4 dB (asserted in tests/test_vssvs_design.py).
SMALL_SIGNAL_OMEGA = 700.0
SMALL_SIGNAL_ZETA = 1.5


def axis_gains(model: AxisModel, k1=None, k2=None) -> tuple[np.ndarray, np.ndarray]:
    """The gains k1, k2 (eqs 10-11, SI: [A/m, A s/m]) of :func:`axis_design` for one axis,
    without solving the design (what the controller's defaults need).

    Defaults: k1 places the poles of the paper's k1 (consistent reading), omega = 649.6 rad/s,
    zeta = 0.511; k1 + k2 places ``SMALL_SIGNAL_OMEGA``, ``SMALL_SIGNAL_ZETA`` (stable on the
    sampled loop at 10 kHz with a 2 kHz amplifier, unlike the paper's k1 + k2; see
    ``paper_gain_check``).
    """
    if k1 is None:
        k1 = gains_by_pole_placement(model, PAPER_K1_OMEGA, PAPER_K1_ZETA)
    if k2 is None:
        k2 = gains_by_pole_placement(model, SMALL_SIGNAL_OMEGA, SMALL_SIGNAL_ZETA) - np.asarray(k1)
    return (np.asarray(k1, dtype=float).ravel(), np.asarray(k2, dtype=float).ravel())


def axis_design(model: AxisModel, k1=None, k2=None, u0: float = PAPER_U0, Q0=None) -> VssvsDesign:
    """Design steps 1-4 in SI for one axis (A, B of eq 33 in SI, states -q [m], -q' [m/s]).

    Defaults: the gains of :func:`axis_gains`; Q(0) is the paper's Q(0) = I mapped to SI
    (``paper_q0_si``).
    """
    k1, k2 = axis_gains(model, k1, k2)
    a, b = model.paper_state_space("SI")
    return design_vssvs(a, b, k1, k2, paper_q0_si() if Q0 is None else Q0, u0,
                        units="SI: x1 = -q in m, x2 = -q' in m/s, u in A, k in [A/m, A s/m]")


def paper_gain_check(period: float = 1e-4, tau_d: float = 5e-5) -> str:
    """What the paper's gains do on the sampled x axis (10 kHz, 2 kHz amplifier), per reading of
    their units, for the regimes p = 0 (k1) and p = 1 (k1 + k2).

    Found: only k1 under the consistent reading is stable (PM 30 deg). The others have a velocity
    gain near or above 2 m / (k_i Ts) = 476 A s/m, the limit at which a sampled velocity loop of
    gain kd k_i Ts / m (about 2.06 for the consistent k1 + k2, 2.1 for the literal k1) goes
    unstable; they stay unstable with an ideal amplifier and no derivative filter, and are stable
    in continuous time. The sampling, not the amplifier, is what rules them out.
    """
    model = PAPER_002_AXES["x"]
    lines = [f"paper 002 gains on the x axis, sampled at {1 / period:g} Hz, amplifier "
             f"{model.amp_bandwidth:g} Hz, derivative filter {tau_d:g} s:"]
    for reading in ("consistent", "literal"):
        for label, k in (("k1 (p = 0)", PAPER_K1), ("k1 + k2 (p = 1)", PAPER_K1 + PAPER_K2)):
            ks = paper_gains_to_si(k, reading)
            m = loop_margins(model, pid_realisation(ks[0], 0.0, ks[1], tau_d, period), period)
            verdict = "stable" if m.radius < 1 else "UNSTABLE"
            lines.append(f"  {reading:10s} {label:16s} kp = {ks[0]:8.0f} A/m, kd = {ks[1]:8.2f} "
                         f"A s/m: {verdict}; {m}")
    return "\n".join(lines)


def design_from_args(paper: bool, plant: str | None, axis: str = "x",
                     overrides: dict | None = None, linearize=None) -> str:
    """``cosim design vssvs --paper | --plant NAME [--axis x] [--set k=v]``.

    Overrides: ``u0`` (A), ``k1=a,b`` and ``k2=a,b`` (paper units with --paper, SI otherwise),
    ``Q0=q11,q22`` (diagonal); with --plant any other key is passed to the linearisation
    (operating point x0 y0 z0, FMU parameters). ``linearize(plant, settings)`` gives the
    plant's linearisation (default :func:`cosim.design.linearize.linearize_fmu`; a mapped
    third-party plant's identification, see :mod:`cosim.design_commands`).
    """
    if axis not in AXES:
        raise ConfigurationError(unknown("axis", axis, "the bearing", AXES))
    if paper == bool(plant):
        raise ConfigurationError("cosim design vssvs: give exactly one of --paper or --plant NAME")
    opts = dict(overrides or {})

    def vector(key):
        if key not in opts:
            return None
        parts = [p for p in str(opts.pop(key)).replace(";", ",").split(",") if p.strip()]
        if len(parts) != 2:
            raise ConfigurationError(f"--set {key}=...: expected two comma-separated numbers")
        return np.array([parse_value(key, p) for p in parts])

    k1, k2, q0 = vector("k1"), vector("k2"), vector("Q0")
    u0 = parse_value("u0", opts.pop("u0")) if "u0" in opts else PAPER_U0
    q0 = None if q0 is None else np.diag(q0)
    if paper:
        if opts:
            raise ConfigurationError(unknown("setting", next(iter(opts)), "cosim design vssvs "
                                             "--paper", ["u0", "k1", "k2", "Q0"]))
        if axis != "x":
            raise ConfigurationError("the paper designs the x axis only (section 4.3); "
                                     "use --plant for y or z")
        d = paper_design(u0, q0, k1, k2)
        si = (paper_gains_to_si(d.k1), paper_gains_to_si(d.k2))
        return "\n".join([d.format(),
                          f"SI (consistent reading): k1 = [{si[0][0]:.6g} A/m, {si[0][1]:.6g} A s/m],"
                          f" k2 = [{si[1][0]:.6g} A/m, {si[1][1]:.6g} A s/m]",
                          paper_gain_check()])
    lin = (linearize or linearize_fmu)(plant, opts)
    model = lin.axis_model(axis)
    d = axis_design(model, k1, k2, u0, q0)
    return "\n".join([f"plant {lin.source}, axis {axis}: k_s = {model.k_s / 1e3:.4f} N/mm, "
                      f"k_i = {model.k_i:.4f} N/A, m = {model.m:g} kg", d.format()])


_CODE_TAG = _code_tag()
