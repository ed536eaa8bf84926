/* See instance.h. */
#include "instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "stepper.h"

/* What fmi*GetFMUState saves. */
typedef struct {
    ModelData model;
    InstanceState state;
    double time;
    double step_size;
} SavedState;

static void log_formatted(const Instance *instance, InstanceStatus status, const char *category,
                          const char *format, va_list args) {
    if (instance == NULL) return;
    if (status != STATUS_ERROR && !instance->logging_on) return;
    char buffer[1024];
    vsnprintf(buffer, sizeof buffer, format, args);
    instance->host->log(instance, status, category, buffer);
}

void instance_log(const Instance *instance, InstanceStatus status, const char *category,
                  const char *format, ...) {
    va_list args;
    va_start(args, format);
    log_formatted(instance, status, category, format, args);
    va_end(args);
}

InstanceStatus instance_fail(Instance *instance, const char *function, const char *format, ...) {
    if (instance == NULL) return STATUS_ERROR;
    char buffer[900];
    va_list args;
    va_start(args, format);
    vsnprintf(buffer, sizeof buffer, format, args);
    va_end(args);
    instance->state = S_ERROR;
    instance_log(instance, STATUS_ERROR, "logStatusError", "%s: %s", function, buffer);
    return STATUS_ERROR;
}

static const char *state_name(const Instance *instance) {
    switch (instance->state) {
    case S_INSTANTIATED: return "Instantiated";
    case S_INITIALIZATION: return "InitializationMode";
    case S_EVENT: return "EventMode";
    case S_CONTINUOUS_TIME: return "ContinuousTimeMode";
    case S_STEP: return instance->host->names.step_state;
    case S_TERMINATED: return "Terminated";
    case S_ERROR: return "Error";
    default: return "unknown";
    }
}

bool instance_allowed(Instance *instance, const char *function, int states) {
    if (instance == NULL) return false;
    if (!(instance->state & states)) {
        instance_fail(instance, function, "not allowed in state %s", state_name(instance));
        return false;
    }
    return true;
}

bool instance_require_type(Instance *instance, const char *function, int types) {
    if (!(instance->type & types)) {
        instance_fail(instance, function, "only available for %s instances",
                      types == TYPE_CO_SIMULATION ? "Co-Simulation" : "Model Exchange");
        return false;
    }
    return true;
}

bool instance_require_pointer(Instance *instance, const char *function, const void *pointer,
                              size_t count, const char *argument) {
    if (count > 0 && pointer == NULL) {
        instance_fail(instance, function, "argument %s is NULL but %zu values were requested",
                      argument, count);
        return false;
    }
    return true;
}

/* An array of the model's continuous states or derivatives: exactly N_STATES entries. */
static bool require_state_array(Instance *instance, const char *function, const void *array,
                                size_t n_states, const char *argument) {
    if (n_states != N_STATES) {
        instance_fail(instance, function, "%s = %zu, expected %d", instance->host->names.n_states,
                      n_states, N_STATES);
        return false;
    }
    return instance_require_pointer(instance, function, array, n_states, argument);
}

/* -------------------------------------------------------------------------------------- */
/* Creation, logging, state machine                                                        */

bool instance_check_instantiation(const char *function, const char *token_name,
                                  const char *instance_name, const char *token,
                                  char *message, size_t message_size) {
    if (instance_name == NULL || instance_name[0] == '\0') {
        snprintf(message, message_size, "%s: instanceName must be a non-empty string", function);
        return false;
    }
    if (token == NULL || strcmp(token, MODEL_GUID) != 0) {
        snprintf(message, message_size, "%s: %s \"%s\" does not match this FMU's \"%s\"", function,
                 token_name, token ? token : "(null)", MODEL_GUID);
        return false;
    }
    return true;
}

bool instance_init(Instance *instance, const InstanceHost *host, const char *instance_name,
                   InstanceType type, bool logging_on, bool event_mode_used) {
    instance->host = host;
    const size_t length = strlen(instance_name);
    instance->instance_name = (char *)host->allocate(instance, length + 1, 1);
    if (instance->instance_name == NULL) return false;
    memcpy(instance->instance_name, instance_name, length + 1);
    instance->type = type;
    instance->logging_on = logging_on;
    instance->event_mode_used = event_mode_used;
    instance->state = S_INSTANTIATED;
    instance->time = 0.0;
    instance->step_size = 0.0;
    model_set_defaults(&instance->model);
    return true;
}

void instance_destroy(Instance *instance) {
    instance->host->release(instance, instance->instance_name);
    instance->instance_name = NULL;
}

InstanceStatus instance_set_debug_logging(Instance *instance, const char *function, bool logging_on,
                                          size_t n_categories, const char *const categories[]) {
    if (!instance_allowed(instance, function, S_ANY_ALIVE) ||
        !instance_require_pointer(instance, function, categories, n_categories, "categories")) {
        return STATUS_ERROR;
    }
    for (size_t i = 0; i < n_categories; i++) {
        if (categories[i] == NULL || (strcmp(categories[i], "logEvents") != 0 &&
                                      strcmp(categories[i], "logStatusError") != 0)) {
            return instance_fail(instance, function, "unknown log category \"%s\"",
                                 categories[i] ? categories[i] : "(null)");
        }
    }
    instance->logging_on = logging_on;
    return STATUS_OK;
}

InstanceStatus instance_setup_experiment(Instance *instance, const char *function, double start_time,
                                         bool stop_time_defined, double stop_time) {
    if (!instance_allowed(instance, function, S_INSTANTIATED)) return STATUS_ERROR;
    if (!isfinite(start_time)) {
        return instance_fail(instance, function, "startTime = %g is not finite", start_time);
    }
    if (stop_time_defined && !(stop_time >= start_time)) {
        return instance_fail(instance, function, "stopTime = %g is before startTime = %g",
                             stop_time, start_time);
    }
    instance->time = start_time;
    return STATUS_OK;
}

InstanceStatus instance_enter_state(Instance *instance, const char *function, int from_states,
                                    int types, InstanceState to_state) {
    if (!instance_allowed(instance, function, from_states) ||
        !instance_require_type(instance, function, types)) {
        return STATUS_ERROR;
    }
    instance->state = to_state;
    return STATUS_OK;
}

InstanceStatus instance_exit_initialization(Instance *instance, const char *function) {
    char message[600];
    if (!instance_allowed(instance, function, S_INITIALIZATION)) return STATUS_ERROR;
    if (!stepper_check_state(&instance->model, instance->time, message, sizeof message)) {
        return instance_fail(instance, function, "%s", message);
    }
    instance->step_size = 0.0;
    if (instance->type == TYPE_CO_SIMULATION && !instance->event_mode_used) {
        instance->state = S_STEP;
    } else {
        instance->state = S_EVENT;
    }
    return STATUS_OK;
}

InstanceStatus instance_reset(Instance *instance, const char *function) {
    if (!instance_allowed(instance, function, S_ANY_ALIVE)) return STATUS_ERROR;
    model_set_defaults(&instance->model);
    instance->state = S_INSTANTIATED;
    instance->time = 0.0;
    instance->step_size = 0.0;
    return STATUS_OK;
}

/* -------------------------------------------------------------------------------------- */
/* Values by value reference                                                               */

bool instance_begin_value_access(Instance *instance, const char *function, int states,
                                 const unsigned int value_references[], size_t n_value_references,
                                 const void *values, size_t n_values) {
    if (!instance_allowed(instance, function, states)) return false;
    if (n_values != n_value_references) {
        instance_fail(instance, function, "nValues = %zu differs from nValueReferences = %zu; all "
                      "variables are scalars", n_values, n_value_references);
        return false;
    }
    const FmiNames *names = &instance->host->names;
    return instance_require_pointer(instance, function, value_references, n_value_references,
                                    names->value_references) &&
           instance_require_pointer(instance, function, values, n_values, names->values);
}

InstanceStatus instance_get_float64(Instance *instance, const char *function,
                                    const unsigned int value_references[], size_t n_value_references,
                                    double values[], size_t n_values) {
    if (!instance_begin_value_access(instance, function, GETTER_STATES, value_references,
                                     n_value_references, values, n_values)) {
        return STATUS_ERROR;
    }
    for (size_t i = 0; i < n_value_references; i++) {
        const unsigned int vr = value_references[i];
#ifdef VR_time /* FMI 3.0 declares the independent variable; FMI 2.0 does not */
        if (vr == VR_time) {
            values[i] = instance->time;
            continue;
        }
#endif
        if (model_get_float64(&instance->model, vr, &values[i]) != MODEL_OK) {
            return instance_fail(instance, function, "no %s variable has value reference %u",
                                 instance->host->names.float_type, vr);
        }
    }
    return STATUS_OK;
}

/*
 * A fixed parameter and the start value of a state (initial = "exact") may change only
 * before initialisation ends (FMI 2.0 Sec. 3.2.3, FMI 3.0 Sec. 2.4.7.4); an input at any
 * time. After that, Model Exchange sets the states through SetContinuousStates.
 */
static bool settable_now(Instance *instance, const char *function, unsigned int vr) {
    if (instance->state & (S_INSTANTIATED | S_INITIALIZATION)) return true;
    switch (model_variable_kind(vr)) {
    case KIND_PARAMETER:
        instance_fail(instance, function, "parameter %s (value reference %u) is fixed and cannot be "
                      "set after initialisation", model_variable_name(vr), vr);
        return false;
    case KIND_STATE:
        instance_fail(instance, function, "state %s (value reference %u) takes a start value only "
                      "before initialisation ends; afterwards it is computed by the model",
                      model_variable_name(vr), vr);
        return false;
    default:
        return true;
    }
}

InstanceStatus instance_set_float64(Instance *instance, const char *function,
                                    const unsigned int value_references[], size_t n_value_references,
                                    const double values[], size_t n_values) {
    char message[600];
    if (!instance_begin_value_access(instance, function, SETTER_STATES, value_references,
                                     n_value_references, values, n_values)) {
        return STATUS_ERROR;
    }
    for (size_t i = 0; i < n_value_references; i++) {
        const unsigned int vr = value_references[i];
        if (!settable_now(instance, function, vr)) return STATUS_ERROR;
        switch (model_set_float64(&instance->model, vr, values[i], message, sizeof message)) {
        case MODEL_OK:
            break;
        case MODEL_BAD_VALUE:
            return instance_fail(instance, function, "%s", message);
        case MODEL_NOT_SETTABLE:
            return instance_fail(instance, function, "variable %s (value reference %u) is computed "
                                 "by the model and cannot be set", model_variable_name(vr), vr);
        case MODEL_UNKNOWN_VR:
        default:
            return instance_fail(instance, function, "no %s variable has value reference %u",
                                 instance->host->names.float_type, vr);
        }
    }
    return STATUS_OK;
}

InstanceStatus instance_get_boolean(Instance *instance, const char *function, unsigned int value_reference,
                                    bool *value) {
    if (model_get_boolean(&instance->model, value_reference, value) != MODEL_OK) {
        return instance_fail(instance, function, "no Boolean variable has value reference %u",
                             value_reference);
    }
    return STATUS_OK;
}

InstanceStatus instance_set_boolean(Instance *instance, const char *function, unsigned int value_reference,
                                    bool value) {
    if (!settable_now(instance, function, value_reference)) return STATUS_ERROR;
    if (model_set_boolean(&instance->model, value_reference, value) != MODEL_OK) {
        return instance_fail(instance, function, "no Boolean variable has value reference %u",
                             value_reference);
    }
    return STATUS_OK;
}

InstanceStatus instance_no_variables(Instance *instance, const char *function, int states,
                                     const char *type_name, const unsigned int value_references[],
                                     size_t n_value_references) {
    if (!instance_allowed(instance, function, states)) return STATUS_ERROR;
    if (n_value_references > 0) {
        return instance_fail(instance, function, "no %s variable has value reference %u", type_name,
                             value_references ? value_references[0] : 0u);
    }
    return STATUS_OK;
}

/* -------------------------------------------------------------------------------------- */
/* FMU state                                                                               */

InstanceStatus instance_get_fmu_state(Instance *instance, const char *function, void **fmu_state) {
    if (!instance_allowed(instance, function, S_ANY_ALIVE & ~S_ERROR) ||
        !instance_require_pointer(instance, function, fmu_state, 1, instance->host->names.fmu_state)) {
        return STATUS_ERROR;
    }
    SavedState *saved = (SavedState *)*fmu_state;
    if (saved == NULL) {
        saved = (SavedState *)instance->host->allocate(instance, 1, sizeof(SavedState));
        if (saved == NULL) return instance_fail(instance, function, "out of memory");
    }
    saved->model = instance->model;
    saved->state = instance->state;
    saved->time = instance->time;
    saved->step_size = instance->step_size;
    *fmu_state = saved;
    return STATUS_OK;
}

InstanceStatus instance_set_fmu_state(Instance *instance, const char *function, const void *fmu_state) {
    if (!instance_allowed(instance, function, S_ANY_ALIVE & ~S_ERROR) ||
        !instance_require_pointer(instance, function, fmu_state, 1, instance->host->names.fmu_state)) {
        return STATUS_ERROR;
    }
    const SavedState *saved = (const SavedState *)fmu_state;
    instance->model = saved->model;
    instance->state = saved->state;
    instance->time = saved->time;
    instance->step_size = saved->step_size;
    return STATUS_OK;
}

InstanceStatus instance_free_fmu_state(Instance *instance, const char *function, void **fmu_state) {
    if (!instance_allowed(instance, function, S_ANY_ALIVE)) return STATUS_ERROR;
    if (fmu_state != NULL && *fmu_state != NULL) {
        instance->host->release(instance, *fmu_state);
        *fmu_state = NULL;
    }
    return STATUS_OK;
}

/* -------------------------------------------------------------------------------------- */
/* Model Exchange                                                                          */

InstanceStatus instance_set_time(Instance *instance, const char *function, double time) {
    if (!instance_allowed(instance, function, S_EVENT | S_CONTINUOUS_TIME)) return STATUS_ERROR;
    if (!isfinite(time)) return instance_fail(instance, function, "time = %g is not finite", time);
    instance->time = time;
    return STATUS_OK;
}

InstanceStatus instance_completed_integrator_step(Instance *instance, const char *function,
                                                  const void *enter_event_mode,
                                                  const void *terminate_simulation) {
    if (!instance_allowed(instance, function, S_CONTINUOUS_TIME) ||
        !instance_require_pointer(instance, function, enter_event_mode, 1, "enterEventMode") ||
        !instance_require_pointer(instance, function, terminate_simulation, 1, "terminateSimulation")) {
        return STATUS_ERROR;
    }
    return STATUS_OK;
}

InstanceStatus instance_set_continuous_states(Instance *instance, const char *function,
                                              const double states[], size_t n_states) {
    if (!instance_allowed(instance, function, S_CONTINUOUS_TIME) ||
        !require_state_array(instance, function, states, n_states, instance->host->names.states)) {
        return STATUS_ERROR;
    }
    const int bad = model_first_nonfinite(states, N_STATES);
    if (bad >= 0) {
        return instance_fail(instance, function, "state %s = %g is not finite at t = %.17g",
                             model_state_name(bad), states[bad], instance->time);
    }
    for (int i = 0; i < N_STATES; i++) instance->model.x[i] = states[i];
    return STATUS_OK;
}

InstanceStatus instance_get_continuous_states(Instance *instance, const char *function,
                                              double states[], size_t n_states) {
    if (!instance_allowed(instance, function, GETTER_STATES) ||
        !require_state_array(instance, function, states, n_states, instance->host->names.states)) {
        return STATUS_ERROR;
    }
    for (int i = 0; i < N_STATES; i++) states[i] = instance->model.x[i];
    return STATUS_OK;
}

InstanceStatus instance_get_derivatives(Instance *instance, const char *function,
                                        double derivatives[], size_t n_states) {
    char message[600];
    if (!instance_allowed(instance, function, GETTER_STATES) ||
        !require_state_array(instance, function, derivatives, n_states, "derivatives")) {
        return STATUS_ERROR;
    }
    if (!stepper_check_state(&instance->model, instance->time, message, sizeof message)) {
        return instance_fail(instance, function, "%s", message);
    }
    model_derivatives(&instance->model, instance->model.x, derivatives);
    return STATUS_OK;
}

InstanceStatus instance_get_nominals(Instance *instance, const char *function,
                                     double nominals[], size_t n_states) {
    if (!instance_allowed(instance, function, S_ANY_ALIVE) ||
        !require_state_array(instance, function, nominals, n_states, instance->host->names.nominals)) {
        return STATUS_ERROR;
    }
    for (int i = 0; i < N_STATES; i++) nominals[i] = 1.0;
    return STATUS_OK;
}

InstanceStatus instance_get_event_indicators(Instance *instance, const char *function,
                                             size_t n_event_indicators) {
    if (!instance_allowed(instance, function, GETTER_STATES)) return STATUS_ERROR;
    if (n_event_indicators != 0) {
        return instance_fail(instance, function, "%s = %zu, expected 0",
                             instance->host->names.n_event_indicators, n_event_indicators);
    }
    return STATUS_OK;
}

/* -------------------------------------------------------------------------------------- */
/* Co-Simulation                                                                           */

bool instance_can_step(Instance *instance, const char *function) {
    return instance_allowed(instance, function, S_STEP) &&
           instance_require_type(instance, function, TYPE_CO_SIMULATION);
}

InstanceStatus instance_do_step(Instance *instance, const char *function,
                                double current_communication_point, double step_size) {
    char message[600];
    if (!instance_can_step(instance, function)) return STATUS_ERROR;
    if (!(step_size > 0.0) || !isfinite(step_size)) {
        return instance_fail(instance, function, "communicationStepSize = %g must be positive and finite",
                             step_size);
    }
    /* Masters compute t_k = t0 + k h, which differs from a running sum by rounding. */
    const double slack = 1e-9 * fmax(1.0, fabs(instance->time));
    if (!isfinite(current_communication_point) ||
        fabs(current_communication_point - instance->time) > slack) {
        return instance_fail(instance, function, "currentCommunicationPoint = %.17g differs from the "
                             "FMU's time %.17g", current_communication_point, instance->time);
    }
    if (!stepper_advance(&instance->model, current_communication_point, step_size,
                         &instance->step_size, message, sizeof message)) {
        return instance_fail(instance, function, "%s", message);
    }
    instance->time = current_communication_point + step_size;
    return STATUS_OK;
}
