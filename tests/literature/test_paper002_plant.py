"""The amb3dof plant and its magnetic circuit against the published numbers of paper 002.

Sources
-------
1. Paper 002 (Yuan, Sun et al., "Variable saturation soft variable structure control of magnetic
   bearing"), section 4.3: k_ix = k_iy ~ 42 N/A, k_iz ~ 60 N/A, k_x = k_y ~ 250 N/mm,
   k_z ~ 420 N/mm (ANSOFT, linearised at the centre, sign convention F = k x - k_i i of eq (2)).
2. Paper 002, Table 1: rated radial load 100 N, axial 200 N, rated current 4 A, gap 0.5 mm.
3. Paper 002, section 4.3 / Fig. 7(a): the force-current curve is near-linear in [-2 A, 2 A] and
   saturates beyond, so |F_x(0, -2 A)| lies below the linear 2 k_ix = 84 N.
4. Paper 002, eqs (3)-(5): control flux of the Fig. 3 circuit, the eccentric conductances of
   eq (4) and the printed coupling coefficients 0.96 / 0.046 / 1.1 / 0.06 of eq (5).

Findings (derivation wins over print, see cosim/design/amb_circuit.py):
- eq (3), phi_4: the numerator ``2G_2 + G_1 + 2G_2`` is a misprint of ``2G_2 + G_1 + G_3``;
- eq (4) prints G_1 = G_2 = G_3 = G_4 = 11 G_xy / 10, a symmetric circuit that gives exactly
  (1.1, 0) per pole, no coupling; eq (5) follows from G_1 = G_2 = 10 G_xy / 11, G_3 = G_4 =
  10 G_xy / 9 (rotor g0/10 off centre along x and y): 0.9545, -0.0455, 1.0556, 0.0556.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.design import amb_circuit
from cosim.fmu_build import build_fmu


@pytest.fixture(scope="module")
def at_t0():
    """f(**params) -> magnetic forces (N) of the built FMU at t = 0 (currents = commands)."""
    path = str(build_fmu("amb3dof"))
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(path)

    def forces(**params):
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="amb3dof",
                      instanceName="paper002")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        for name, value in params.items():
            f.setReal([vr[name]], [value])
        f.exitInitializationMode()
        out = dict(zip("xyz", f.getReal([vr["f_mag_x"], vr["f_mag_y"], vr["f_mag_z"]])))
        f.terminate()
        f.freeInstance()
        return out
    return forces


DX, DI = 1e-6, 1e-3
#: (id, paper value [1], how to perturb, axis, sign): central differences of F_mag at the centre.
COEFFICIENTS = [
    ("k_x", 250e3, "x0", "x", DX, 1.0), ("k_y", 250e3, "y0", "y", DX, 1.0),
    ("k_z", 420e3, "z0", "z", DX, 1.0), ("k_ix", 42.0, "i_cmd_x", "x", DI, -1.0),
    ("k_iy", 42.0, "i_cmd_y", "y", DI, -1.0), ("k_iz", 60.0, "i_cmd_z", "z", DI, -1.0),
]


@pytest.mark.parametrize("name, paper, param, axis, step, sign", COEFFICIENTS,
                         ids=[c[0] for c in COEFFICIENTS])
def test_linearised_coefficients(at_t0, name, paper, param, axis, step, sign):
    """Tolerance 3 %: the paper reads them off ANSOFT curves as 'about' (source 1)."""
    slope = (at_t0(**{param: step})[axis] - at_t0(**{param: -step})[axis]) / (2 * step)
    got = sign * slope
    assert got == pytest.approx(paper, rel=0.03), \
        f"{name} = {got:.4g} vs paper 002 section 4.3 ({paper:.4g})"


RATED = [("F_x(0,-4A)", "i_cmd_x", -4.0, "x", 100.0), ("F_y(0,+4A)", "i_cmd_y", 4.0, "y", 100.0),
         ("F_z(0,+4A)", "i_cmd_z", 4.0, "z", 200.0), ("F_z(0,-4A)", "i_cmd_z", -4.0, "z", 200.0)]


@pytest.mark.parametrize("label, param, current, axis, paper", RATED, ids=[r[0] for r in RATED])
def test_rated_load(at_t0, label, param, current, axis, paper):
    """Tolerance 10 %: Table 1 gives the rated loads as round numbers (source 2)."""
    got = abs(at_t0(**{param: current})[axis])
    assert got == pytest.approx(paper, rel=0.10), f"|{label}| = {got:.4g} N vs paper 002 Table 1"


def test_saturation_has_begun_at_2A(at_t0):
    """|F_x(0, -2 A)| below the linear 2 x 42 = 84 N, still above half of it (source 3)."""
    got = at_t0(i_cmd_x=-2.0)["x"]
    assert 42.0 < got < 84.0, f"F_x(0, -2 A) = {got:.4g} N vs linear 84 N (paper 002 sec. 4.3)"


def _fig3_nodal(g):
    """Fig. 3 solved numerically (two nodes, coil MMFs as in eq (3)): paper-oriented fluxes."""
    g = np.asarray(g, float)
    rows = []
    for mmf in (np.array([1.0, 0.0, -1.0, 0.0]), np.array([0.0, -1.0, 0.0, 1.0])):
        u = -np.dot(g, mmf) / g.sum()          # Kirchhoff: the four control fluxes sum to zero
        rows.append(g * (u + mmf) * np.array([1.0, -1.0, -1.0, 1.0]))
    return np.array(rows).T


def test_eq3_as_derived_is_the_nodal_solution():
    """control_flux_matrix (eq 3 with phi_4 corrected) = numerical solution of Fig. 3 (source 4)."""
    g = (0.7, 1.3, 0.9, 1.6)
    np.testing.assert_allclose(amb_circuit.control_flux_matrix(g), _fig3_nodal(g), rtol=1e-12)


def test_eq3_printed_phi4_is_a_misprint():
    """Printed numerator 2G_2 + G_1 + 2G_2 differs from the nodal solution where G_2 != G_3."""
    g1, g2, g3, g4 = g = (0.7, 1.3, 0.9, 1.6)
    printed = g4 * (2 * g2 + g1 + 2 * g2) / sum(g)
    assert abs(printed - _fig3_nodal(g)[3, 1]) > 0.1


def test_eq4_as_printed_gives_no_coupling():
    """All four conductances 11 G_xy / 10 (eq 4 as printed): cross terms exactly 0, not eq (5)."""
    c = amb_circuit.control_flux_matrix((1.1,) * 4)
    np.testing.assert_allclose(c, [[1.1, 0], [0, 1.1], [1.1, 0], [0, 1.1]], atol=1e-15)


#: One unit in the last printed digit of each entry of eq (5). The printed digits sit slightly
#: above the derivation (0.9545 is printed 0.96, 0.0455 as 0.046), so half a unit is too tight.
EQ5_TOL = np.array([[0.01, 0.001], [0.001, 0.01], [0.1, 0.01], [0.01, 0.1]])


def _matches_eq5(g):
    return bool(np.all(np.abs(amb_circuit.control_flux_matrix(g) - amb_circuit.EQ5_PRINTED)
                       <= EQ5_TOL))


def test_eq5_from_the_eccentric_conductances():
    """G_1 = G_2 = 10/11 G_xy, G_3 = G_4 = 10/9 G_xy (rotor g0/10 off along x and y) -> eq (5)."""
    got = amb_circuit.control_flux_matrix(amb_circuit.EQ5_CONDUCTANCES)
    assert _matches_eq5(amb_circuit.EQ5_CONDUCTANCES), \
        f"eq (5) from eq (3)-(4): {got.round(4).tolist()} vs paper 002 {amb_circuit.EQ5_PRINTED.tolist()}"


@pytest.mark.parametrize("g", [(1.1,) * 4, (0.9, 0.9, 1.1, 1.1), (10 / 11, 10 / 11, 1.1, 1.1),
                               (1.0, 1.0, 10 / 9, 10 / 9), (10 / 11, 1.0, 10 / 9, 1.0)],
                         ids=["eq4 as printed", "1-+e linearised", "10/11 and 11/10",
                              "only poles 3,4 closer", "offset along x only"])
def test_other_readings_of_eq4_do_not_give_eq5(g):
    """The tolerance discriminates: other plausible conductance sets miss eq (5)."""
    assert not _matches_eq5(g)


def test_our_circuit_with_the_papers_assumptions_reproduces_eq5():
    """Full circuit, iron and leakage removed and the PM path opened (paper 002 sec. 3.1)."""
    p = amb_circuit.CircuitParameters()
    bare = replace(p, leak=0.0, l_fe_radial=0.0, l_fe_axial=0.0, l_sat=0.0, pm_mu_r=1e-9)
    got = amb_circuit.circuit_coupling(bare, x=p.g0 / 10, y=p.g0 / 10)
    np.testing.assert_allclose(got, amb_circuit.control_flux_matrix(amb_circuit.EQ5_CONDUCTANCES),
                               rtol=1e-6)


def test_coupling_of_the_calibrated_plant_is_small(at_t0):
    """Paper 002 sec. 3.1 concludes the x-y control-flux coupling is negligible (~1/20)."""
    e = 0.05e-3
    fy = [at_t0(x0=e, y0=e, i_cmd_x=s * DI)["y"] for s in (1, -1)]
    fx = [at_t0(x0=e, y0=e, i_cmd_x=s * DI)["x"] for s in (1, -1)]
    ratio = abs(fy[0] - fy[1]) / abs(fx[0] - fx[1])
    circuit = amb_circuit.circuit_coupling(amb_circuit.CircuitParameters(), x=e, y=e)
    assert ratio < 0.1, f"dF_y/di_x / dF_x/di_x = {ratio:.3g} at (g0/10, g0/10)"
    assert np.abs(circuit[:, 1][[0, 2]]).max() < 0.1 * np.abs(circuit[:, 0][[0, 2]]).min()
