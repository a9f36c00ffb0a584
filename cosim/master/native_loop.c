/* The compiled base steps of the time loop: what cosim/master/compiled.py runs between the
 * points where the Python loop must act (native_loop.py loads it and names the columns).
 *
 * run_segment does, for base steps ka <= k < kb, exactly what the Python loop of
 * cosim.master.execution.Execution does between events: advance the running ramps (from
 * ka + 1 on; the Python side applied the events of step ka), step the slaves in stepping order
 * (Gauss-Seidel: set inputs, step, read back, one slave after the other; Jacobi: every stepping
 * slave's inputs first, then the steps), check that every value on the bus is finite, and take
 * the recorders' rows. It calls the FMUs' own fmi2SetReal, fmi2DoStep and fmi2GetReal and the
 * Python slaves' compiled kernels through their addresses, on the master's preallocated
 * buffers: nothing is allocated.
 *
 * Where the Python loop would raise, the segment stops and says why in report (the step, what
 * failed, the stage, the call, the FMI status); compiled.py raises the same error from there.
 *
 * Floating point: the same IEEE operations in the same order as the Python loop (compiled
 * without contraction into fused multiply-adds, see cosim/native_build.py), so the results are
 * equal bit for bit. */
#include <stdint.h>
#include <stddef.h>

/* Columns of the stage table (int64, one row per slave in stepping order). */
enum { ST_KIND, ST_DEC, ST_A, ST_B, ST_IN_OFF, ST_IN_LEN, ST_GATHER, ST_SCALED, ST_COMPONENT,
       ST_GET, ST_SET, ST_STEP, ST_VALUES, ST_STATE, ST_PROGRESS, ST_COLUMNS };
/* ST_KIND: an FMI 2.0 Co-Simulation FMU, or a Python slave's compiled kernel. */
enum { KIND_FMU, KIND_KERNEL };
/* report[1]: the segment ran to kb; an FMI call returned an error status; a kernel returned
 * non-zero; a value on the bus is not finite after the step; a ramp's setReal failed. */
enum { DONE, FMI_ERROR, KERNEL_ERROR, NOT_FINITE, RAMP_ERROR };
/* report[3] for FMI_ERROR: which call. */
enum { CALL_SET, CALL_STEP, CALL_GET };

typedef int (*fmi2_values)(void *component, const uint32_t *refs, size_t n, double *values);
typedef int (*fmi2_do_step)(void *component, double t, double h, int no_prior_state);
typedef int64_t (*kernel_step)(double t, double h, double *values, double *state);

/* Everything a segment reads and writes; the layout is native_loop.Segment's. */
typedef struct {
    int64_t jacobi;
    double *bus;
    int64_t n_bus;
    const int64_t *stages;      /* n_stages x ST_COLUMNS */
    int64_t n_stages;
    const double *stage_h;      /* each stage's step (s) */
    const int64_t *src;         /* connected inputs from ST_IN_OFF: bus slot, */
    const double *scale;        /* factor, */
    const uint32_t *in_vr;      /* FMU value reference, */
    const int64_t *in_idx;      /* Python slave's value index, */
    double *inbuf;              /* gathering buffer */
    const uint32_t *out_vr;     /* from out_off[s]: the references of the block bus[a:b] */
    const int64_t *out_idx;
    const int64_t *out_off;
    double *progress;           /* (t, slave index, inside) shared with a cosim run parent */
    int64_t *ramp_int;          /* n_ramps x 5: start tick, duration ticks, slot, stage, active */
    int64_t n_ramps;
    const double *ramp_real;    /* n_ramps x 2: v0, v1 */
    const uint32_t *ramp_vr;
    double *ramp_value;
    const int64_t *rec_int;     /* n_rec x 3: every, first slot in rec_slots, columns */
    int64_t n_rec;
    const int64_t *rec_slots;
    int64_t *rec_rows;          /* rows taken so far */
    double *const *records;     /* each recorder's data, row stride rec_stride[r] (elements) */
    const int64_t *rec_stride;
    int64_t *const *marks;      /* the count written again after each row (a crash spool's) */
    int64_t *report;            /* step reached, outcome, stage, call, status */
} Segment;

static void say(int64_t *report, int64_t k, int64_t outcome, int64_t stage, int64_t call,
                int64_t status)
{
    report[0] = k;
    report[1] = outcome;
    report[2] = stage;
    report[3] = call;
    report[4] = status;
}

static void *address(int64_t value) { return (void *)(intptr_t)value; }

/* Set stage s's connected inputs from the bus (Python loop: Stage._gather and
 * make_set_inputs); the fmi2Status of setReal, 0 for a kernel. */
static int set_inputs(const Segment *g, int64_t s)
{
    const int64_t *st = g->stages + s * ST_COLUMNS;
    const int64_t off = st[ST_IN_OFF], n = st[ST_IN_LEN];
    const int scaled = st[ST_SCALED] != 0;
    if (st[ST_KIND] == KIND_FMU) {
        double *values;
        if (st[ST_GATHER] != 0) {
            for (int64_t j = off; j < off + n; j++)
                g->inbuf[j] = scaled ? g->bus[g->src[j]] * g->scale[j] : g->bus[g->src[j]];
            values = g->inbuf + off;
        } else {
            values = g->bus + g->src[off];
        }
        return ((fmi2_values)address(st[ST_SET]))(address(st[ST_COMPONENT]), g->in_vr + off,
                                                  (size_t)n, values);
    }
    double *values = (double *)address(st[ST_VALUES]);
    for (int64_t j = off; j < off + n; j++)
        values[g->in_idx[j]] = scaled ? g->bus[g->src[j]] * g->scale[j] : g->bus[g->src[j]];
    return 0;
}

/* Base steps ka <= k < kb from tick t0 with h ticks per step. */
void run_segment(int64_t ka, int64_t kb, int64_t t0, int64_t h, const Segment *g)
{
    int64_t *report = g->report;
    for (int64_t k = ka; k < kb; k++) {
        const int64_t tick = t0 + k * h;
        if (k > ka) {
            for (int64_t r = 0; r < g->n_ramps; r++) {
                int64_t *ramp = g->ramp_int + 5 * r;
                if (ramp[4] == 0)
                    continue;
                const double frac = (double)(tick - ramp[0]) / (double)ramp[1];
                double value;
                if (frac >= 1.0) {
                    value = g->ramp_real[2 * r + 1];
                    ramp[4] = 0;
                } else {
                    value = g->ramp_real[2 * r] +
                            (g->ramp_real[2 * r + 1] - g->ramp_real[2 * r]) * frac;
                }
                g->ramp_value[r] = value;
                const int64_t *st = g->stages + ramp[3] * ST_COLUMNS;
                const int status = ((fmi2_values)address(st[ST_SET]))(
                    address(st[ST_COMPONENT]), g->ramp_vr + r, 1, g->ramp_value + r);
                if (status > 1) {
                    say(report, k, RAMP_ERROR, r, CALL_SET, status);
                    return;
                }
                g->bus[ramp[2]] = value;
            }
        }
        const double t = (double)tick / 1e9;
        if (g->jacobi) {
            for (int64_t s = 0; s < g->n_stages; s++) {
                const int64_t *st = g->stages + s * ST_COLUMNS;
                if (k % st[ST_DEC] == 0 && st[ST_IN_LEN] > 0) {
                    const int status = set_inputs(g, s);
                    if (status > 1) {
                        say(report, k, FMI_ERROR, s, CALL_SET, status);
                        return;
                    }
                }
            }
        }
        for (int64_t s = 0; s < g->n_stages; s++) {
            const int64_t *st = g->stages + s * ST_COLUMNS;
            if (k % st[ST_DEC] != 0)
                continue;
            const int64_t a = st[ST_A], b = st[ST_B];
            if (st[ST_KIND] == KIND_FMU) {
                void *component = address(st[ST_COMPONENT]);
                const int announce = st[ST_PROGRESS] >= 0;
                if (announce) {
                    g->progress[0] = t;
                    g->progress[1] = (double)st[ST_PROGRESS];
                    g->progress[2] = 1.0;
                }
                if (!g->jacobi && st[ST_IN_LEN] > 0) {
                    const int status = set_inputs(g, s);
                    if (status > 1) {
                        say(report, k, FMI_ERROR, s, CALL_SET, status);
                        return;
                    }
                }
                /* noSetFMUStatePriorToCurrentPoint is true, as in the Python loop: the master
                 * never rolls back. */
                int status = ((fmi2_do_step)address(st[ST_STEP]))(component, t, g->stage_h[s], 1);
                if (status > 1) {
                    say(report, k, FMI_ERROR, s, CALL_STEP, status);
                    return;
                }
                status = ((fmi2_values)address(st[ST_GET]))(component, g->out_vr + g->out_off[s],
                                                            (size_t)(b - a), g->bus + a);
                if (status > 1) {
                    say(report, k, FMI_ERROR, s, CALL_GET, status);
                    return;
                }
                if (announce)
                    g->progress[2] = 0.0;
            } else {
                if (!g->jacobi && st[ST_IN_LEN] > 0)
                    set_inputs(g, s);
                double *values = (double *)address(st[ST_VALUES]);
                const int64_t code = ((kernel_step)address(st[ST_STEP]))(
                    t, g->stage_h[s], values, (double *)address(st[ST_STATE]));
                if (code != 0) {
                    say(report, k, KERNEL_ERROR, s, 0, code);
                    return;
                }
                const int64_t *idx = g->out_idx + g->out_off[s];
                for (int64_t j = 0; j < b - a; j++)
                    g->bus[a + j] = values[idx[j]];
            }
        }
        for (int64_t j = 0; j < g->n_bus; j++) {
            const double value = g->bus[j];
            if (value - value != 0.0) {   /* NaN or an infinity (the Python loop: bus . 0) */
                say(report, k, NOT_FINITE, 0, 0, 0);
                return;
            }
        }
        const int64_t k1 = k + 1;
        for (int64_t r = 0; r < g->n_rec; r++) {
            const int64_t *rec = g->rec_int + 3 * r;
            if (k1 % rec[0] != 0)
                continue;
            const int64_t row = g->rec_rows[r];
            double *data = g->records[r] + row * g->rec_stride[r];
            const int64_t *slots = g->rec_slots + rec[1];
            for (int64_t j = 0; j < rec[2]; j++)
                data[j] = g->bus[slots[j]];
            g->rec_rows[r] = row + 1;
            /* The row is complete in the spool's file before its count says so, and both
             * before the next FMU call. */
            g->marks[r][0] = row + 1;
        }
    }
    say(report, kb, DONE, 0, 0, 0);
}

/* The layout native_loop.py checks when it loads this library. */
const int64_t segment_size = sizeof(Segment);
const int64_t stage_columns = ST_COLUMNS;
