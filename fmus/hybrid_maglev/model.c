/*
 * hybrid_maglev -- physics of the hybrid EM/PM EMS suspension of paper 000
 * (Chen, Li, Chang, "Research on levitation stiffness of hybrid suspension system").
 * Equations in plain text: readme.md. Signs: y is the magnet (top surface) height,
 * up positive; h the track surface height; the gap is delta = h - y.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>

#include "model.h"

#define MU0 (4e-7 * 3.14159265358979323846) /* vacuum permeability [H/m] */
#define USE_DELTA0 (-1.0)                    /* delta_init sentinel: start at delta0 */

#define PAR COSIM_PARAMETER
#define INPUT COSIM_INPUT
#define OUTPUT COSIM_OUTPUT
#define DER(name, unit, desc, k) COSIM_DERIVATIVE_OF(name, k, unit, desc)

const ModelVariable model_variables[] = {
    PAR(N, "1", "", "Number of coil turns", 750),
    PAR(S, "m2", "", "Pole face area of the electromagnet (air-gap area)", 0.021),
    PAR(Hc, "A/m", "kA/m", "Coercive force of the permanent magnet", 8.4e5),
    PAR(mu_r, "1", "", "Relative permeability of the permanent magnet", 1.25),
    PAR(dm, "m", "mm", "Permanent-magnet thickness delta_m", 0.02),
    PAR(Sm, "m2", "", "Permanent-magnet cross-section area S_m (paper default: = S)", 0.021),
    PAR(delta0, "m", "mm", "Nominal air gap delta_0 (zero-power design point)", 0.01),
    PAR(tau_i, "s", "ms", "Time constant of the first-order current loop", 1e-3),
    PAR(delta_init, "m", "mm", "Initial air gap; -1 = start at delta0", USE_DELTA0),
    PAR(g, "m/s2", "", "Gravitational acceleration", 9.81),
    PAR(k_stop, "N/m", "", "Stiffness of the mechanical stop (magnet touching the track)", 1e9),
    PAR(c_stop, "N.s/m", "", "Damping of the mechanical stop (about critical for M = 1123 kg)", 2e6),
    {"M", vr_M, VT_REAL, CAUSALITY_CALCULATED_PARAMETER, VARIABILITY_FIXED, INITIAL_CALCULATED,
     "kg", "", "Suspended mass: zero-power mass F'(delta0, i=0)/g, eq. (4)", 0.0,
     offsetof(ModelData, M), COSIM_NOT_STATE},
    INPUT(i_cmd, "A", "", "Coil current command (input of the current loop)"),
    INPUT(h, "m", "mm", "Track surface height, up positive (track irregularity, eq. (15))"),
    INPUT(h_dot, "m/s", "mm/s", "Track surface velocity dh/dt (0 if not supplied)"),
    INPUT(f_load, "N", "", "Extra downward load on the magnet"),
    OUTPUT(y, "m", "mm", "Magnet height (top surface), up positive", COSIM_STATE_NOMINAL(0, 0.01)),
    OUTPUT(y_dot, "m/s", "mm/s", "Magnet velocity, up positive", COSIM_STATE_NOMINAL(1, 0.1)),
    OUTPUT(i, "A", "", "Coil current", COSIM_STATE_NOMINAL(2, 1.0)),
    DER(y, "m/s", "Derivative of y", 0),
    DER(y_dot, "m/s2", "Derivative of y_dot", 1),
    DER(i, "A/s", "Derivative of i", 2),
    OUTPUT(delta, "m", "mm", "Air gap delta = h - y", COSIM_NOT_STATE),
    OUTPUT(delta_dot, "m/s", "mm/s", "Gap rate d(delta)/dt = h_dot - y_dot", COSIM_NOT_STATE),
    OUTPUT(force, "N", "", "Levitation force F' of eq. (4) at the actual gap and current",
           COSIM_NOT_STATE),
    OUTPUT(power, "A2", "", "Instantaneous control power per ohm i^2 (integrand of eq. (18))",
           COSIM_NOT_STATE),
    OUTPUT(f_contact, "N", "", "Force of the mechanical stop on the magnet, downward",
           COSIM_NOT_STATE),
};
const size_t model_n_variables = sizeof model_variables / sizeof model_variables[0];

/* Levitation force, eq. (4): F' = mu0 S (N i + 2 dm Hc)^2 / (4 (delta + dm S/(mu_r Sm))^2). */
static double levitation_force(const ModelData *m, double delta, double i)
{
    double mmf = m->N * i + 2.0 * m->dm * m->Hc;            /* numerator of eq. (3) [A] */
    double gap = delta + m->dm * m->S / (m->mu_r * m->Sm);  /* effective gap of eq. (3) [m] */
    return MU0 * m->S * mmf * mmf / (4.0 * gap * gap);
}

/* Gap used by the force: the magnet cannot get closer than touching the track. */
static double force_gap(const ModelData *m, double delta)
{
    return m->in_contact ? 0.0 : delta;
}

/* Mechanical stop, Kelvin-Voigt: acts only in contact mode (penetration -delta). */
static double stop_force(const ModelData *m, double delta, double delta_dot)
{
    return m->in_contact ? -m->k_stop * delta - m->c_stop * delta_dot : 0.0;
}

#define REQUIRE(cond, name, value, unit, rule)                                               \
    if (!(cond)) {                                                                           \
        snprintf(msg, len, "Variable \"%s\" (%g%s%s) must be %s", name, value,            \
                 unit[0] ? " " : "", unit, rule);                                            \
        return 1;                                                                            \
    }

int model_check_parameters(const ModelData *m, char *msg, size_t len)
{
    REQUIRE(m->N > 0, "N", m->N, "", "> 0 (coil turns)");
    REQUIRE(m->S > 0, "S", m->S, "m2", "> 0 (pole face area)");
    REQUIRE(m->Hc > 0, "Hc", m->Hc, "A/m",
            "> 0 (coercive force; the zero-power mass M = F'(delta0, 0)/g needs a magnet)");
    REQUIRE(m->mu_r > 0, "mu_r", m->mu_r, "", "> 0 (relative permeability)");
    REQUIRE(m->dm > 0, "dm", m->dm, "m", "> 0 (magnet thickness)");
    REQUIRE(m->Sm > 0, "Sm", m->Sm, "m2", "> 0 (magnet area)");
    REQUIRE(m->delta0 > 0, "delta0", m->delta0, "m", "> 0 (nominal air gap)");
    REQUIRE(m->tau_i > 0, "tau_i", m->tau_i, "s", "> 0 (current-loop time constant)");
    REQUIRE(m->delta_init >= 0 || m->delta_init == USE_DELTA0, "delta_init", m->delta_init, "m",
            ">= 0, or -1 to start at delta0");
    REQUIRE(m->g > 0, "g", m->g, "m/s2", "> 0");
    REQUIRE(m->k_stop > 0, "k_stop", m->k_stop, "N/m", "> 0 (stop stiffness)");
    REQUIRE(m->c_stop >= 0, "c_stop", m->c_stop, "N.s/m", ">= 0 (stop damping)");
    return 0;
}

/* Zero-power design (paper 000, section 2): M is the mass that eq. (4) holds at
 * delta0 with i = 0, M = F'(delta0, 0)/g. */
void model_calculate_parameters(ModelData *m)
{
    m->M = levitation_force(m, m->delta0, 0.0) / m->g;
}

/* Magnet at rest at delta_init below the track; the current loop starts settled
 * at its command (i = i_cmd). */
void model_initialize(ModelData *m, double t)
{
    (void)t;
    double delta = m->delta_init == USE_DELTA0 ? m->delta0 : m->delta_init;
    m->y = m->h - delta;
    m->y_dot = 0.0;
    m->i = m->i_cmd;
}

/* Newton's law for the magnet, M y'' = F'(delta, i) - M g - f_load - f_contact
 * (eq. (16) is its linearisation about (delta0, i0)); current loop
 * di/dt = (i_cmd - i)/tau_i. */
void model_derivatives(ModelData *m, double t)
{
    (void)t;
    double delta = m->h - m->y;
    double delta_dot = m->h_dot - m->y_dot;
    double f = levitation_force(m, force_gap(m, delta), m->i);
    m->der_y = m->y_dot;
    m->der_y_dot = (f - m->M * m->g - m->f_load - stop_force(m, delta, delta_dot)) / m->M;
    m->der_i = (m->i_cmd - m->i) / m->tau_i;
}

void model_outputs(ModelData *m, double t)
{
    (void)t;
    m->delta = m->h - m->y;
    m->delta_dot = m->h_dot - m->y_dot;
    m->force = levitation_force(m, force_gap(m, m->delta), m->i);  /* eq. (4) */
    m->power = m->i * m->i;                                         /* eq. (18) integrand */
    m->f_contact = stop_force(m, m->delta, m->delta_dot);
}

/* The gap closing to zero (contact onset) and reopening. */
void model_event_indicators(const ModelData *m, double t, double *z)
{
    (void)t;
    z[0] = m->h - m->y;
}

/* Contact when the gap is negative, or zero with the net force pulling the magnet
 * into the track; the states are continuous across the switch. */
int model_event_update(ModelData *m, double t)
{
    (void)t;
    double delta = m->h - m->y;
    double net_up = levitation_force(m, 0.0, m->i) - m->M * m->g - m->f_load;
    m->in_contact = delta < 0.0 || (delta == 0.0 && net_up > 0.0);
    return 0;
}
