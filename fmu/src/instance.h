/*
 * The version-independent part of the FMI glue (as in the Reference FMUs' model.h /
 * cosimulation.c): the instance, the call-sequence state machine, argument checks,
 * logging, access to values by value reference, the Co-Simulation step, Model Exchange
 * state and derivative access, and saving / restoring the FMU state.
 *
 * No FMI types here: fmi2Functions.c and fmi3Functions.c convert the FMI types and
 * statuses, supply memory and logging callbacks through InstanceHost, and call these
 * functions. Every function takes the name of the calling FMI function for its
 * messages ("fmi2SetReal: ...").
 */
#ifndef CARTPENDULUM_INSTANCE_H
#define CARTPENDULUM_INSTANCE_H

#include <stdbool.h>
#include <stddef.h>

#include "model.h"

/* Outcome of a call; the glue maps it to fmi2Status / fmi3Status. */
typedef enum { STATUS_OK = 0, STATUS_ERROR } InstanceStatus;

/* Interfaces, as bits so that a call can accept either (TYPE_ANY). */
typedef enum { TYPE_MODEL_EXCHANGE = 1 << 0, TYPE_CO_SIMULATION = 1 << 1 } InstanceType;
#define TYPE_ANY (TYPE_MODEL_EXCHANGE | TYPE_CO_SIMULATION)

/*
 * Call-sequence states common to FMI 2.0 (Sec. 3.2.3 and 4.2.4) and FMI 3.0 (Sec. 3.2;
 * no clocks, no configuration). S_STEP is FMI 2.0's StepComplete and FMI 3.0's StepMode;
 * FMI 2.0 reaches S_EVENT and S_CONTINUOUS_TIME from Model Exchange only.
 */
typedef enum {
    S_INSTANTIATED = 1 << 0,
    S_INITIALIZATION = 1 << 1,
    S_EVENT = 1 << 2,
    S_CONTINUOUS_TIME = 1 << 3,   /* Model Exchange */
    S_STEP = 1 << 4,              /* Co-Simulation */
    S_TERMINATED = 1 << 5,
    S_ERROR = 1 << 6
} InstanceState;

#define S_RUNNING (S_EVENT | S_CONTINUOUS_TIME | S_STEP)
#define S_ANY_ALIVE (S_INSTANTIATED | S_INITIALIZATION | S_RUNNING | S_TERMINATED | S_ERROR)
#define GETTER_STATES (S_INITIALIZATION | S_RUNNING | S_TERMINATED | S_ERROR)
#define SETTER_STATES (S_INSTANTIATED | S_INITIALIZATION | S_RUNNING)

typedef struct Instance Instance;

/*
 * The words one FMI version uses for a state and for arguments, so that messages
 * name what the caller passed ("nx" in FMI 2.0, "nContinuousStates" in FMI 3.0).
 */
typedef struct {
    const char *step_state;          /* name of S_STEP: "StepComplete" / "StepMode" */
    const char *float_type;          /* "Real" / "Float64" */
    const char *value_references;    /* the value-reference array argument */
    const char *values;              /* the value array argument */
    const char *states;              /* the continuous-state array argument */
    const char *n_states;            /* its length argument */
    const char *nominals;            /* the nominals array argument */
    const char *n_event_indicators;  /* the event-indicator count argument */
    const char *fmu_state;           /* the FMU state argument */
} FmiNames;

/*
 * What the glue of one FMI version supplies. The glue embeds Instance as the first
 * member of its own struct, which holds its callbacks, so that these functions can
 * cast the Instance pointer back to it.
 */
typedef struct {
    /* Pass a formatted message to the importer's logger (if it gave one). */
    void (*log)(const Instance *instance, InstanceStatus status, const char *category,
                const char *message);
    /* count * size bytes set to zero, or NULL. */
    void *(*allocate)(const Instance *instance, size_t count, size_t size);
    void (*release)(const Instance *instance, void *pointer);
    FmiNames names;
} InstanceHost;

struct Instance {
    ModelData model;
    const InstanceHost *host;
    InstanceType type;
    char *instance_name;
    bool logging_on;
    bool event_mode_used;   /* FMI 3.0 Co-Simulation: Event Mode after initialisation */
    InstanceState state;
    double time;
    double step_size;       /* integrator proposal carried between doSteps */
};

/* --- Logging and checks; on a failed check the instance is in S_ERROR ----------------- */

/* Errors always reach the logger; other messages only with debug logging on. */
void instance_log(const Instance *instance, InstanceStatus status, const char *category,
                  const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* Enter S_ERROR and log "<function>: <message>"; STATUS_ERROR (also for instance NULL). */
InstanceStatus instance_fail(Instance *instance, const char *function, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Is the call allowed in the current state (one of the states bits)? NULL: false. */
bool instance_allowed(Instance *instance, const char *function, int states);
/* Is the instance of one of the types bits? */
bool instance_require_type(Instance *instance, const char *function, int types);
/* pointer may be NULL only if count is 0; argument is its name for the message. */
bool instance_require_pointer(Instance *instance, const char *function, const void *pointer,
                              size_t count, const char *argument);

/* --- Creation, logging, state machine -------------------------------------------------- */

/*
 * Check instantiation arguments before an instance exists: a non-empty name and the
 * GUID / instantiation token (token_name says which) of this FMU. On failure write
 * "<function>: ..." into message and return false.
 */
bool instance_check_instantiation(const char *function, const char *token_name,
                                  const char *instance_name, const char *token,
                                  char *message, size_t message_size);

/*
 * Initialise *instance (zeroed memory, allocated by the glue): copy the name with the
 * host's allocator, set the model to its defaults, state S_INSTANTIATED at time 0.
 * False if the name cannot be allocated.
 */
bool instance_init(Instance *instance, const InstanceHost *host, const char *instance_name,
                   InstanceType type, bool logging_on, bool event_mode_used);
/* Release what instance_init allocated (the glue frees the instance itself). */
void instance_destroy(Instance *instance);

/* Only the categories of modelDescription.xml (logEvents, logStatusError) are accepted. */
InstanceStatus instance_set_debug_logging(Instance *instance, const char *function, bool logging_on,
                                          size_t n_categories, const char *const categories[]);

/*
 * Experiment set-up (in S_INSTANTIATED): startTime finite, stopTime (if defined) not
 * before it. The tolerance of the experiment is not taken: the integrator's is the
 * parameter rk_tolerance.
 */
InstanceStatus instance_setup_experiment(Instance *instance, const char *function, double start_time,
                                         bool stop_time_defined, double stop_time);

/* Move to to_state if the state is one of from_states and the type one of types. */
InstanceStatus instance_enter_state(Instance *instance, const char *function, int from_states,
                                    int types, InstanceState to_state);

/*
 * End initialisation: the state (its start values, as set before) must be finite
 * with finite derivatives. Then Co-Simulation goes to S_STEP (S_EVENT if Event Mode
 * is used), Model Exchange to S_EVENT.
 */
InstanceStatus instance_exit_initialization(Instance *instance, const char *function);

/* Back to S_INSTANTIATED with the model's defaults at time 0. */
InstanceStatus instance_reset(Instance *instance, const char *function);

/* --- Values by value reference --------------------------------------------------------- */

/*
 * Common checks of a get/set call over arrays: allowed in states, n_values equal to
 * n_value_references (all variables are scalars), no NULL array with a non-zero count.
 */
bool instance_begin_value_access(Instance *instance, const char *function, int states,
                                 const unsigned int value_references[], size_t n_value_references,
                                 const void *values, size_t n_values);

/* Float64 (FMI 2.0: Real) values, time included; with the begin checks. */
InstanceStatus instance_get_float64(Instance *instance, const char *function,
                                    const unsigned int value_references[], size_t n_value_references,
                                    double values[], size_t n_values);
/* Each value is checked (model_check_float64) before it is stored; stops at the first bad one. */
InstanceStatus instance_set_float64(Instance *instance, const char *function,
                                    const unsigned int value_references[], size_t n_value_references,
                                    const double values[], size_t n_values);

/* One Boolean (after instance_begin_value_access): the FMI Boolean types differ. */
InstanceStatus instance_get_boolean(Instance *instance, const char *function, unsigned int value_reference,
                                    bool *value);
InstanceStatus instance_set_boolean(Instance *instance, const char *function, unsigned int value_reference,
                                    bool value);

/* A type the model has no variable of: allowed in states, and an error for any value reference. */
InstanceStatus instance_no_variables(Instance *instance, const char *function, int states,
                                     const char *type_name, const unsigned int value_references[],
                                     size_t n_value_references);

/* --- FMU state (serialisation is not supported) ---------------------------------------- */

/* Save into *fmu_state, allocating it if *fmu_state is NULL. */
InstanceStatus instance_get_fmu_state(Instance *instance, const char *function, void **fmu_state);
InstanceStatus instance_set_fmu_state(Instance *instance, const char *function, const void *fmu_state);
InstanceStatus instance_free_fmu_state(Instance *instance, const char *function, void **fmu_state);

/* --- Model Exchange -------------------------------------------------------------------- */

InstanceStatus instance_set_time(Instance *instance, const char *function, double time);
/* Checks the pointers of CompletedIntegratorStep; no events, so the glue answers false. */
InstanceStatus instance_completed_integrator_step(Instance *instance, const char *function,
                                                  const void *enter_event_mode,
                                                  const void *terminate_simulation);
/* Rejects a non-finite state, naming it. */
InstanceStatus instance_set_continuous_states(Instance *instance, const char *function,
                                              const double states[], size_t n_states);
InstanceStatus instance_get_continuous_states(Instance *instance, const char *function,
                                              double states[], size_t n_states);
/* Rejects a non-finite state or derivative, naming it. */
InstanceStatus instance_get_derivatives(Instance *instance, const char *function,
                                        double derivatives[], size_t n_states);
InstanceStatus instance_get_nominals(Instance *instance, const char *function,
                                     double nominals[], size_t n_states);
/* The model has no event indicators: n_event_indicators must be 0. */
InstanceStatus instance_get_event_indicators(Instance *instance, const char *function,
                                             size_t n_event_indicators);

/* --- Co-Simulation --------------------------------------------------------------------- */

/* Is a doStep allowed now (S_STEP, Co-Simulation)? */
bool instance_can_step(Instance *instance, const char *function);

/*
 * Integrate from current_communication_point (within 1e-9 relative of the FMU's time:
 * masters compute t0 + k h) over step_size > 0; on success the time is the step's end.
 */
InstanceStatus instance_do_step(Instance *instance, const char *function,
                                double current_communication_point, double step_size);

#endif /* CARTPENDULUM_INSTANCE_H */
