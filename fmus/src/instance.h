/*
 * instance.h -- internal state of one FMU instance, shared by the FMI layer
 * (fmi2_layer.c), the embedded integrator (integrator.c) and the description
 * export (describe.c). Not part of the plant interface (that is model.h).
 */
#ifndef COSIM_INSTANCE_H
#define COSIM_INSTANCE_H

#include "fmi2Functions.h"
#include "model.h"

/* At least one slot so that arrays sized by these are valid C99. */
#define COSIM_NX (N_STATES > 0 ? N_STATES : 1)
#define COSIM_NZ (N_EVENT_INDICATORS > 0 ? N_EVENT_INDICATORS : 1)

typedef enum {
    PHASE_INSTANTIATED,
    PHASE_INITIALIZATION,
    PHASE_STEP,          /* CS: stepping; ME: continuous-time mode */
    PHASE_EVENT,         /* ME only */
    PHASE_TERMINATED,
    PHASE_ERROR
} Phase;

/* Embedded integrator settings: FMU parameters owned by the shared layer. */
typedef struct {
    double rtol;
    double atol;
    int max_substeps;
} SolverSettings;

/* Everything that defines the simulation state: copied by fmi2GetFMUstate and
 * serialised byte for byte, so a restored instance continues bit-for-bit. */
typedef struct {
    ModelData m;
    SolverSettings solver;
    double time;
    double h_internal;    /* last accepted/proposed internal step, reused by the next DoStep */
    Phase phase;
    long n_steps;         /* accepted internal steps since instantiation (diagnostics) */
    long n_events;        /* event updates since instantiation: located crossings (CS),
                             fmi2NewDiscreteStates calls (ME); diagnostics */
    double z_last[COSIM_NZ];  /* ME: indicators at the last completed step (step events) */
} InstanceState;

typedef struct {
    InstanceState s;
    fmi2Type type;
    char *instance_name;
    fmi2CallbackFunctions cb;
    fmi2Boolean logging_on;
} Instance;

extern const ModelVariable cosim_solver_variables[];
extern const size_t cosim_n_solver_variables;

/* Log through the environment's callback. Errors are always logged; other
 * categories only if logging is on. */
void cosim_log(Instance *c, fmi2Status status, const char *category, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* Copy between a state vector and the state fields of the model data. */
void cosim_get_states(const ModelData *m, double *x);
void cosim_set_states(ModelData *m, const double *x);
void cosim_get_derivatives(const ModelData *m, double *dx);
/* Nominal value of each state (1.0 where the table gives none). */
void cosim_get_nominals(double *nominal);

/* Advance the CS instance from s.time to t_end with the embedded Dormand-Prince
 * 5(4) integrator, locating event-indicator crossings. Returns fmi2OK or fmi2Error
 * (logged: substep limit, step-size underflow, NaN state naming the variable). */
fmi2Status cosim_integrate(Instance *c, double t_end);

/* Name of the first non-finite state field, or NULL if all are finite. */
const char *cosim_nonfinite_state(const ModelData *m);

#endif
