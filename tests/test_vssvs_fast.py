"""The VSSVS controller's specialised law (:func:`cosim.controllers.vssvs._specialised_law`,
the constants compiled in as literals for speed) against

1. the loop it replaces in ``VSSVS.step``: bit for bit, for several parameter sets (integral
   on every axis, setpoints, delay, ADC and noise, a tight clip), and
2. a straightforward implementation of paper 002's law written here from the equations, in
   the paper's state s = [-e, -e'] with numpy products: eq (17) v = s'Rs, eq (26)
   u_s = max(0, u0 - sqrt(v k1'R^-1 k1)), eqs (14)-(15) p = min(1, u_s/|k2's|), eq (13)
   u = -k1's - p k2's, then the clip to u0 (eq 6), the feed-forward and integral on z and the
   amplifier clip (module docstring of cosim.controllers.vssvs).

The recorded input is ``tests/fixtures/controller_reference.npz`` (every regime: u_s = 0,
0 < p < 1, p = 1, currents at the clip).
"""
from pathlib import Path

import numpy as np
import pytest

from cosim.controllers import vssvs
from cosim.controllers.vssvs import VSSVS

REFERENCE = Path(__file__).parent / "fixtures" / "controller_reference.npz"
H = 1e-4


def _inputs():
    data = np.load(REFERENCE)
    rng = np.random.default_rng(7)
    # Then a second excursion with steps, so that the integral and the clip act again.
    t2 = data["t"][-1] + H * np.arange(1, 401)
    q2 = 1.5e-4 * np.sign(np.sin(60.0 * t2))[:, None] * np.array([1.0, -0.7, 0.4]) \
        + 1e-6 * rng.standard_normal((400, 3))
    return np.concatenate([data["t"], t2]), np.concatenate([data["q"], q2])


def _run(c, t, q):
    out = np.zeros((len(t), len(c.out)))
    for k in range(len(t)):
        c.inp[:] = q[k]
        c.step(float(t[k]), H)
        out[k] = c.out
    return out


def _controller(params, fast=True):
    c = VSSVS(**params)
    c.name = "c"
    c.instantiate(0.0, {})
    assert c._law is vssvs._Unbuilt     # built at the first step in Python
    if not fast:
        c._law = None  # the loop in VSSVS.step
        original = c._load

        def load():
            original()
            c._law = None
        c._load = load
    return c


CASES = {
    "defaults": {},
    "integral on every axis, setpoints": {"ki_x": 300.0, "ki_y": 150.0, "ki_z": 500.0,
                                          "setpoint_x": 2e-5, "setpoint_z": -1e-5},
    "sensing, delay, tight clip": {"adc_lsb": 1e-6, "noise_std": 2e-7, "seed": 3, "delay": 1,
                                   "i_max": 1.0, "tau_d": 2e-4},
}


@pytest.mark.parametrize("case", list(CASES))
def test_specialised_law_equals_the_loop_bit_for_bit(case):
    t, q = _inputs()
    fast = _run(_controller(CASES[case]), t, q)
    loop = _run(_controller(CASES[case], fast=False), t, q)
    assert np.ptp(fast[:, 0]) > 0.1
    np.testing.assert_array_equal(fast, loop)


def test_specialised_law_is_rebuilt_when_a_gain_changes():
    t, q = _inputs()
    runs = []
    for fast in (True, False):
        c = _controller({}, fast=fast)
        out = _run(c, t[:300], q[:300])
        c.set_real(np.array([c._param_ref["k1p_x"]]), np.array([0.8 * c.p.k1p_x]))
        runs.append(np.concatenate([out, _run(c, t[300:], q[300:])]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0][300:], _run(_controller({}), t, q)[300:])


def _paper_law(c, t, q):
    """Paper 002 eqs (9)-(15), (26) per axis in s = [-e, -e'], numpy, no shortcuts."""
    p = c.p
    axes = "xyz"
    k1 = np.array([[getattr(p, f"k1p_{a}"), getattr(p, f"k1d_{a}")] for a in axes])
    k2 = np.array([[getattr(p, f"k2p_{a}"), getattr(p, f"k2d_{a}")] for a in axes])
    u0 = np.array([getattr(p, f"u0_{a}") for a in axes])
    i_ff = np.array([getattr(p, f"i_ff_{a}") for a in axes])
    ki = np.array([getattr(p, f"ki_{a}") for a in axes])
    R = c.R  # solved from eq (29) at instantiation (its own tests: test_vssvs_design)
    ts, tau = p.sample_period, p.tau_d
    integral = np.zeros(3)
    prev, deriv, started = np.zeros(3), np.zeros(3), False
    out = np.zeros((len(t), 9))
    mags = np.zeros((len(t), 3))
    for k in range(len(t)):
        e = q[k] - np.array([getattr(p, f"setpoint_{a}") for a in axes])
        if started:  # backward-Euler filtered derivative, D(s) = s / (tau s + 1)
            deriv = (tau * deriv + (q[k] - prev)) / (tau + ts)
        started, prev = True, q[k].copy()
        for n in range(3):
            s = np.array([-e[n], -deriv[n]])
            v = s @ R[n] @ s
            u_s = max(0.0, u0[n] - np.sqrt(v * (k1[n] @ np.linalg.inv(R[n]) @ k1[n])))
            k2s = k2[n] @ s
            sel = 1.0 if abs(k2s) <= u_s else u_s / abs(k2s)
            u = float(np.clip(-k1[n] @ s - sel * k2s, -u0[n], u0[n]))
            total = i_ff[n] + integral[n] + u
            i = float(np.clip(total, -p.i_max, p.i_max))
            if ki[n] != 0.0 and (i == total or ki[n] * e[n] * total <= 0.0):
                integral[n] += ts * ki[n] * e[n]  # clamping anti-windup
            out[k, n], out[k, 3 + n], out[k, 6 + n] = i, sel, u_s
            mags[k, n] = abs(k2s)
    return out, mags


@pytest.mark.parametrize("case", ["defaults", "integral on every axis, setpoints"])
def test_fast_controller_follows_the_papers_law(case):
    t, q = _inputs()
    c = _controller(CASES[case])
    fast = _run(c, t, q)
    paper, mags = _paper_law(c, t, q)
    # Tolerance: the two differ only in rounding (s'Rs as a matrix product against the
    # expanded quadratic, R^-1 by inversion against a solve, the filter as
    # (tau d + dx)/(tau + Ts) against a d + b dx): currents and u_s (A) within 1e-15 of the
    # 4 A bound u0, one or two units in its last place. p = u_s/|k2's| carries the rounding of
    # u_s = u0 - sqrt(...) (absolute, ~1e-16 u0) divided by |k2's|, so it is judged by the
    # current it scales: |dp| |k2's| within 1e-15 u0 as well.
    u0 = 4.0
    currents = np.abs(fast[:, [0, 1, 2, 6, 7, 8]] - paper[:, [0, 1, 2, 6, 7, 8]])
    assert currents.max() <= 1e-15 * u0, f"largest current difference {currents.max():.3g} A"
    scaled_p = np.abs(fast[:, 3:6] - paper[:, 3:6]) * mags
    assert scaled_p.max() <= 1e-15 * u0, f"largest p difference x |k2's| {scaled_p.max():.3g} A"
    # The input reaches every regime of the law: u_s = 0, 0 < p < 1, p = 1, the clip.
    assert (paper[:, 6:] == 0).any() and ((paper[:, 3:6] > 0) & (paper[:, 3:6] < 1)).any()
    assert (paper[:, 3:6] == 1).any() and (np.abs(paper[:, :3]) == c.p.i_max).any()


def test_the_law_is_built_at_the_first_step_in_python_and_never_on_the_compiled_loop():
    """A liftoff on the compiled loop steps the C kernel and leaves the specialised law
    unbuilt; its first step in Python builds it (and the run above equals the loop's)."""
    from cosim.scenario import load_scenario
    from cosim.scenario.build import build_execution

    scenario = Path(__file__).resolve().parent.parent / "scenarios" / "amb_liftoff_vssvs.toml"
    resolved = load_scenario(scenario, {"experiment.stop_time": "5 ms"}).resolved
    ex = build_execution(resolved)
    result = ex.run(until=resolved["experiment"]["stop_time"])
    controllers = [e.slave for e in ex.system.slaves if isinstance(e.slave, VSSVS)]
    assert result.loop == "compiled" and result.error is None and len(controllers) == 1
    assert controllers[0]._law is vssvs._Unbuilt
    # A snapshot taken before the first step restores a controller that still builds it.
    c = _controller({})
    c.set_state(c.get_state())
    t, q = _inputs()
    np.testing.assert_array_equal(_run(c, t[:200], q[:200]), _run(_controller({}), t[:200],
                                                                   q[:200]))
    assert callable(c._law)
