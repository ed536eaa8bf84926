/*
 * FMI 3.0 glue for CartPendulum (Co-Simulation and Model Exchange in one binary):
 * API entry points, the call-sequence state machine, argument checks and logging.
 * The physics is in model.c, the Co-Simulation integrator in stepper.c / dopri5.c.
 */
#include "config.h"

#if FMI_VERSION != 3
#error "fmi3Functions.c is the FMI 3.0 glue; config.h says another FMI version"
#endif

#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model.h"
#include "stepper.h"

/* Call-sequence states of FMI 3.0 (Sec. 3.2 of the standard); no clocks, no configuration. */
typedef enum {
    S_INSTANTIATED = 1 << 0,
    S_INITIALIZATION = 1 << 1,
    S_EVENT = 1 << 2,
    S_CONTINUOUS_TIME = 1 << 3,   /* Model Exchange */
    S_STEP = 1 << 4,              /* Co-Simulation */
    S_TERMINATED = 1 << 5,
    S_ERROR = 1 << 6
} ModelState;

typedef enum { TYPE_MODEL_EXCHANGE, TYPE_CO_SIMULATION } InstanceType;

#define S_RUNNING (S_EVENT | S_CONTINUOUS_TIME | S_STEP)
#define S_ANY_ALIVE (S_INSTANTIATED | S_INITIALIZATION | S_RUNNING | S_TERMINATED | S_ERROR)
#define GETTER_STATES (S_INITIALIZATION | S_RUNNING | S_TERMINATED | S_ERROR)
#define SETTER_STATES (S_INSTANTIATED | S_INITIALIZATION | S_RUNNING)

typedef struct {
    ModelData model;
    InstanceType type;
    char *instance_name;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
    bool logging_on;
    bool event_mode_used;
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

static void log_message(const Instance *instance, fmi3Status status, const char *category,
                        const char *format, ...) {
    if (instance == NULL || instance->log_message == NULL) return;
    /* Errors are always reported; everything else only with debug logging on. */
    if (status < fmi3Error && !instance->logging_on) return;
    char buffer[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(buffer, sizeof buffer, format, args);
    va_end(args);
    instance->log_message(instance->environment, status, category, buffer);
}

static fmi3Status fail(Instance *instance, const char *function, const char *format, ...) {
    if (instance == NULL) return fmi3Error;
    char buffer[900];
    va_list args;
    va_start(args, format);
    vsnprintf(buffer, sizeof buffer, format, args);
    va_end(args);
    instance->state = S_ERROR;
    log_message(instance, fmi3Error, "logStatusError", "%s: %s", function, buffer);
    return fmi3Error;
}

static const char *state_name(ModelState state) {
    switch (state) {
    case S_INSTANTIATED: return "Instantiated";
    case S_INITIALIZATION: return "InitializationMode";
    case S_EVENT: return "EventMode";
    case S_CONTINUOUS_TIME: return "ContinuousTimeMode";
    case S_STEP: return "StepMode";
    case S_TERMINATED: return "Terminated";
    case S_ERROR: return "Error";
    default: return "unknown";
    }
}

static bool allowed(Instance *instance, const char *function, int states) {
    if (instance == NULL) return false;
    if (!(instance->state & states)) {
        fail(instance, function, "not allowed in state %s", state_name(instance->state));
        return false;
    }
    return true;
}

static bool require_type(Instance *instance, const char *function, InstanceType type) {
    if (instance->type != type) {
        fail(instance, function, "only available for %s instances",
             type == TYPE_CO_SIMULATION ? "Co-Simulation" : "Model Exchange");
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

/* Scalar variables only: one value per value reference. */
static bool require_scalar_counts(Instance *instance, const char *function, size_t nvr, size_t nvalues) {
    if (nvr != nvalues) {
        fail(instance, function, "nValues = %zu differs from nValueReferences = %zu; all "
             "variables are scalars", nvalues, nvr);
        return false;
    }
    return true;
}

/* -------------------------------------------------------------------------------------- */
/* Version, logging, instantiation                                                         */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3SetDebugLogging", S_ANY_ALIVE)) return fmi3Error;
    if (!require_pointer(instance, "fmi3SetDebugLogging", categories, nCategories, "categories")) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nCategories; i++) {
        if (categories[i] == NULL || (strcmp(categories[i], "logEvents") != 0 &&
                                      strcmp(categories[i], "logStatusError") != 0)) {
            return fail(instance, "fmi3SetDebugLogging", "unknown log category \"%s\"",
                        categories[i] ? categories[i] : "(null)");
        }
    }
    instance->logging_on = loggingOn;
    return fmi3OK;
}

static Instance *instantiate(const char *function, InstanceType type, fmi3String instanceName,
                             fmi3String instantiationToken, fmi3Boolean loggingOn,
                             fmi3Boolean eventModeUsed, fmi3InstanceEnvironment environment,
                             fmi3LogMessageCallback logMessage) {
    char message[400] = "";
    if (instanceName == NULL || instanceName[0] == '\0') {
        snprintf(message, sizeof message, "%s: instanceName must be a non-empty string", function);
    } else if (instantiationToken == NULL || strcmp(instantiationToken, MODEL_GUID) != 0) {
        snprintf(message, sizeof message, "%s: instantiationToken \"%s\" does not match this FMU's \"%s\"",
                 function, instantiationToken ? instantiationToken : "(null)", MODEL_GUID);
    }
    if (message[0] != '\0') {
        if (logMessage) logMessage(environment, fmi3Error, "logStatusError", message);
        return NULL;
    }
    Instance *instance = (Instance *)calloc(1, sizeof(Instance));
    if (instance == NULL) return NULL;
    instance->instance_name = (char *)malloc(strlen(instanceName) + 1);
    if (instance->instance_name == NULL) {
        free(instance);
        return NULL;
    }
    strcpy(instance->instance_name, instanceName);
    instance->type = type;
    instance->environment = environment;
    instance->log_message = logMessage;
    instance->logging_on = loggingOn;
    instance->event_mode_used = eventModeUsed;
    instance->state = S_INSTANTIATED;
    instance->time = 0.0;
    instance->step_size = 0.0;
    model_set_defaults(&instance->model);
    log_message(instance, fmi3OK, "logEvents", "%s: instance \"%s\"", function, instanceName);
    return instance;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return instantiate("fmi3InstantiateModelExchange", TYPE_MODEL_EXCHANGE, instanceName,
                       instantiationToken, loggingOn, false, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    return instantiate("fmi3InstantiateCoSimulation", TYPE_CO_SIMULATION, instanceName,
                       instantiationToken, loggingOn, eventModeUsed, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU offers Co-Simulation and Model "
                   "Exchange only, not Scheduled Execution");
    }
    (void)instanceName;
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
    Instance *instance = (Instance *)c;
    if (instance == NULL) return;
    free(instance->instance_name);
    free(instance);
}

/* -------------------------------------------------------------------------------------- */
/* Initialisation, termination, reset                                                      */

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined,
                                       fmi3Float64 stopTime) {
    Instance *instance = (Instance *)c;
    /* The integrator tolerance is the parameter rk_tolerance, not the experiment's. */
    (void)toleranceDefined;
    (void)tolerance;
    if (!allowed(instance, "fmi3EnterInitializationMode", S_INSTANTIATED)) return fmi3Error;
    if (!isfinite(startTime)) {
        return fail(instance, "fmi3EnterInitializationMode", "startTime = %g is not finite", startTime);
    }
    if (stopTimeDefined && !(stopTime >= startTime)) {
        return fail(instance, "fmi3EnterInitializationMode", "stopTime = %g is before startTime = %g",
                    stopTime, startTime);
    }
    instance->time = startTime;
    instance->state = S_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Instance *instance = (Instance *)c;
    char message[600];
    if (!allowed(instance, "fmi3ExitInitializationMode", S_INITIALIZATION)) return fmi3Error;
    model_apply_initial_state(&instance->model);
    if (!stepper_check_state(&instance->model, instance->time, message, sizeof message)) {
        return fail(instance, "fmi3ExitInitializationMode", "%s", message);
    }
    instance->step_size = 0.0;
    if (instance->type == TYPE_CO_SIMULATION && !instance->event_mode_used) {
        instance->state = S_STEP;
    } else {
        instance->state = S_EVENT;
    }
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3EnterEventMode", S_CONTINUOUS_TIME | S_STEP)) return fmi3Error;
    instance->state = S_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3Terminate", S_RUNNING)) return fmi3Error;
    instance->state = S_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3Reset", S_ANY_ALIVE)) return fmi3Error;
    model_set_defaults(&instance->model);
    instance->state = S_INSTANTIATED;
    instance->time = 0.0;
    instance->step_size = 0.0;
    return fmi3OK;
}

/* -------------------------------------------------------------------------------------- */
/* Getting and setting variable values                                                     */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3GetFloat64", GETTER_STATES)) return fmi3Error;
    if (!require_scalar_counts(instance, "fmi3GetFloat64", nValueReferences, nValues) ||
        !require_pointer(instance, "fmi3GetFloat64", valueReferences, nValueReferences, "valueReferences") ||
        !require_pointer(instance, "fmi3GetFloat64", values, nValues, "values")) {
        return fmi3Error;
    }
    if (instance->state == S_INITIALIZATION) {
        /* The outputs follow the initial-state parameters until initialisation ends. */
        model_apply_initial_state(&instance->model);
    }
    for (size_t i = 0; i < nValueReferences; i++) {
        if (valueReferences[i] == VR_time) {
            values[i] = instance->time;
        } else if (model_get_float64(&instance->model, valueReferences[i], &values[i]) != MODEL_OK) {
            return fail(instance, "fmi3GetFloat64", "no Float64 variable has value reference %u",
                        valueReferences[i]);
        }
    }
    return fmi3OK;
}

/* A fixed parameter may change only before initialisation ends; an input at any time. */
static bool settable_now(Instance *instance, const char *function, fmi3ValueReference vr) {
    if (model_variable_kind(vr) == KIND_PARAMETER && !(instance->state & (S_INSTANTIATED | S_INITIALIZATION))) {
        fail(instance, function, "parameter %s (value reference %u) is fixed and cannot be set "
             "after initialisation", model_variable_name(vr), vr);
        return false;
    }
    return true;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
    Instance *instance = (Instance *)c;
    char message[600];
    if (!allowed(instance, "fmi3SetFloat64", SETTER_STATES)) return fmi3Error;
    if (!require_scalar_counts(instance, "fmi3SetFloat64", nValueReferences, nValues) ||
        !require_pointer(instance, "fmi3SetFloat64", valueReferences, nValueReferences, "valueReferences") ||
        !require_pointer(instance, "fmi3SetFloat64", values, nValues, "values")) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nValueReferences; i++) {
        const fmi3ValueReference vr = valueReferences[i];
        if (!settable_now(instance, "fmi3SetFloat64", vr)) return fmi3Error;
        switch (model_set_float64(&instance->model, vr, values[i], message, sizeof message)) {
        case MODEL_OK:
            break;
        case MODEL_BAD_VALUE:
            return fail(instance, "fmi3SetFloat64", "%s", message);
        case MODEL_NOT_SETTABLE:
            return fail(instance, "fmi3SetFloat64", "variable %s (value reference %u) is computed by "
                        "the model and cannot be set", model_variable_name(vr), vr);
        case MODEL_UNKNOWN_VR:
        default:
            return fail(instance, "fmi3SetFloat64", "no Float64 variable has value reference %u", vr);
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3GetBoolean", GETTER_STATES)) return fmi3Error;
    if (!require_scalar_counts(instance, "fmi3GetBoolean", nValueReferences, nValues) ||
        !require_pointer(instance, "fmi3GetBoolean", valueReferences, nValueReferences, "valueReferences") ||
        !require_pointer(instance, "fmi3GetBoolean", values, nValues, "values")) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nValueReferences; i++) {
        bool b;
        if (model_get_boolean(&instance->model, valueReferences[i], &b) != MODEL_OK) {
            return fail(instance, "fmi3GetBoolean", "no Boolean variable has value reference %u",
                        valueReferences[i]);
        }
        values[i] = b;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3SetBoolean", SETTER_STATES)) return fmi3Error;
    if (!require_scalar_counts(instance, "fmi3SetBoolean", nValueReferences, nValues) ||
        !require_pointer(instance, "fmi3SetBoolean", valueReferences, nValueReferences, "valueReferences") ||
        !require_pointer(instance, "fmi3SetBoolean", values, nValues, "values")) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nValueReferences; i++) {
        if (!settable_now(instance, "fmi3SetBoolean", valueReferences[i])) return fmi3Error;
        if (model_set_boolean(&instance->model, valueReferences[i], values[i]) != MODEL_OK) {
            return fail(instance, "fmi3SetBoolean", "no Boolean variable has value reference %u",
                        valueReferences[i]);
        }
    }
    return fmi3OK;
}

/* The model has no variables of the remaining types: any value reference is unknown. */
#define NO_VARIABLES_OF_TYPE(function, type_name, value_type, states)                                  \
    fmi3Status function(fmi3Instance c, const fmi3ValueReference valueReferences[],                      \
                        size_t nValueReferences, value_type values[], size_t nValues) {                  \
        Instance *instance = (Instance *)c;                                                              \
        (void)values;                                                                                    \
        (void)nValues;                                                                                   \
        if (!allowed(instance, #function, states)) return fmi3Error;                                     \
        if (nValueReferences > 0) {                                                                      \
            return fail(instance, #function, "no " type_name " variable has value reference %u",        \
                        valueReferences ? valueReferences[0] : 0u);                                      \
        }                                                                                                \
        return fmi3OK;                                                                                   \
    }

NO_VARIABLES_OF_TYPE(fmi3GetFloat32, "Float32", fmi3Float32, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt8, "Int8", fmi3Int8, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt8, "UInt8", fmi3UInt8, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt16, "Int16", fmi3Int16, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt16, "UInt16", fmi3UInt16, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt32, "Int32", fmi3Int32, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt32, "UInt32", fmi3UInt32, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt64, "Int64", fmi3Int64, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt64, "UInt64", fmi3UInt64, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetString, "String", fmi3String, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetFloat32, "Float32", const fmi3Float32, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt8, "Int8", const fmi3Int8, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt8, "UInt8", const fmi3UInt8, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt16, "Int16", const fmi3Int16, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt16, "UInt16", const fmi3UInt16, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt32, "Int32", const fmi3Int32, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt32, "UInt32", const fmi3UInt32, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt64, "Int64", const fmi3Int64, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt64, "UInt64", const fmi3UInt64, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetString, "String", const fmi3String, SETTER_STATES)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    Instance *instance = (Instance *)c;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    if (!allowed(instance, "fmi3GetBinary", GETTER_STATES)) return fmi3Error;
    if (nValueReferences > 0) {
        return fail(instance, "fmi3GetBinary", "no Binary variable has value reference %u",
                    valueReferences ? valueReferences[0] : 0u);
    }
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    Instance *instance = (Instance *)c;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    if (!allowed(instance, "fmi3SetBinary", SETTER_STATES)) return fmi3Error;
    if (nValueReferences > 0) {
        return fail(instance, "fmi3SetBinary", "no Binary variable has value reference %u",
                    valueReferences ? valueReferences[0] : 0u);
    }
    return fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    (void)values;
    if (nValueReferences == 0) return fmi3OK;
    return fail((Instance *)c, "fmi3GetClock", "no Clock variable has value reference %u",
                valueReferences ? valueReferences[0] : 0u);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    (void)values;
    if (nValueReferences == 0) return fmi3OK;
    return fail((Instance *)c, "fmi3SetClock", "no Clock variable has value reference %u",
                valueReferences ? valueReferences[0] : 0u);
}

/* -------------------------------------------------------------------------------------- */
/* Dependencies, FMU state, derivatives                                                    */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return fail((Instance *)c, "fmi3GetNumberOfVariableDependencies", "dependencies are declared "
                "in modelDescription.xml only (providesPerElementDependencies = false)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return fail((Instance *)c, "fmi3GetVariableDependencies", "dependencies are declared "
                "in modelDescription.xml only (providesPerElementDependencies = false)");
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3GetFMUState", S_ANY_ALIVE & ~S_ERROR)) return fmi3Error;
    if (!require_pointer(instance, "fmi3GetFMUState", FMUState, 1, "FMUState")) return fmi3Error;
    SavedState *saved = (SavedState *)*FMUState;
    if (saved == NULL) {
        saved = (SavedState *)calloc(1, sizeof(SavedState));
        if (saved == NULL) return fail(instance, "fmi3GetFMUState", "out of memory");
    }
    saved->model = instance->model;
    saved->state = instance->state;
    saved->time = instance->time;
    saved->step_size = instance->step_size;
    *FMUState = saved;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3SetFMUState", S_ANY_ALIVE & ~S_ERROR)) return fmi3Error;
    if (!require_pointer(instance, "fmi3SetFMUState", FMUState, 1, "FMUState")) return fmi3Error;
    const SavedState *saved = (const SavedState *)FMUState;
    instance->model = saved->model;
    instance->state = saved->state;
    instance->time = saved->time;
    instance->step_size = saved->step_size;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3FreeFMUState", S_ANY_ALIVE)) return fmi3Error;
    if (FMUState != NULL && *FMUState != NULL) {
        free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    (void)FMUState;
    (void)size;
    return fail((Instance *)c, "fmi3SerializedFMUStateSize", "serialisation is not supported "
                "(canSerializeFMUState = false)");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    (void)FMUState;
    (void)serializedState;
    (void)size;
    return fail((Instance *)c, "fmi3SerializeFMUState", "serialisation is not supported "
                "(canSerializeFMUState = false)");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    (void)serializedState;
    (void)size;
    (void)FMUState;
    return fail((Instance *)c, "fmi3DeserializeFMUState", "serialisation is not supported "
                "(canSerializeFMUState = false)");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns;
    (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return fail((Instance *)c, "fmi3GetDirectionalDerivative", "directional derivatives are not "
                "provided (providesDirectionalDerivatives = false)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns;
    (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return fail((Instance *)c, "fmi3GetAdjointDerivative", "adjoint derivatives are not "
                "provided (providesAdjointDerivatives = false)");
}

/* -------------------------------------------------------------------------------------- */
/* Configuration mode and clocks: the model has no structural parameters and no clocks     */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return fail((Instance *)c, "fmi3EnterConfigurationMode", "the model has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return fail((Instance *)c, "fmi3ExitConfigurationMode", "the model has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return fail((Instance *)c, "fmi3GetIntervalDecimal", "the model has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return fail((Instance *)c, "fmi3GetIntervalFraction", "the model has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return fail((Instance *)c, "fmi3GetShiftDecimal", "the model has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return fail((Instance *)c, "fmi3GetShiftFraction", "the model has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return fail((Instance *)c, "fmi3SetIntervalDecimal", "the model has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return fail((Instance *)c, "fmi3SetIntervalFraction", "the model has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return fail((Instance *)c, "fmi3SetShiftDecimal", "the model has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return fail((Instance *)c, "fmi3SetShiftFraction", "the model has no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3EvaluateDiscreteStates", S_EVENT)) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3UpdateDiscreteStates", S_EVENT)) return fmi3Error;
    /* The model has no discrete states and no events. */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = false;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = false;
    if (nextEventTimeDefined) *nextEventTimeDefined = false;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/* -------------------------------------------------------------------------------------- */
/* Model Exchange                                                                          */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3EnterContinuousTimeMode", S_EVENT)) return fmi3Error;
    if (!require_type(instance, "fmi3EnterContinuousTimeMode", TYPE_MODEL_EXCHANGE)) return fmi3Error;
    instance->state = S_CONTINUOUS_TIME;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    Instance *instance = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(instance, "fmi3CompletedIntegratorStep", S_CONTINUOUS_TIME)) return fmi3Error;
    if (!require_pointer(instance, "fmi3CompletedIntegratorStep", enterEventMode, 1, "enterEventMode") ||
        !require_pointer(instance, "fmi3CompletedIntegratorStep", terminateSimulation, 1, "terminateSimulation")) {
        return fmi3Error;
    }
    *enterEventMode = false;
    *terminateSimulation = false;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3SetTime", S_EVENT | S_CONTINUOUS_TIME)) return fmi3Error;
    if (!isfinite(time)) return fail(instance, "fmi3SetTime", "time = %g is not finite", time);
    instance->time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3SetContinuousStates", S_CONTINUOUS_TIME)) return fmi3Error;
    if (nContinuousStates != N_STATES) {
        return fail(instance, "fmi3SetContinuousStates", "nContinuousStates = %zu, expected %d",
                    nContinuousStates, N_STATES);
    }
    if (!require_pointer(instance, "fmi3SetContinuousStates", continuousStates, nContinuousStates,
                         "continuousStates")) {
        return fmi3Error;
    }
    const int bad = model_first_nonfinite(continuousStates, N_STATES);
    if (bad >= 0) {
        return fail(instance, "fmi3SetContinuousStates", "state %s = %g is not finite at t = %.17g",
                    model_state_name(bad), continuousStates[bad], instance->time);
    }
    for (int i = 0; i < N_STATES; i++) instance->model.x[i] = continuousStates[i];
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates) {
    Instance *instance = (Instance *)c;
    char message[600];
    if (!allowed(instance, "fmi3GetContinuousStateDerivatives", GETTER_STATES)) return fmi3Error;
    if (nContinuousStates != N_STATES) {
        return fail(instance, "fmi3GetContinuousStateDerivatives", "nContinuousStates = %zu, expected %d",
                    nContinuousStates, N_STATES);
    }
    if (!require_pointer(instance, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates,
                         "derivatives")) {
        return fmi3Error;
    }
    if (instance->state == S_INITIALIZATION) model_apply_initial_state(&instance->model);
    if (!stepper_check_state(&instance->model, instance->time, message, sizeof message)) {
        return fail(instance, "fmi3GetContinuousStateDerivatives", "%s", message);
    }
    model_derivatives(&instance->model, instance->model.x, derivatives);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    Instance *instance = (Instance *)c;
    (void)eventIndicators;
    if (!allowed(instance, "fmi3GetEventIndicators", GETTER_STATES)) return fmi3Error;
    if (nEventIndicators != 0) {
        return fail(instance, "fmi3GetEventIndicators", "nEventIndicators = %zu, expected 0", nEventIndicators);
    }
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3GetContinuousStates", GETTER_STATES)) return fmi3Error;
    if (nContinuousStates != N_STATES) {
        return fail(instance, "fmi3GetContinuousStates", "nContinuousStates = %zu, expected %d",
                    nContinuousStates, N_STATES);
    }
    if (!require_pointer(instance, "fmi3GetContinuousStates", continuousStates, nContinuousStates,
                         "continuousStates")) {
        return fmi3Error;
    }
    if (instance->state == S_INITIALIZATION) model_apply_initial_state(&instance->model);
    for (int i = 0; i < N_STATES; i++) continuousStates[i] = instance->model.x[i];
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3GetNominalsOfContinuousStates", S_ANY_ALIVE)) return fmi3Error;
    if (nContinuousStates != N_STATES) {
        return fail(instance, "fmi3GetNominalsOfContinuousStates", "nContinuousStates = %zu, expected %d",
                    nContinuousStates, N_STATES);
    }
    if (!require_pointer(instance, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates,
                         "nominals")) {
        return fmi3Error;
    }
    for (int i = 0; i < N_STATES; i++) nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3GetNumberOfEventIndicators", S_ANY_ALIVE)) return fmi3Error;
    if (!require_pointer(instance, "fmi3GetNumberOfEventIndicators", nEventIndicators, 1, "nEventIndicators")) {
        return fmi3Error;
    }
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3GetNumberOfContinuousStates", S_ANY_ALIVE)) return fmi3Error;
    if (!require_pointer(instance, "fmi3GetNumberOfContinuousStates", nContinuousStates, 1, "nContinuousStates")) {
        return fmi3Error;
    }
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

/* -------------------------------------------------------------------------------------- */
/* Co-Simulation                                                                           */

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    Instance *instance = (Instance *)c;
    if (!allowed(instance, "fmi3EnterStepMode", S_EVENT)) return fmi3Error;
    if (!require_type(instance, "fmi3EnterStepMode", TYPE_CO_SIMULATION)) return fmi3Error;
    instance->state = S_STEP;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return fail((Instance *)c, "fmi3GetOutputDerivatives", "output derivatives are not provided "
                "(maxOutputDerivativeOrder = 0)");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Instance *instance = (Instance *)c;
    char message[600];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(instance, "fmi3DoStep", S_STEP)) return fmi3Error;
    if (!require_type(instance, "fmi3DoStep", TYPE_CO_SIMULATION)) return fmi3Error;
    if (!require_pointer(instance, "fmi3DoStep", eventHandlingNeeded, 1, "eventHandlingNeeded") ||
        !require_pointer(instance, "fmi3DoStep", terminateSimulation, 1, "terminateSimulation") ||
        !require_pointer(instance, "fmi3DoStep", earlyReturn, 1, "earlyReturn") ||
        !require_pointer(instance, "fmi3DoStep", lastSuccessfulTime, 1, "lastSuccessfulTime")) {
        return fmi3Error;
    }
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    *lastSuccessfulTime = instance->time;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        return fail(instance, "fmi3DoStep", "communicationStepSize = %g must be positive and finite",
                    communicationStepSize);
    }
    /* Masters compute t_k = t0 + k h, which differs from a running sum by rounding. */
    const double slack = 1e-9 * fmax(1.0, fabs(instance->time));
    if (!isfinite(currentCommunicationPoint) || fabs(currentCommunicationPoint - instance->time) > slack) {
        return fail(instance, "fmi3DoStep", "currentCommunicationPoint = %.17g differs from the "
                    "FMU's time %.17g", currentCommunicationPoint, instance->time);
    }
    if (!stepper_advance(&instance->model, currentCommunicationPoint, communicationStepSize,
                         &instance->step_size, message, sizeof message)) {
        return fail(instance, "fmi3DoStep", "%s", message);
    }
    instance->time = currentCommunicationPoint + communicationStepSize;
    *lastSuccessfulTime = instance->time;
    return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return fail((Instance *)c, "fmi3ActivateModelPartition", "Scheduled Execution is not supported");
}
