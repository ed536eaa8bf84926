/*
 * CartPendulum physics: eq. (1) (nonlinear) and eq. (2) (linear about theta = 0)
 * of Chen et al., Actuators 2025, 14, 245, in the sign-consistent reading of
 * shared/spec/plant.md. No FMI types here: the FMI glue (instance.c, called by
 * fmi2Functions.c / fmi3Functions.c) maps value references and status codes onto
 * these functions.
 *
 * The value-reference macros VR_<name> and the start values START_<name> come from
 * config.h, which cosim/fmu_build.py generates from fmu/variables.toml.
 */
#ifndef CARTPENDULUM_MODEL_H
#define CARTPENDULUM_MODEL_H

#include <stdbool.h>
#include <stddef.h>

#include "config.h"

/* Index of each continuous state in ModelData.x (and of its derivative). */
enum { STATE_D = 0, STATE_THETA = 1, STATE_D_DOT = 2, STATE_THETA_DOT = 3, N_STATES = 4 };

/* Outcome of a model operation; the glue maps it to an FMI status. */
typedef enum {
    MODEL_OK = 0,
    MODEL_BAD_VALUE,        /* value out of its physical range or not finite */
    MODEL_UNKNOWN_VR,       /* no variable of this type has this value reference */
    MODEL_NOT_SETTABLE      /* the variable is computed by the model (derivative, time) */
} ModelStatus;

/* What kind of variable a value reference denotes, for the glue's call-sequence checks. */
typedef enum {
    KIND_UNKNOWN = 0,
    KIND_INDEPENDENT,       /* time: kept by the glue, not by the model */
    KIND_PARAMETER,         /* fixed: settable only before initialisation ends */
    KIND_INPUT,             /* settable at any time after instantiation */
    KIND_STATE,             /* an output state: its start value is settable only before initialisation ends */
    KIND_DERIVATIVE
} VariableKind;

typedef struct {
    /* physical parameters */
    double Mc;          /* cart mass, kg */
    double Mp;          /* pendulum mass, kg */
    double lg;          /* pivot to centre of gravity, m */
    double Ir;          /* pendulum inertia about its centre of gravity, kg.m2 */
    double eta_c;       /* cart damping, N.s/m */
    double eta_p;       /* pendulum damping, N.m.s/rad */
    double g;           /* gravity, m/s2 */
    bool linearized;    /* use eq. (2) instead of eq. (1) */
    double rk_tolerance;/* Co-Simulation integrator tolerance (relative and absolute) */
    /* inputs */
    double u;           /* actuator force, N */
    double F_dist;      /* disturbance force on the cart, N */
    double tau_dist;    /* disturbance torque on the pendulum, N.m */
    /* continuous state: d (m), theta (rad), d_dot (m/s), theta_dot (rad/s); before
       initialisation ends it holds the start values (initial = "exact"), the initial state */
    double x[N_STATES];
} ModelData;

/* Parameters, inputs and states to their start values (config.h). */
void model_set_defaults(ModelData *model);

/*
 * dx = f(x, inputs): eq. (1), or eq. (2) when model->linearized. Evaluated at the
 * given state x (not model->x) so that an integrator can evaluate trial states.
 */
void model_derivatives(const ModelData *model, const double x[N_STATES], double dx[N_STATES]);

VariableKind model_variable_kind(unsigned int vr);

/* Name of a variable for messages ("?" for an unknown value reference). */
const char *model_variable_name(unsigned int vr);

/* Name of continuous state i (0 .. N_STATES-1) and of its derivative. */
const char *model_state_name(int i);
const char *model_derivative_name(int i);

/*
 * Check a Float64 value for the variable vr: finite, and within the min/max the model
 * description declares (MIN_x / MAX_x of config.h: masses, inertia and length > 0 as a
 * min = DBL_MIN, damping and gravity >= 0, the tolerance in [1e-14, 0.1]). On
 * failure write a message naming the variable and the value into message and return
 * MODEL_BAD_VALUE.
 */
ModelStatus model_check_float64(unsigned int vr, double value, char *message, size_t message_size);

/*
 * Validate, then store. A state (d, theta, d_dot, theta_dot) takes its start value this
 * way; the glue allows that only before initialisation ends. Time and derivatives are
 * not settable.
 */
ModelStatus model_set_float64(ModelData *model, unsigned int vr, double value,
                              char *message, size_t message_size);
/* Time (VR_time) is not the model's: the glue answers it. */
ModelStatus model_get_float64(const ModelData *model, unsigned int vr, double *value);
ModelStatus model_set_boolean(ModelData *model, unsigned int vr, bool value);
ModelStatus model_get_boolean(const ModelData *model, unsigned int vr, bool *value);

/*
 * Index of the first non-finite entry of values[0 .. n-1], or -1 if all are finite.
 */
int model_first_nonfinite(const double *values, int n);

#endif /* CARTPENDULUM_MODEL_H */
