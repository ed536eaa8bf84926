/* See cfmu.h. */
#include "cfmu.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

static void log_formatted(const CfmuInstance *instance, CfmuStatus status, const char *category, const char *format,
                          va_list args)
{
    if (instance == NULL || instance->log == NULL) {
        return;
    }
    if (status != CFMU_ERROR && !instance->logging_on) {
        return;
    }
    char buffer[1024];
    vsnprintf(buffer, sizeof buffer, format, args);
    instance->log(instance, status, category, buffer);
}

void cfmu_log(const CfmuInstance *instance, CfmuStatus status, const char *category, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    log_formatted(instance, status, category, format, args);
    va_end(args);
}

CfmuStatus cfmu_fail(CfmuInstance *instance, const char *function, const char *format, ...)
{
    if (instance == NULL) {
        return CFMU_ERROR;
    }
    char buffer[900];
    va_list args;
    va_start(args, format);
    vsnprintf(buffer, sizeof buffer, format, args);
    va_end(args);
    instance->state = CFMU_ERROR_STATE;
    cfmu_log(instance, CFMU_ERROR, "logStatusError", "%s: %s", function, buffer);
    return CFMU_ERROR;
}

static const char *state_name(const CfmuInstance *instance)
{
    switch (instance->state) {
    case CFMU_INSTANTIATED:
        return "Instantiated";
    case CFMU_INITIALIZATION:
        return "InitializationMode";
    case CFMU_STEP:
        return instance->step_state;
    case CFMU_TERMINATED:
        return "Terminated";
    case CFMU_ERROR_STATE:
        return "Error";
    case CFMU_EVENT:
        return "EventMode";
    default:
        return "unknown";
    }
}

bool cfmu_allowed(CfmuInstance *instance, const char *function, int states)
{
    if (instance == NULL) {
        return false;
    }
    if (!((int)instance->state & states)) {
        cfmu_fail(instance, function, "not allowed in state %s", state_name(instance));
        return false;
    }
    return true;
}

bool cfmu_require_pointer(CfmuInstance *instance, const char *function, const void *pointer, size_t count,
                          const char *argument)
{
    if (count > 0 && pointer == NULL) {
        cfmu_fail(instance, function, "argument %s is NULL but %zu values were requested", argument, count);
        return false;
    }
    return true;
}

bool cfmu_check_instantiation(const char *function, const char *token_name, const char *instance_name,
                              const char *token, char *message, size_t message_size)
{
    if (instance_name == NULL || instance_name[0] == '\0') {
        snprintf(message, message_size, "%s: instanceName must be a non-empty string", function);
        return false;
    }
    if (token == NULL || strcmp(token, CFMU_GUID) != 0) {
        snprintf(message, message_size, "%s: %s \"%s\" does not match this FMU's \"%s\"", function, token_name,
                 token ? token : "(null)", CFMU_GUID);
        return false;
    }
    return true;
}

static void clear_run(CfmuInstance *instance)
{
    for (int j = 0; j < 4; j++) {
        instance->y[j] = 0.0;
        instance->zr[j] = 0.0; /* z_r(t0) = 0, as cosim's reference model starts */
    }
    memset(instance->state_vec, 0, sizeof instance->state_vec);
    memset(instance->trial, 0, sizeof instance->trial);
    memset(instance->sig, 0, sizeof instance->sig);
    instance->u = 0.0;
    instance->k = 0;
    instance->dirty = true;
    instance->evaluated_k = -1;
}

void cfmu_init(CfmuInstance *instance, CfmuLogFn log, const char *name, const char *step_state, bool logging_on)
{
    instance->log = log;
    instance->name = name;
    instance->step_state = step_state;
    instance->logging_on = logging_on;
    instance->state = CFMU_INSTANTIATED;
    clear_run(instance);
}

CfmuStatus cfmu_set_debug_logging(CfmuInstance *instance, const char *function, bool logging_on,
                                  size_t n_categories, const char *const categories[])
{
    if (!cfmu_allowed(instance, function, CFMU_ANY_ALIVE) ||
        !cfmu_require_pointer(instance, function, categories, n_categories, "categories")) {
        return CFMU_ERROR;
    }
    for (size_t i = 0; i < n_categories; i++) {
        if (categories[i] == NULL ||
            (strcmp(categories[i], "logEvents") != 0 && strcmp(categories[i], "logStatusError") != 0)) {
            return cfmu_fail(instance, function, "unknown log category \"%s\"",
                             categories[i] ? categories[i] : "(null)");
        }
    }
    instance->logging_on = logging_on;
    return CFMU_OK;
}

/* Within 1e-9 relative (at least 1e-9 s): masters count time in nanoseconds or add steps. */
static bool on_grid(double time, double expected)
{
    return fabs(time - expected) <= 1e-9 * fmax(1.0, fabs(expected));
}

CfmuStatus cfmu_setup_experiment(CfmuInstance *instance, const char *function, double start_time,
                                 bool stop_time_defined, double stop_time)
{
    if (!cfmu_allowed(instance, function, CFMU_INSTANTIATED)) {
        return CFMU_ERROR;
    }
    if (!isfinite(start_time) || !on_grid(start_time, CFMU_T0)) {
        return cfmu_fail(instance, function,
                         "startTime = %.17g s, but this controller's grid starts at t0 = %.17g s (its reference "
                         "model and time t_k = t0 + k h are designed from there; export it again for another start)",
                         start_time, CFMU_T0);
    }
    if (stop_time_defined && !(stop_time >= start_time)) {
        return cfmu_fail(instance, function, "stopTime = %.17g s is before startTime = %.17g s", stop_time,
                         start_time);
    }
    return CFMU_OK;
}

CfmuStatus cfmu_enter_state(CfmuInstance *instance, const char *function, int from_states, CfmuState to_state)
{
    if (!cfmu_allowed(instance, function, from_states)) {
        return CFMU_ERROR;
    }
    instance->state = to_state;
    return CFMU_OK;
}

CfmuStatus cfmu_exit_initialization(CfmuInstance *instance, const char *function)
{
    if (!cfmu_allowed(instance, function, CFMU_INITIALIZATION)) {
        return CFMU_ERROR;
    }
    instance->state = CFMU_STEP;
    instance->dirty = true;
    return CFMU_OK;
}

CfmuStatus cfmu_reset(CfmuInstance *instance, const char *function)
{
    if (!cfmu_allowed(instance, function, CFMU_ANY_ALIVE)) {
        return CFMU_ERROR;
    }
    instance->state = CFMU_INSTANTIATED;
    clear_run(instance);
    return CFMU_OK;
}

double cfmu_time(const CfmuInstance *instance) { return CFMU_T0 + (double)instance->k * CFMU_STEP_SIZE; }

bool cfmu_begin_value_access(CfmuInstance *instance, const char *function, int states,
                             const unsigned int value_references[], size_t n_value_references, const void *values,
                             size_t n_values)
{
    if (!cfmu_allowed(instance, function, states) ||
        !cfmu_require_pointer(instance, function, value_references, n_value_references, "valueReferences") ||
        !cfmu_require_pointer(instance, function, values, n_values, "values")) {
        return false;
    }
    if (n_values != n_value_references) {
        cfmu_fail(instance, function, "%zu values for %zu value references; every variable is a scalar", n_values,
                  n_value_references);
        return false;
    }
    return true;
}

/* r(t) of the reference model (no controller of the core uses it; passed as in cosim). */
static double reference_input(double t)
{
    double r = cfmu_r_offset;
    const int m = (int)cfmu_reference_par[CC_REFERENCE_P_N_TERMS];
    for (int i = 0; i < m; i++) {
        const double arg = cfmu_reference_par[CC_REFERENCE_P_OMEGA + i] * t;
        r += cfmu_r_sin[i] * sin(arg) + cfmu_r_cos[i] * cos(arg);
    }
    return r;
}

/* The name of an output by value reference, for messages. */
static const char *output_name(int index) { return index < 0 ? "u" : cfmu_signal_names[index]; }

/* The law at t_k with the inputs held now, on a copy of the committed state: u, sig,
 * trial. A non-finite u or signal is refused (the instance is then in the error state). */
static CfmuStatus evaluate(CfmuInstance *instance, const char *function)
{
    const double t = cfmu_time(instance);
    double e[4];
    for (int j = 0; j < 4; j++) {
        e[j] = instance->y[j] - instance->zr[j];
    }
    memcpy(instance->trial, instance->state_vec, sizeof instance->trial);
    if (instance->k == 0) {
        CFMU_CONTROLLER_RESET(cfmu_par, instance->trial, e, CFMU_T0, instance->sig);
    }
    instance->u = CFMU_CONTROLLER_STEP(cfmu_par, instance->trial, e, reference_input(t), instance->sig);
    instance->evaluated_k = instance->k;
    instance->dirty = false;
    for (int i = -1; i < CFMU_N_SIGNALS; i++) {
        const double value = i < 0 ? instance->u : instance->sig[i];
        if (!isfinite(value)) {
            instance->evaluated_k = -1;
            return cfmu_fail(instance, function,
                             "the output %s = %g is not finite at t = %.17g s (k = %lld) for the inputs d = %.17g, "
                             "theta = %.17g, d_dot = %.17g, theta_dot = %.17g; refused",
                             output_name(i), value, t, (long long)instance->k, instance->y[0], instance->y[1],
                             instance->y[2], instance->y[3]);
        }
    }
    return CFMU_OK;
}

/* The outputs a read gives: evaluated afresh only when inputs were set since the last
 * evaluation; otherwise the outputs held (u_k after doStep(t_k), until inputs are set). */
static CfmuStatus read_outputs(CfmuInstance *instance, const char *function)
{
    return instance->dirty ? evaluate(instance, function) : CFMU_OK;
}

CfmuStatus cfmu_get_float64(CfmuInstance *instance, const char *function, const unsigned int value_references[],
                            size_t n_value_references, double values[], size_t n_values)
{
    if (!cfmu_begin_value_access(instance, function, CFMU_GETTER_STATES, value_references, n_value_references,
                                 values, n_values)) {
        return CFMU_ERROR;
    }
    for (size_t i = 0; i < n_value_references; i++) {
        const unsigned int vr = value_references[i];
        if (vr < 4u) {
            values[i] = instance->y[vr];
        } else if (vr == CFMU_VR_H) {
            values[i] = CFMU_STEP_SIZE;
        } else if (vr == CFMU_VR_TIME && FMI_VERSION == 3) {
            values[i] = cfmu_time(instance);
        } else if (vr == CFMU_VR_U || (vr >= CFMU_VR_SIGNAL0 && vr < CFMU_VR_SIGNAL0 + (unsigned)CFMU_N_SIGNALS)) {
            if (instance->state == CFMU_ERROR_STATE || instance->state == CFMU_TERMINATED) {
                /* no new evaluation there: the last finite outputs (0 before any) */
            } else if (read_outputs(instance, function) != CFMU_OK) {
                return CFMU_ERROR;
            }
            values[i] = vr == CFMU_VR_U ? instance->u : instance->sig[vr - CFMU_VR_SIGNAL0];
            if (!isfinite(values[i])) {
                values[i] = 0.0;
                return cfmu_fail(instance, function, "the output %s is not finite at t = %.17g s",
                                 vr == CFMU_VR_U ? "u" : cfmu_signal_names[vr - CFMU_VR_SIGNAL0],
                                 cfmu_time(instance));
            }
        } else {
            return cfmu_fail(instance, function, "no Float64 variable has value reference %u", vr);
        }
    }
    return CFMU_OK;
}

static const char *const INPUT_NAMES[4] = {"d", "theta", "d_dot", "theta_dot"};

CfmuStatus cfmu_set_float64(CfmuInstance *instance, const char *function, const unsigned int value_references[],
                            size_t n_value_references, const double values[], size_t n_values)
{
    if (!cfmu_begin_value_access(instance, function, CFMU_SETTER_STATES, value_references, n_value_references,
                                 values, n_values)) {
        return CFMU_ERROR;
    }
    for (size_t i = 0; i < n_value_references; i++) {
        const unsigned int vr = value_references[i];
        const double value = values[i];
        if (vr < 4u) {
            if (!isfinite(value)) {
                return cfmu_fail(instance, function,
                                 "input %s = %g at t = %.17g s is not finite; refused (the controller keeps "
                                 "its last finite inputs)",
                                 INPUT_NAMES[vr], value, cfmu_time(instance));
            }
            instance->y[vr] = value;
            instance->dirty = true; /* any set, even of the same value, is a new point's input */
        } else if (vr == CFMU_VR_H) {
            if (instance->state != CFMU_INSTANTIATED && instance->state != CFMU_INITIALIZATION) {
                return cfmu_fail(instance, function, "parameter h is fixed: set it before initialisation ends");
            }
            if (value != CFMU_STEP_SIZE) {
                return cfmu_fail(instance, function,
                                 "parameter h = %.17g s refused: this controller was designed and discretised for "
                                 "h = %.17g s; export it again for another step",
                                 value, CFMU_STEP_SIZE);
            }
        } else if (vr == CFMU_VR_U || (vr >= CFMU_VR_SIGNAL0 && vr < CFMU_VR_SIGNAL0 + (unsigned)CFMU_N_SIGNALS) ||
                   (vr == CFMU_VR_TIME && FMI_VERSION == 3)) {
            return cfmu_fail(instance, function, "value reference %u is not an input or a parameter; it cannot be set",
                             vr);
        } else {
            return cfmu_fail(instance, function, "no Float64 variable has value reference %u", vr);
        }
    }
    return CFMU_OK;
}

CfmuStatus cfmu_no_variables(CfmuInstance *instance, const char *function, int states, const char *type_name,
                             const unsigned int value_references[], size_t n_value_references)
{
    if (!cfmu_allowed(instance, function, states) ||
        !cfmu_require_pointer(instance, function, value_references, n_value_references, "valueReferences")) {
        return CFMU_ERROR;
    }
    if (n_value_references > 0) {
        return cfmu_fail(instance, function, "no %s variable has value reference %u", type_name, value_references[0]);
    }
    return CFMU_OK;
}

CfmuStatus cfmu_do_step(CfmuInstance *instance, const char *function, double current_communication_point,
                        double step_size, double *end_time)
{
    if (!cfmu_allowed(instance, function, CFMU_STEP)) {
        return CFMU_ERROR;
    }
    const double expected = cfmu_time(instance);
    if (end_time != NULL) {
        *end_time = expected;
    }
    if (!(fabs(step_size - CFMU_STEP_SIZE) <= 1e-9 * CFMU_STEP_SIZE)) {
        return cfmu_fail(instance, function,
                         "communication step %.17g s refused at t = %.17g s: this controller was designed and "
                         "discretised for the fixed step h = %.17g s (export it again for another step)",
                         step_size, current_communication_point, CFMU_STEP_SIZE);
    }
    if (!on_grid(current_communication_point, expected)) {
        return cfmu_fail(instance, function,
                         "current time %.17g s refused: expected t_%lld = %.17g s (t0 = %.17g s, h = %.17g s); the "
                         "controller steps once per communication point, in order",
                         current_communication_point, (long long)instance->k, expected, CFMU_T0, CFMU_STEP_SIZE);
    }
    /* the evaluation of a read at t_k is reused; inputs held over the last doStep (none set
     * since) are this point's inputs */
    if ((instance->dirty || instance->evaluated_k != instance->k) && evaluate(instance, function) != CFMU_OK) {
        return CFMU_ERROR;
    }
    /* commit u_k: the state advanced past t_k, z_r to t_(k+1) */
    memcpy(instance->state_vec, instance->trial, sizeof instance->state_vec);
    cc_reference_step(cfmu_reference_par, instance->zr, expected, instance->zr);
    instance->k += 1;
    instance->evaluated_k = -1;
    instance->dirty = false; /* the outputs stay u_k until inputs are set */
    if (end_time != NULL) {
        *end_time = cfmu_time(instance);
    }
    return CFMU_OK;
}
