/* Compiled steps of the decentralised PID, the VSSVS controller and the zero-power PID, for the
 * compiled time loop (cosim/master/native_loop.c): the same floating-point operations in the
 * same order as DecentralizedPID.step, VSSVS.step and ZeroPowerPID.step (which stay the
 * reference; tests/test_compiled_loop.py holds the two equal bit for bit).
 *
 * Each kernel is int64_t step(t, h, double *values, double *state): values is the slave's own
 * value array (parameters, inputs, outputs), state everything else the Python object keeps
 * between samples, packed and unpacked by cosim/controllers/kernels.py, whose docstring gives
 * the layout; the offsets below are its. */
#include <math.h>
#include <stdint.h>

#define HEAD 24
#define PID_AXES (HEAD + 6)
#define VSSVS_AXES (HEAD + 2)
#define VSSVS_HELD (VSSVS_AXES + 36)

/* SampleClock.due (and its advance), then FilteredDerivative.update of the three inputs:
 * whether this step samples. */
static int sample(double t, const double *values, double *s)
{
    if (!(t + s[5] >= s[6]))
        return 0;
    s[3] = floor((t + s[5] - s[2]) / s[7]) + 1.0;
    s[6] = s[2] + s[3] * s[7];
    s[4] += 1.0;
    const int64_t inp = (int64_t)s[0];
    const double q0 = values[inp], q1 = values[inp + 1], q2 = values[inp + 2];
    if (s[10] != 0.0) {
        const double a = s[8], b = s[9];
        const double d0 = a * s[14] + b * (q0 - s[11]);
        const double d1 = a * s[15] + b * (q1 - s[12]);
        const double d2 = a * s[16] + b * (q2 - s[13]);
        s[14] = d0;
        s[15] = d1;
        s[16] = d2;
    } else {
        s[10] = 1.0;
    }
    s[11] = q0;
    s[12] = q1;
    s[13] = q2;
    return 1;
}

/* OutputDelay.apply, then the write of i_cmd_x/y/z from state[first..first+2]. */
static void apply_delay(double *values, int64_t out, double *s, int first)
{
    for (int n = 0; n < 3; n++) {
        if (s[20] != 0.0) {
            const double now = s[21 + n];
            s[21 + n] = s[first + n];
            values[out + n] = now;
        } else {
            values[out + n] = s[first + n];
        }
    }
}

static double clip(double v, double limit)
{
    return v > limit ? limit : (v < -limit ? -limit : v);
}

/* DecentralizedPID.step. */
int64_t pid_step(double t, double h, double *values, double *s)
{
    (void)h;
    if (!sample(t, values, s))
        return 0;
    const int64_t inp = (int64_t)s[0], out = (int64_t)s[1];
    const double i_max = s[HEAD], tt = s[HEAD + 1], ts = s[HEAD + 2];
    for (int n = 0; n < 3; n++) {
        const double *axis = s + PID_AXES + 4 * n;
        const double kp = axis[0], ki = axis[1], kd = axis[2], setpoint = axis[3];
        const double e = values[inp + n] - setpoint;
        const double v = kp * e + s[17 + n] + kd * s[14 + n];
        const double un = clip(v, i_max);
        const double drive = ki * e;
        if (tt > 0.0)
            s[17 + n] += ts * (drive + (un - v) / tt);
        else if (un == v || drive * v <= 0.0)
            s[17 + n] += ts * drive;
        s[HEAD + 3 + n] = un;
    }
    apply_delay(values, out, s, HEAD + 3);
    return 0;
}

/* VSSVS.step. */
int64_t vssvs_step(double t, double h, double *values, double *s)
{
    (void)h;
    if (!sample(t, values, s))
        return 0;
    const int64_t inp = (int64_t)s[0], out = (int64_t)s[1];
    const double i_max = s[HEAD], ts = s[HEAD + 1];
    for (int n = 0; n < 3; n++) {
        const double *c = s + VSSVS_AXES + 12 * n;
        const double k1p = c[0], k1d = c[1], k2p = c[2], k2d = c[3], r11 = c[4], r12x2 = c[5],
                     r22 = c[6], k1rk1 = c[7], u0 = c[8], i_ff = c[9], ki = c[10], sp = c[11];
        const double e = values[inp + n] - sp;
        const double dn = s[14 + n];
        const double v = r11 * e * e + r12x2 * e * dn + r22 * dn * dn;
        double u_s = v > 0.0 ? u0 - sqrt(v * k1rk1) : u0;
        if (u_s < 0.0)
            u_s = 0.0;
        const double k2e = k2p * e + k2d * dn;
        const double mag = k2e >= 0.0 ? k2e : -k2e;
        const double p = mag <= u_s ? 1.0 : u_s / mag;
        const double u = clip((k1p * e + k1d * dn) + p * k2e, u0);
        const double total = i_ff + s[17 + n] + u;
        const double i = clip(total, i_max);
        if (ki != 0.0) {
            const double drive = ki * e;
            if (i == total || drive * total <= 0.0)
                s[17 + n] += ts * drive;
        }
        values[out + 3 + n] = p;
        values[out + 6 + n] = u_s;
        /* The law's outputs wait in the state until the delay. */
        s[VSSVS_HELD + n] = i;
    }
    apply_delay(values, out, s, VSSVS_HELD);
    return 0;
}

/* ZeroPowerPID.step (state layout: kernels.py, _ZP_SIZE). */
int64_t zero_power_step(double t, double h, double *values, double *s)
{
    const int64_t inp = (int64_t)s[0], out = (int64_t)s[1];
    int due = 1;
    if (s[2] != 0.0) {
        due = t + s[6] >= s[7];
        if (due) {
            s[4] = floor((t + s[6] - s[3]) / s[8]) + 1.0;
            s[7] = s[3] + s[4] * s[8];
            s[5] += 1.0;
        }
    }
    if (due) {
        const double delta = values[inp];
        double rate;
        if (s[14] == 1.0) {
            rate = values[inp + 1];
        } else {
            if (s[17] != 0.0 && t > s[19]) {
                const double tau = s[15];
                s[20] = (tau * s[20] + (delta - s[18])) / (tau + t - s[19]);
            }
            s[17] = 1.0;
            s[18] = delta;
            s[19] = t;
            rate = s[20];
        }
        double u = s[9] * (delta - s[12]) + s[10] * rate + s[11] * s[16];
        const double low = -s[13];
        u = low > u ? low : u;                     /* max(u, -i_max) */
        values[out] = s[13] < u ? s[13] : u;       /* min(., i_max) */
    }
    s[16] += values[out] * h;
    values[out + 1] = s[16];
    return 0;
}
