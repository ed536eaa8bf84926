/*
 * FMI 2.0 entry points of CartPendulum (Co-Simulation and Model Exchange in one binary):
 * they convert FMI 2.0 types and statuses and call the version-independent glue in
 * instance.c (state machine, checks, logging, values, step). What only FMI 2.0 has
 * (fmi2Instantiate's callbacks, the Co-Simulation status queries, fmi2NewDiscreteStates)
 * is here. The physics is in model.c, the Co-Simulation integrator in stepper.c / dopri5.c.
 */
#include "config.h"

#if FMI_VERSION != 2
#error "fmi2Functions.c is the FMI 2.0 glue; config.h says another FMI version"
#endif

#include <stdbool.h>
#include <stdio.h>

#include "fmi2Functions.h"
#include "instance.h"

/* The shared instance and the importer's callbacks, which allocate memory and log. */
typedef struct {
    Instance instance;   /* first: an fmi2Component is a pointer to both */
    fmi2CallbackFunctions callbacks;
} Fmi2Instance;

static fmi2Status to_fmi2(InstanceStatus status) { return status == STATUS_OK ? fmi2OK : fmi2Error; }

static void host_log(const Instance *instance, InstanceStatus status, const char *category,
                     const char *message) {
    const fmi2CallbackFunctions *callbacks = &((const Fmi2Instance *)instance)->callbacks;
    if (callbacks->logger == NULL) return;
    /* Pre-formatted, without variadic arguments: importers such as fmpy show the message
       string as is. Our messages contain no '%', so a printf-style logger shows it unchanged. */
    callbacks->logger(callbacks->componentEnvironment, instance->instance_name, to_fmi2(status),
                      category, message);
}

static void *host_allocate(const Instance *instance, size_t count, size_t size) {
    return ((const Fmi2Instance *)instance)->callbacks.allocateMemory(count, size);
}

static void host_release(const Instance *instance, void *pointer) {
    ((const Fmi2Instance *)instance)->callbacks.freeMemory(pointer);
}

static const InstanceHost HOST = {
    .log = host_log,
    .allocate = host_allocate,
    .release = host_release,
    .names = {
        .step_state = "StepComplete",
        .float_type = "Real",
        .value_references = "vr",
        .values = "value",
        .states = "x",
        .n_states = "nx",
        .nominals = "x_nominal",
        .n_event_indicators = "ni",
        .fmu_state = "FMUstate",
    },
};

#define INSTANCE(c) ((Instance *)(c))

/* -------------------------------------------------------------------------------------- */
/* Inquire version numbers and set debug logging                                           */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    return to_fmi2(instance_set_debug_logging(INSTANCE(c), "fmi2SetDebugLogging", loggingOn != fmi2False,
                                              nCategories, categories));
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
    char message[400] = "";
    if (instance_check_instantiation("fmi2Instantiate", "GUID", instanceName, fmuGUID, message,
                                     sizeof message) &&
        fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        snprintf(message, sizeof message, "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
    }
    if (message[0] != '\0') {
        if (functions->logger) {
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "(null)",
                              fmi2Error, "logStatusError", message);
        }
        return NULL;
    }
    Fmi2Instance *fmi2 = (Fmi2Instance *)functions->allocateMemory(1, sizeof(Fmi2Instance));
    if (fmi2 == NULL) return NULL;
    fmi2->callbacks = *functions;
    const bool co_simulation = fmuType == fmi2CoSimulation;
    if (!instance_init(&fmi2->instance, &HOST, instanceName,
                       co_simulation ? TYPE_CO_SIMULATION : TYPE_MODEL_EXCHANGE, loggingOn != fmi2False,
                       false)) {
        functions->freeMemory(fmi2);
        return NULL;
    }
    instance_log(&fmi2->instance, STATUS_OK, "logEvents", "fmi2Instantiate: %s instance \"%s\"",
                 co_simulation ? "Co-Simulation" : "Model Exchange", instanceName);
    return fmi2;
}

void fmi2FreeInstance(fmi2Component c) {
    Fmi2Instance *fmi2 = (Fmi2Instance *)c;
    if (fmi2 == NULL) return;
    fmi2CallbackFreeMemory free_memory = fmi2->callbacks.freeMemory;
    instance_destroy(&fmi2->instance);
    free_memory(fmi2);
}

/* -------------------------------------------------------------------------------------- */
/* Initialisation, termination, reset                                                      */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    return to_fmi2(instance_setup_experiment(INSTANCE(c), "fmi2SetupExperiment", startTime,
                                             stopTimeDefined != fmi2False, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return to_fmi2(instance_enter_state(INSTANCE(c), "fmi2EnterInitializationMode", S_INSTANTIATED,
                                        TYPE_ANY, S_INITIALIZATION));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return to_fmi2(instance_exit_initialization(INSTANCE(c), "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c) {
    return to_fmi2(instance_enter_state(INSTANCE(c), "fmi2Terminate", S_RUNNING, TYPE_ANY, S_TERMINATED));
}

fmi2Status fmi2Reset(fmi2Component c) { return to_fmi2(instance_reset(INSTANCE(c), "fmi2Reset")); }

/* -------------------------------------------------------------------------------------- */
/* Getting and setting variable values                                                     */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return to_fmi2(instance_get_float64(INSTANCE(c), "fmi2GetReal", vr, nvr, value, nvr));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return to_fmi2(instance_set_float64(INSTANCE(c), "fmi2SetReal", vr, nvr, value, nvr));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *instance = INSTANCE(c);
    if (!instance_begin_value_access(instance, "fmi2GetBoolean", GETTER_STATES, vr, nvr, value, nvr)) {
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) {
        bool b;
        if (instance_get_boolean(instance, "fmi2GetBoolean", vr[i], &b) != STATUS_OK) return fmi2Error;
        value[i] = b ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *instance = INSTANCE(c);
    if (!instance_begin_value_access(instance, "fmi2SetBoolean", SETTER_STATES, vr, nvr, value, nvr)) {
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) {
        if (instance_set_boolean(instance, "fmi2SetBoolean", vr[i], value[i] != fmi2False) != STATUS_OK) {
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)value;
    return to_fmi2(instance_no_variables(INSTANCE(c), "fmi2GetInteger", GETTER_STATES, "Integer", vr, nvr));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)value;
    return to_fmi2(instance_no_variables(INSTANCE(c), "fmi2SetInteger", SETTER_STATES, "Integer", vr, nvr));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)value;
    return to_fmi2(instance_no_variables(INSTANCE(c), "fmi2GetString", GETTER_STATES, "String", vr, nvr));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)value;
    return to_fmi2(instance_no_variables(INSTANCE(c), "fmi2SetString", SETTER_STATES, "String", vr, nvr));
}

/* -------------------------------------------------------------------------------------- */
/* FMU state: get, set, free (serialisation is not supported)                             */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return to_fmi2(instance_get_fmu_state(INSTANCE(c), "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return to_fmi2(instance_set_fmu_state(INSTANCE(c), "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return to_fmi2(instance_free_fmu_state(INSTANCE(c), "fmi2FreeFMUstate", FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    (void)size;
    return to_fmi2(instance_fail(INSTANCE(c), "fmi2SerializedFMUstateSize", "serialisation is not "
                                 "supported (canSerializeFMUstate = false)"));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return to_fmi2(instance_fail(INSTANCE(c), "fmi2SerializeFMUstate", "serialisation is not "
                                 "supported (canSerializeFMUstate = false)"));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return to_fmi2(instance_fail(INSTANCE(c), "fmi2DeSerializeFMUstate", "serialisation is not "
                                 "supported (canSerializeFMUstate = false)"));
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
    return to_fmi2(instance_fail(INSTANCE(c), "fmi2GetDirectionalDerivative", "directional derivatives "
                                 "are not provided (providesDirectionalDerivative = false)"));
}

/* -------------------------------------------------------------------------------------- */
/* Model Exchange                                                                          */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    return to_fmi2(instance_enter_state(INSTANCE(c), "fmi2EnterEventMode", S_EVENT | S_CONTINUOUS_TIME,
                                        TYPE_MODEL_EXCHANGE, S_EVENT));
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    Instance *instance = INSTANCE(c);
    if (!instance_allowed(instance, "fmi2NewDiscreteStates", S_EVENT) ||
        !instance_require_type(instance, "fmi2NewDiscreteStates", TYPE_MODEL_EXCHANGE) ||
        !instance_require_pointer(instance, "fmi2NewDiscreteStates", eventInfo, 1, "eventInfo")) {
        return fmi2Error;
    }
    /* The model has no discrete states and no events. */
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return to_fmi2(instance_enter_state(INSTANCE(c), "fmi2EnterContinuousTimeMode", S_EVENT,
                                        TYPE_MODEL_EXCHANGE, S_CONTINUOUS_TIME));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance_completed_integrator_step(INSTANCE(c), "fmi2CompletedIntegratorStep", enterEventMode,
                                           terminateSimulation) != STATUS_OK) {
        return fmi2Error;
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    return to_fmi2(instance_set_time(INSTANCE(c), "fmi2SetTime", time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    return to_fmi2(instance_set_continuous_states(INSTANCE(c), "fmi2SetContinuousStates", x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    return to_fmi2(instance_get_derivatives(INSTANCE(c), "fmi2GetDerivatives", derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    return to_fmi2(instance_get_event_indicators(INSTANCE(c), "fmi2GetEventIndicators", ni));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    return to_fmi2(instance_get_continuous_states(INSTANCE(c), "fmi2GetContinuousStates", x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    return to_fmi2(instance_get_nominals(INSTANCE(c), "fmi2GetNominalsOfContinuousStates", x_nominal, nx));
}

/* -------------------------------------------------------------------------------------- */
/* Co-Simulation                                                                           */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return to_fmi2(instance_fail(INSTANCE(c), "fmi2SetRealInputDerivatives", "inputs are held constant "
                                 "over a step (canInterpolateInputs = false)"));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return to_fmi2(instance_fail(INSTANCE(c), "fmi2GetRealOutputDerivatives", "output derivatives are "
                                 "not provided (maxOutputDerivativeOrder = 0)"));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return to_fmi2(instance_do_step(INSTANCE(c), "fmi2DoStep", currentCommunicationPoint,
                                    communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return to_fmi2(instance_fail(INSTANCE(c), "fmi2CancelStep", "doStep always completes synchronously; "
                                 "there is no step to cancel"));
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return to_fmi2(instance_fail(INSTANCE(c), "fmi2GetStatus", "doStep never returns fmi2Pending; "
                                 "no status to query"));
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *instance = INSTANCE(c);
    if (!instance_allowed(instance, "fmi2GetRealStatus", S_ANY_ALIVE)) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) {
        return to_fmi2(instance_fail(instance, "fmi2GetRealStatus", "status kind %d is not a Real status",
                                     (int)s));
    }
    if (!instance_require_pointer(instance, "fmi2GetRealStatus", value, 1, "value")) return fmi2Error;
    *value = instance->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return to_fmi2(instance_fail(INSTANCE(c), "fmi2GetIntegerStatus", "no Integer status is defined"));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *instance = INSTANCE(c);
    if (!instance_allowed(instance, "fmi2GetBooleanStatus", S_ANY_ALIVE)) return fmi2Error;
    if (s != fmi2Terminated) {
        return to_fmi2(instance_fail(instance, "fmi2GetBooleanStatus", "status kind %d is not a Boolean "
                                     "status", (int)s));
    }
    if (!instance_require_pointer(instance, "fmi2GetBooleanStatus", value, 1, "value")) return fmi2Error;
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return to_fmi2(instance_fail(INSTANCE(c), "fmi2GetStringStatus", "no String status is defined"));
}
