/*
 * FMI 2.0 glue for CartPendulum (Co-Simulation and Model Exchange in one binary):
 * API entry points, the call-sequence state machine, argument checks and logging.
 * The physics is in model.c, the Co-Simulation integrator in stepper.c / dopri5.c.
 */
#include "config.h"

#if FMI_VERSION != 2
#error "fmi2Functions.c is the FMI 2.0 glue; config.h says another FMI version"
#endif

#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"
#include "stepper.h"

/* Call-sequence states of FMI 2.0 (Sec. 3.2.3 and 4.2.4 of the standard). */
typedef enum {
    S_INSTANTIATED = 1 << 0,
    S_INITIALIZATION = 1 << 1,
    S_STEP_COMPLETE = 1 << 2,     /* Co-Simulation */
    S_EVENT = 1 << 3,             /* Model Exchange */
    S_CONTINUOUS_TIME = 1 << 4,   /* Model Exchange */
    S_TERMINATED = 1 << 5,
    S_ERROR = 1 << 6
} ModelState;

#define S_RUNNING (S_STEP_COMPLETE | S_EVENT | S_CONTINUOUS_TIME)
#define S_ANY_ALIVE (S_INSTANTIATED | S_INITIALIZATION | S_RUNNING | S_TERMINATED | S_ERROR)

typedef struct {
    ModelData model;
    fmi2Type type;
    char *instance_name;
    fmi2CallbackFunctions callbacks;
    bool logging_on;
    ModelState state;
    double time;
    double step_size;   /* integrator proposal carried between doSteps */
} Instance;

typedef struct {
    ModelData model;
    ModelState state;
    double time;
    double step_size;
} SavedState;

static void log_message(const Instance *instance, fmi2Status status, const char *category,
                        const char *format, ...) {
    if (instance == NULL || instance->callbacks.logger == NULL) {
        return;
    }
    /* Errors are always reported; everything else only with debug logging on. */
    if (status < fmi2Error && !instance->logging_on) {
        return;
    }
    char buffer[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(buffer, sizeof buffer, format, args);
    va_end(args);
    /* Pre-formatted, without variadic arguments: importers such as fmpy show the message
       string as is. Our messages contain no '%', so a printf-style logger shows it unchanged. */
    instance->callbacks.logger(instance->callbacks.componentEnvironment, instance->instance_name,
                               status, category, buffer);
}

static fmi2Status fail(Instance *instance, const char *function, const char *format, ...) {
    if (instance == NULL) return fmi2Error;
    char buffer[900];
    va_list args;
    va_start(args, format);
    vsnprintf(buffer, sizeof buffer, format, args);
    va_end(args);
    instance->state = S_ERROR;
    log_message(instance, fmi2Error, "logStatusError", "%s: %s", function, buffer);
    return fmi2Error;
}

static const char *state_name(ModelState state) {
    switch (state) {
    case S_INSTANTIATED: return "Instantiated";
    case S_INITIALIZATION: return "InitializationMode";
    case S_STEP_COMPLETE: return "StepComplete";
    case S_EVENT: return "EventMode";
    case S_CONTINUOUS_TIME: return "ContinuousTimeMode";
    case S_TERMINATED: return "Terminated";
    case S_ERROR: return "Error";
    default: return "unknown";
    }
}

/* Reject a call that the state machine does not allow in the current state. */
static bool allowed(Instance *instance, const char *function, int states) {
    if (instance == NULL) {
        return false;
    }
    if (!(instance->state & states)) {
        fail(instance, function, "not allowed in state %s", state_name(instance->state));
        return false;
    }
    return true;
}

static bool require_type(Instance *instance, const char *function, fmi2Type type) {
    if (instance->type != type) {
        fail(instance, function, "only available for %s instances",
             type == fmi2CoSimulation ? "Co-Simulation" : "Model Exchange");
        return false;
    }
    return true;
}

static bool require_pointer(Instance *instance, const char *function, const void *pointer,
                            size_t count, const char *argument) {
    if (count > 0 && pointer == NULL) {
        fail(instance, function, "argument %s is NULL but %zu values were requested", argument, count);
        return false;
    }
    return true;
}

/* -------------------------------------------------------------------------------------- */
/* Inquire version numbers and set debug logging                                           */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2SetDebugLogging", S_ANY_ALIVE)) return fmi2Error;
    if (!require_pointer(instance, "fmi2SetDebugLogging", categories, nCategories, "categories")) {
        return fmi2Error;
    }
    for (size_t i = 0; i < nCategories; i++) {
        if (categories[i] == NULL || (strcmp(categories[i], "logEvents") != 0 &&
                                      strcmp(categories[i], "logStatusError") != 0)) {
            return fail(instance, "fmi2SetDebugLogging", "unknown log category \"%s\"",
                        categories[i] ? categories[i] : "(null)");
        }
    }
    instance->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

/* -------------------------------------------------------------------------------------- */
/* Creation and destruction of instances                                                   */

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL;  /* no way to allocate or to report */
    }
    const char *name = instanceName ? instanceName : "(null)";
    char message[400] = "";
    if (instanceName == NULL || instanceName[0] == '\0') {
        snprintf(message, sizeof message, "fmi2Instantiate: instanceName must be a non-empty string");
    } else if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        snprintf(message, sizeof message, "fmi2Instantiate: GUID \"%s\" does not match this FMU's \"%s\"",
                 fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
    } else if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        snprintf(message, sizeof message, "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
    }
    if (message[0] != '\0') {
        if (functions->logger) {
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError", message);
        }
        return NULL;
    }
    Instance *instance = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (instance == NULL) return NULL;
    instance->instance_name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    if (instance->instance_name == NULL) {
        functions->freeMemory(instance);
        return NULL;
    }
    strcpy(instance->instance_name, instanceName);
    instance->callbacks = *functions;
    instance->type = fmuType;
    instance->logging_on = loggingOn != fmi2False;
    instance->state = S_INSTANTIATED;
    instance->time = 0.0;
    instance->step_size = 0.0;
    model_set_defaults(&instance->model);
    log_message(instance, fmi2OK, "logEvents", "fmi2Instantiate: %s instance \"%s\"",
                fmuType == fmi2CoSimulation ? "Co-Simulation" : "Model Exchange", instanceName);
    return instance;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *instance = (Instance *)c;
    if (instance == NULL) return;
    fmi2CallbackFreeMemory free_memory = instance->callbacks.freeMemory;
    free_memory(instance->instance_name);
    free_memory(instance);
}

/* -------------------------------------------------------------------------------------- */
/* Initialisation, termination, reset                                                      */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *instance = (Instance *)c;
    /* The integrator tolerance is the parameter rk_tolerance, not the experiment's. */
    (void)toleranceDefined;
    (void)tolerance;
    if (!allowed(instance, "fmi2SetupExperiment", S_INSTANTIATED)) return fmi2Error;
    if (!isfinite(startTime)) {
        return fail(instance, "fmi2SetupExperiment", "startTime = %g is not finite", startTime);
    }
    if (stopTimeDefined && !(stopTime >= startTime)) {
        return fail(instance, "fmi2SetupExperiment", "stopTime = %g is before startTime = %g",
                    stopTime, startTime);
    }
    instance->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2EnterInitializationMode", S_INSTANTIATED)) return fmi2Error;
    instance->state = S_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *instance = (Instance *)c;
    char message[600];
    if (!allowed(instance, "fmi2ExitInitializationMode", S_INITIALIZATION)) return fmi2Error;
    model_apply_initial_state(&instance->model);
    if (!stepper_check_state(&instance->model, instance->time, message, sizeof message)) {
        return fail(instance, "fmi2ExitInitializationMode", "%s", message);
    }
    instance->step_size = 0.0;
    instance->state = instance->type == fmi2CoSimulation ? S_STEP_COMPLETE : S_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2Terminate", S_RUNNING)) return fmi2Error;
    instance->state = S_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2Reset", S_ANY_ALIVE)) return fmi2Error;
    model_set_defaults(&instance->model);
    instance->state = S_INSTANTIATED;
    instance->time = 0.0;
    instance->step_size = 0.0;
    return fmi2OK;
}

/* -------------------------------------------------------------------------------------- */
/* Getting and setting variable values                                                     */

#define GETTER_STATES (S_INITIALIZATION | S_RUNNING | S_TERMINATED | S_ERROR)
#define SETTER_STATES (S_INSTANTIATED | S_INITIALIZATION | S_RUNNING)

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2GetReal", GETTER_STATES)) return fmi2Error;
    if (!require_pointer(instance, "fmi2GetReal", vr, nvr, "vr") ||
        !require_pointer(instance, "fmi2GetReal", value, nvr, "value")) {
        return fmi2Error;
    }
    if (instance->state == S_INITIALIZATION) {
        /* The outputs follow the initial-state parameters until initialisation ends. */
        model_apply_initial_state(&instance->model);
    }
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_time) {
            value[i] = instance->time;
        } else if (model_get_float64(&instance->model, vr[i], &value[i]) != MODEL_OK) {
            return fail(instance, "fmi2GetReal", "no Real variable has value reference %u", vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *instance = (Instance *)c;
    (void)value;
    if (!allowed(instance, "fmi2GetInteger", GETTER_STATES)) return fmi2Error;
    if (nvr > 0) {
        return fail(instance, "fmi2GetInteger", "no Integer variable has value reference %u", vr ? vr[0] : 0u);
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2GetBoolean", GETTER_STATES)) return fmi2Error;
    if (!require_pointer(instance, "fmi2GetBoolean", vr, nvr, "vr") ||
        !require_pointer(instance, "fmi2GetBoolean", value, nvr, "value")) {
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) {
        bool b;
        if (model_get_boolean(&instance->model, vr[i], &b) != MODEL_OK) {
            return fail(instance, "fmi2GetBoolean", "no Boolean variable has value reference %u", vr[i]);
        }
        value[i] = b ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *instance = (Instance *)c;
    (void)value;
    if (!allowed(instance, "fmi2GetString", GETTER_STATES)) return fmi2Error;
    if (nvr > 0) {
        return fail(instance, "fmi2GetString", "no String variable has value reference %u", vr ? vr[0] : 0u);
    }
    return fmi2OK;
}

/* A fixed parameter may change only before initialisation ends; an input at any time. */
static bool settable_now(Instance *instance, const char *function, fmi2ValueReference vr) {
    const VariableKind kind = model_variable_kind(vr);
    if (kind == KIND_PARAMETER && !(instance->state & (S_INSTANTIATED | S_INITIALIZATION))) {
        fail(instance, function, "parameter %s (value reference %u) is fixed and cannot be set "
             "after initialisation", model_variable_name(vr), vr);
        return false;
    }
    return true;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *instance = (Instance *)c;
    char message[600];
    if (!allowed(instance, "fmi2SetReal", SETTER_STATES)) return fmi2Error;
    if (!require_pointer(instance, "fmi2SetReal", vr, nvr, "vr") ||
        !require_pointer(instance, "fmi2SetReal", value, nvr, "value")) {
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) {
        if (!settable_now(instance, "fmi2SetReal", vr[i])) return fmi2Error;
        switch (model_set_float64(&instance->model, vr[i], value[i], message, sizeof message)) {
        case MODEL_OK:
            break;
        case MODEL_BAD_VALUE:
            return fail(instance, "fmi2SetReal", "%s", message);
        case MODEL_NOT_SETTABLE:
            return fail(instance, "fmi2SetReal", "variable %s (value reference %u) is computed by "
                        "the model and cannot be set", model_variable_name(vr[i]), vr[i]);
        case MODEL_UNKNOWN_VR:
        default:
            return fail(instance, "fmi2SetReal", "no Real variable has value reference %u", vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *instance = (Instance *)c;
    (void)value;
    if (!allowed(instance, "fmi2SetInteger", SETTER_STATES)) return fmi2Error;
    if (nvr > 0) {
        return fail(instance, "fmi2SetInteger", "no Integer variable has value reference %u", vr ? vr[0] : 0u);
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2SetBoolean", SETTER_STATES)) return fmi2Error;
    if (!require_pointer(instance, "fmi2SetBoolean", vr, nvr, "vr") ||
        !require_pointer(instance, "fmi2SetBoolean", value, nvr, "value")) {
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) {
        if (!settable_now(instance, "fmi2SetBoolean", vr[i])) return fmi2Error;
        if (model_set_boolean(&instance->model, vr[i], value[i] != fmi2False) != MODEL_OK) {
            return fail(instance, "fmi2SetBoolean", "no Boolean variable has value reference %u", vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *instance = (Instance *)c;
    (void)value;
    if (!allowed(instance, "fmi2SetString", SETTER_STATES)) return fmi2Error;
    if (nvr > 0) {
        return fail(instance, "fmi2SetString", "no String variable has value reference %u", vr ? vr[0] : 0u);
    }
    return fmi2OK;
}

/* -------------------------------------------------------------------------------------- */
/* FMU state: get, set, free (serialisation is not supported)                             */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2GetFMUstate", S_ANY_ALIVE & ~S_ERROR)) return fmi2Error;
    if (!require_pointer(instance, "fmi2GetFMUstate", FMUstate, 1, "FMUstate")) return fmi2Error;
    SavedState *saved = (SavedState *)*FMUstate;
    if (saved == NULL) {
        saved = (SavedState *)instance->callbacks.allocateMemory(1, sizeof(SavedState));
        if (saved == NULL) return fail(instance, "fmi2GetFMUstate", "out of memory");
    }
    saved->model = instance->model;
    saved->state = instance->state;
    saved->time = instance->time;
    saved->step_size = instance->step_size;
    *FMUstate = saved;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2SetFMUstate", S_ANY_ALIVE & ~S_ERROR)) return fmi2Error;
    if (!require_pointer(instance, "fmi2SetFMUstate", FMUstate, 1, "FMUstate")) return fmi2Error;
    const SavedState *saved = (const SavedState *)FMUstate;
    instance->model = saved->model;
    instance->state = saved->state;
    instance->time = saved->time;
    instance->step_size = saved->step_size;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2FreeFMUstate", S_ANY_ALIVE)) return fmi2Error;
    if (FMUstate != NULL && *FMUstate != NULL) {
        instance->callbacks.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    (void)size;
    return fail((Instance *)c, "fmi2SerializedFMUstateSize", "serialisation is not supported "
                "(canSerializeFMUstate = false)");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return fail((Instance *)c, "fmi2SerializeFMUstate", "serialisation is not supported "
                "(canSerializeFMUstate = false)");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return fail((Instance *)c, "fmi2DeSerializeFMUstate", "serialisation is not supported "
                "(canSerializeFMUstate = false)");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return fail((Instance *)c, "fmi2GetDirectionalDerivative", "directional derivatives are not "
                "provided (providesDirectionalDerivative = false)");
}

/* -------------------------------------------------------------------------------------- */
/* Model Exchange                                                                          */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2EnterEventMode", S_EVENT | S_CONTINUOUS_TIME)) return fmi2Error;
    if (!require_type(instance, "fmi2EnterEventMode", fmi2ModelExchange)) return fmi2Error;
    instance->state = S_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2NewDiscreteStates", S_EVENT)) return fmi2Error;
    if (!require_type(instance, "fmi2NewDiscreteStates", fmi2ModelExchange)) return fmi2Error;
    if (!require_pointer(instance, "fmi2NewDiscreteStates", eventInfo, 1, "eventInfo")) return fmi2Error;
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2EnterContinuousTimeMode", S_EVENT)) return fmi2Error;
    if (!require_type(instance, "fmi2EnterContinuousTimeMode", fmi2ModelExchange)) return fmi2Error;
    instance->state = S_CONTINUOUS_TIME;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    Instance *instance = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(instance, "fmi2CompletedIntegratorStep", S_CONTINUOUS_TIME)) return fmi2Error;
    if (!require_pointer(instance, "fmi2CompletedIntegratorStep", enterEventMode, 1, "enterEventMode") ||
        !require_pointer(instance, "fmi2CompletedIntegratorStep", terminateSimulation, 1, "terminateSimulation")) {
        return fmi2Error;
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2SetTime", S_EVENT | S_CONTINUOUS_TIME)) return fmi2Error;
    if (!isfinite(time)) return fail(instance, "fmi2SetTime", "time = %g is not finite", time);
    instance->time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2SetContinuousStates", S_CONTINUOUS_TIME)) return fmi2Error;
    if (nx != N_STATES) {
        return fail(instance, "fmi2SetContinuousStates", "nx = %zu, expected %d", nx, N_STATES);
    }
    if (!require_pointer(instance, "fmi2SetContinuousStates", x, nx, "x")) return fmi2Error;
    const int bad = model_first_nonfinite(x, N_STATES);
    if (bad >= 0) {
        return fail(instance, "fmi2SetContinuousStates", "state %s = %g is not finite at t = %.17g",
                    model_state_name(bad), x[bad], instance->time);
    }
    for (int i = 0; i < N_STATES; i++) instance->model.x[i] = x[i];
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    Instance *instance = (Instance *)c;
    char message[600];
    if (!allowed(instance, "fmi2GetDerivatives", GETTER_STATES)) return fmi2Error;
    if (nx != N_STATES) return fail(instance, "fmi2GetDerivatives", "nx = %zu, expected %d", nx, N_STATES);
    if (!require_pointer(instance, "fmi2GetDerivatives", derivatives, nx, "derivatives")) return fmi2Error;
    if (instance->state == S_INITIALIZATION) model_apply_initial_state(&instance->model);
    if (!stepper_check_state(&instance->model, instance->time, message, sizeof message)) {
        return fail(instance, "fmi2GetDerivatives", "%s", message);
    }
    model_derivatives(&instance->model, instance->model.x, derivatives);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    Instance *instance = (Instance *)c;
    (void)eventIndicators;
    if (!allowed(instance, "fmi2GetEventIndicators", GETTER_STATES)) return fmi2Error;
    if (ni != 0) return fail(instance, "fmi2GetEventIndicators", "ni = %zu, expected 0", ni);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2GetContinuousStates", GETTER_STATES)) return fmi2Error;
    if (nx != N_STATES) return fail(instance, "fmi2GetContinuousStates", "nx = %zu, expected %d", nx, N_STATES);
    if (!require_pointer(instance, "fmi2GetContinuousStates", x, nx, "x")) return fmi2Error;
    if (instance->state == S_INITIALIZATION) model_apply_initial_state(&instance->model);
    for (int i = 0; i < N_STATES; i++) x[i] = instance->model.x[i];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2GetNominalsOfContinuousStates", S_ANY_ALIVE)) return fmi2Error;
    if (nx != N_STATES) {
        return fail(instance, "fmi2GetNominalsOfContinuousStates", "nx = %zu, expected %d", nx, N_STATES);
    }
    if (!require_pointer(instance, "fmi2GetNominalsOfContinuousStates", x_nominal, nx, "x_nominal")) {
        return fmi2Error;
    }
    for (int i = 0; i < N_STATES; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

/* -------------------------------------------------------------------------------------- */
/* Co-Simulation                                                                           */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail((Instance *)c, "fmi2SetRealInputDerivatives", "inputs are held constant over a "
                "step (canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail((Instance *)c, "fmi2GetRealOutputDerivatives", "output derivatives are not "
                "provided (maxOutputDerivativeOrder = 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *instance = (Instance *)c;
    char message[600];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(instance, "fmi2DoStep", S_STEP_COMPLETE)) return fmi2Error;
    if (!require_type(instance, "fmi2DoStep", fmi2CoSimulation)) return fmi2Error;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        return fail(instance, "fmi2DoStep", "communicationStepSize = %g must be positive and finite",
                    communicationStepSize);
    }
    /* Masters compute t_k = t0 + k h, which differs from a running sum by rounding. */
    const double slack = 1e-9 * fmax(1.0, fabs(instance->time));
    if (!isfinite(currentCommunicationPoint) || fabs(currentCommunicationPoint - instance->time) > slack) {
        return fail(instance, "fmi2DoStep", "currentCommunicationPoint = %.17g differs from the "
                    "FMU's time %.17g", currentCommunicationPoint, instance->time);
    }
    if (!stepper_advance(&instance->model, currentCommunicationPoint, communicationStepSize,
                         &instance->step_size, message, sizeof message)) {
        return fail(instance, "fmi2DoStep", "%s", message);
    }
    instance->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return fail((Instance *)c, "fmi2CancelStep", "doStep always completes synchronously; "
                "there is no step to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return fail((Instance *)c, "fmi2GetStatus", "doStep never returns fmi2Pending; no status to query");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2GetRealStatus", S_ANY_ALIVE)) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) {
        return fail(instance, "fmi2GetRealStatus", "status kind %d is not a Real status", (int)s);
    }
    if (!require_pointer(instance, "fmi2GetRealStatus", value, 1, "value")) return fmi2Error;
    *value = instance->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return fail((Instance *)c, "fmi2GetIntegerStatus", "no Integer status is defined");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi2GetBooleanStatus", S_ANY_ALIVE)) return fmi2Error;
    if (s != fmi2Terminated) {
        return fail(instance, "fmi2GetBooleanStatus", "status kind %d is not a Boolean status", (int)s);
    }
    if (!require_pointer(instance, "fmi2GetBooleanStatus", value, 1, "value")) return fmi2Error;
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return fail((Instance *)c, "fmi2GetStringStatus", "no String status is defined");
}
