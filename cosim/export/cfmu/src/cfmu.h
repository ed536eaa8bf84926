/*
 * The controller FMU's version-independent part: the instance, its call-sequence state
 * machine, the checks, logging, values by value reference and the controller's timing.
 *
 * fmi2Functions.c and fmi3Functions.c convert the FMI types and statuses and call these
 * functions; the arithmetic is the controller's C core (ccore_*.c, the very files the
 * compiled loop of cosim runs), on the designed numbers of the generated cfmu_design.c.
 *
 * Timing (the same contract as cosim's master): communication points t_k = t0 + k h
 * from the integer k, with the designed t0 and h. At t_k the importer sets the plant's
 * outputs y_k (inputs d, theta, d_dot, theta_dot; SI). Reading an output then gives the
 * law at t_k: e_k = y_k - z_r(t_k), u_k = step(e_k) on a copy of the controller's state
 * (direct feedthrough; reading twice gives the same u_k and advances nothing). doStep(t_k,
 * h) commits that step (the controller reset with e_0 first, at k = 0), advances z_r to
 * t_(k+1) and k to k + 1; the outputs stay u_k until new inputs are set. Inputs held over
 * a doStep (none set) are the inputs of the next point.
 *
 * Refused, with an error status and a log line naming the value: a non-finite input, an
 * output that would be non-finite (never NaN with OK), a step other than h (beyond a
 * relative 1e-9, the rounding of masters that count time in nanoseconds), a current time
 * off the grid, a value of h other than the designed one.
 */
#ifndef CFMU_INSTANCE_H
#define CFMU_INSTANCE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "cfmu_config.h"
#include "ccore.h"

typedef enum { CFMU_OK = 0, CFMU_ERROR } CfmuStatus;

/* Call-sequence states of FMI 2.0 Co-Simulation (Sec. 4.2.4) and FMI 3.0 (Sec. 3.2).
 * CFMU_STEP is FMI 2.0's StepComplete, FMI 3.0's StepMode. */
typedef enum {
    CFMU_INSTANTIATED = 1 << 0,
    CFMU_INITIALIZATION = 1 << 1,
    CFMU_STEP = 1 << 2,
    CFMU_TERMINATED = 1 << 3,
    CFMU_ERROR_STATE = 1 << 4,
    CFMU_EVENT = 1 << 5 /* FMI 3.0 only, never entered: Event Mode is not offered */
} CfmuState;

#define CFMU_ANY_ALIVE (CFMU_INSTANTIATED | CFMU_INITIALIZATION | CFMU_STEP | CFMU_TERMINATED | CFMU_ERROR_STATE)
#define CFMU_GETTER_STATES (CFMU_INITIALIZATION | CFMU_STEP | CFMU_TERMINATED | CFMU_ERROR_STATE)
#define CFMU_SETTER_STATES (CFMU_INSTANTIATED | CFMU_INITIALIZATION | CFMU_STEP)

/* The designed numbers (cfmu_design.c, generated at export). */
extern const double cfmu_par[CFMU_PAR_SIZE];           /* the controller's packed parameters */
extern const double cfmu_reference_par[CC_REFERENCE_PAR_SIZE]; /* Phi, Gamma, omegas of z_r */
extern const double cfmu_r_sin[CC_REFERENCE_MAX_TERMS]; /* r(t) = offset + sum a_i sin(w_i t) */
extern const double cfmu_r_cos[CC_REFERENCE_MAX_TERMS]; /*        + b_i cos(w_i t) */
extern const double cfmu_r_offset;
extern const char *const cfmu_signal_names[CFMU_N_SIGNALS_ALLOC];

typedef struct CfmuInstance CfmuInstance;

/* What the glue of one FMI version supplies: its logger (status error or not). */
typedef void (*CfmuLogFn)(const CfmuInstance *instance, CfmuStatus status, const char *category,
                          const char *message);

struct CfmuInstance {
    CfmuLogFn log;
    const char *name;         /* the instance name, stored by the glue */
    const char *step_state;   /* the name of CFMU_STEP in this FMI version */
    bool logging_on;
    CfmuState state;
    double y[4];                          /* the inputs (m, rad, m/s, rad/s) */
    int64_t k;                            /* the communication point t_k = t0 + k h */
    double zr[4];                         /* z_r(t_k) */
    double state_vec[CFMU_STATE_SIZE_ALLOC]; /* the controller's committed state at t_k */
    double trial[CFMU_STATE_SIZE_ALLOC];     /* the state advanced past t_k by the last evaluation */
    double sig[CFMU_N_SIGNALS_ALLOC];        /* the signals behind u */
    double u;                             /* the output u (N) */
    bool dirty;                           /* inputs set since the outputs were evaluated */
    int64_t evaluated_k;                  /* the point trial, u and sig belong to; -1: none */
};

/* Errors always reach the logger; other messages only with debug logging on. */
void cfmu_log(const CfmuInstance *instance, CfmuStatus status, const char *category, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* Enter the error state and log "<function>: <message>"; CFMU_ERROR (also for NULL). */
CfmuStatus cfmu_fail(CfmuInstance *instance, const char *function, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Is the call allowed in the current state (one of the states bits)? NULL: false. */
bool cfmu_allowed(CfmuInstance *instance, const char *function, int states);
/* pointer may be NULL only if count is 0; argument is its name for the message. */
bool cfmu_require_pointer(CfmuInstance *instance, const char *function, const void *pointer, size_t count,
                          const char *argument);

/* Check the instance name and the GUID / instantiation token (token_name says which);
 * on failure write "<function>: ..." into message and return false. */
bool cfmu_check_instantiation(const char *function, const char *token_name, const char *instance_name,
                              const char *token, char *message, size_t message_size);

/* Initialise *instance (zeroed memory from the glue): state Instantiated, k = 0. */
void cfmu_init(CfmuInstance *instance, CfmuLogFn log, const char *name, const char *step_state, bool logging_on);

/* Only the categories of modelDescription.xml (logEvents, logStatusError). */
CfmuStatus cfmu_set_debug_logging(CfmuInstance *instance, const char *function, bool logging_on,
                                  size_t n_categories, const char *const categories[]);

/* Experiment set-up (Instantiated): the start time must be the designed t0. */
CfmuStatus cfmu_setup_experiment(CfmuInstance *instance, const char *function, double start_time,
                                 bool stop_time_defined, double stop_time);
CfmuStatus cfmu_enter_state(CfmuInstance *instance, const char *function, int from_states, CfmuState to_state);
/* Initialization Mode to the step state; the outputs are evaluated afresh on the next read. */
CfmuStatus cfmu_exit_initialization(CfmuInstance *instance, const char *function);
/* Back to Instantiated at t0, k = 0, inputs 0. */
CfmuStatus cfmu_reset(CfmuInstance *instance, const char *function);

/* Common checks of a get/set call over arrays; n_values must equal n_value_references. */
bool cfmu_begin_value_access(CfmuInstance *instance, const char *function, int states,
                             const unsigned int value_references[], size_t n_value_references, const void *values,
                             size_t n_values);
CfmuStatus cfmu_get_float64(CfmuInstance *instance, const char *function, const unsigned int value_references[],
                            size_t n_value_references, double values[], size_t n_values);
CfmuStatus cfmu_set_float64(CfmuInstance *instance, const char *function, const unsigned int value_references[],
                            size_t n_value_references, const double values[], size_t n_values);
/* A type the FMU has no variables of: an error for any value reference. */
CfmuStatus cfmu_no_variables(CfmuInstance *instance, const char *function, int states, const char *type_name,
                             const unsigned int value_references[], size_t n_value_references);

/* One communication step; the checks of the module comment first. On success *end_time
 * is t_(k+1), else t_k (either may be NULL). */
CfmuStatus cfmu_do_step(CfmuInstance *instance, const char *function, double current_communication_point,
                        double step_size, double *end_time);

/* The time of the instance: t_k = t0 + k h. */
double cfmu_time(const CfmuInstance *instance);

#endif /* CFMU_INSTANCE_H */
