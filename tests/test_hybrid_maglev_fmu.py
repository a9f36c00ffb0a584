"""hybrid_maglev FMU against the equations of paper 000, written out here independently.

Sources: paper 000 (Chen, Li, Chang, "Research on levitation stiffness of hybrid suspension
system"), eq. (4) for the force and the zero-power design of section 2; Newton's law for free
fall; the first-order current loop's step response.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

from cosim import fmu_build

MU0 = 4e-7 * math.pi
PAPER = dict(N=750.0, S=0.021, Hc=8.4e5, mu_r=1.25, dm=0.02, Sm=0.021, delta0=0.01, g=9.81)


def eq4_force(delta, i, N, S, Hc, mu_r, dm, Sm, **_):
    """F' = mu0 S (N i + 2 dm Hc)^2 / (4 (delta + dm S/(mu_r Sm))^2), paper 000 eq. (4)."""
    return MU0 * S * (N * i + 2 * dm * Hc) ** 2 / (4 * (delta + dm * S / (mu_r * Sm)) ** 2)


@pytest.fixture(scope="module")
def fmu_file(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COSIM_CACHE_DIR", str(tmp_path_factory.mktemp("fmu_cache")))
        mp.delenv("COSIM_FMU_SOURCES", raising=False)
        path = str(fmu_build.build_fmu("hybrid_maglev"))
        yield path, extract(path, str(tmp_path_factory.mktemp("unzipped")))


class Plant:
    """The FMU as a co-simulation slave, driven directly through fmpy's FMI 2.0 wrapper."""

    def __init__(self, fmu_file, **values):
        path, unzipped = fmu_file
        md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                             modelIdentifier="hybrid_maglev", instanceName="maglev")
        # own callbacks: fmpy's default logger proxy may point at a collected callback
        self._cb = fmi2CallbackFunctions()
        self._cb.logger = fmi2CallbackLoggerTYPE(lambda *a: None)
        self._cb.allocateMemory = defaultCallbacks.allocateMemory
        self._cb.freeMemory = defaultCallbacks.freeMemory
        self.fmu.instantiate(callbacks=self._cb)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(**values)
        self.fmu.exitInitializationMode()

    def set(self, **values):
        for k, v in values.items():
            self.fmu.setReal([self.vr[k]], [float(v)])

    def get(self, *names):
        values = self.fmu.getReal([self.vr[n] for n in names])
        return values[0] if len(names) == 1 else values

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.mark.parametrize("delta, i, dm, Sm", [
    (0.01, 0.0, 0.02, 0.021),      # paper's design point, zero power
    (0.008, 2.5, 0.02, 0.021),     # closer, positive current
    (0.012, -3.0, 0.015, 0.021),   # further, negative current, thinner magnet
    (0.01, 1.0, 0.03, 0.015),      # thicker magnet, smaller area (Fig. 2 sweep directions)
    (0.005, 10.0, 0.01, 0.03),
])
def test_force_equals_eq4(fmu_file, delta, i, dm, Sm):
    plant = Plant(fmu_file, delta_init=delta, i_cmd=i, dm=dm, Sm=Sm)
    p = dict(PAPER, dm=dm, Sm=Sm)
    force, gap, current, power = plant.get("force", "delta", "i", "power")
    plant.close()
    assert gap == pytest.approx(delta, rel=1e-15)
    assert current == i
    assert force == pytest.approx(eq4_force(delta, i, **p), rel=1e-9), "force vs paper 000 eq. (4)"
    assert power == pytest.approx(i * i, rel=1e-15), "power = i^2 (eq. (18) integrand)"


def test_zero_power_mass_and_equilibrium(fmu_file):
    """At delta0 with i = 0 and no load the permanent magnet alone holds M: F' = M g, and the
    magnet stays put (the equilibrium is unstable, so this also checks it is exact)."""
    plant = Plant(fmu_file, i_cmd=0.0)
    mass = plant.get("M")
    assert mass == pytest.approx(eq4_force(0.01, 0.0, **PAPER) / 9.81, rel=1e-12)
    assert plant.get("force") == pytest.approx(mass * 9.81, rel=1e-12)
    h = 1e-3
    for k in range(200):
        plant.fmu.doStep(k * h, h)
    gap, rate = plant.get("delta", "delta_dot")
    plant.close()
    assert abs(gap - 0.01) < 1e-12 and abs(rate) < 1e-10, (gap, rate)


# Tolerances: Dormand-Prince integrates a quadratic exactly, so CS is at round-off; CVODE at
# rtol 1e-10 controls only the local error, its global error here is about 1.5e-10 (1e-8
# leaves a factor 50 for other CVODE versions).
@pytest.mark.parametrize("fmi_type, tol", [("CoSimulation", 1e-12), ("ModelExchange", 1e-8)])
def test_free_fall_when_the_coil_cancels_the_magnet(fmu_file, fmi_type, tol):
    """N i = -2 dm Hc makes F' = 0 (eq. (4)): delta(t) = delta0 + g t^2/2, delta_dot = g t."""
    i_cancel = -2 * PAPER["dm"] * PAPER["Hc"] / PAPER["N"]
    res = simulate_fmu(fmu_file[0], fmi_type=fmi_type, stop_time=0.03, output_interval=1e-3,
                       start_values={"i_cmd": i_cancel}, output=["delta", "delta_dot", "force"],
                       relative_tolerance=1e-10)
    t = res["time"]
    assert np.max(res["force"]) < 1e-6
    np.testing.assert_allclose(res["delta"], 0.01 + 9.81 * t ** 2 / 2, rtol=tol, atol=0)
    np.testing.assert_allclose(res["delta_dot"], 9.81 * t, rtol=tol, atol=tol * 0.3)


def test_current_loop_step_response(fmu_file):
    """di/dt = (i_cmd - i)/tau_i from i(0) = 0: i(t) = i_cmd (1 - exp(-t/tau_i))."""
    tau = 2e-3
    plant = Plant(fmu_file, i_cmd=0.0, tau_i=tau)
    plant.set(i_cmd=1.5)
    h = 1e-4
    worst = 0.0
    for k in range(100):
        plant.fmu.doStep(k * h, h)
        t = (k + 1) * h
        worst = max(worst, abs(plant.get("i") - 1.5 * (1 - math.exp(-t / tau))) / 1.5)
    plant.close()
    assert worst < 1e-9, worst


def test_extra_load_gives_newtons_acceleration(fmu_file):
    """f_load at the zero-power point: initial acceleration -f_load/M (gap opens)."""
    plant = Plant(fmu_file, i_cmd=0.0, f_load=500.0)
    mass = plant.get("M")
    acc = plant.get("der(y_dot)")
    plant.close()
    assert acc == pytest.approx(-500.0 / mass, rel=1e-9)


def test_resting_on_the_stop_carries_the_net_force(fmu_file):
    """Pulled up against the track (i_cmd = 2 A, delta_init = 0): at rest the stop carries
    F'(0, i) - M g, with the penetration (F'(0,i) - M g)/k_stop."""
    plant = Plant(fmu_file, i_cmd=2.0, delta_init=0.0)
    h = 1e-3
    for k in range(50):
        plant.fmu.doStep(k * h, h)
    mass, f_contact, gap = plant.get("M", "f_contact", "delta")
    plant.close()
    net = eq4_force(0.0, 2.0, **PAPER) - mass * 9.81
    assert f_contact == pytest.approx(net, rel=1e-9)
    assert gap == pytest.approx(-net / 1e9, rel=1e-6)
