/*
 * FMI 2.0 Co-Simulation entry points of the controller FMU: they convert the FMI 2.0
 * types and statuses and call the version-independent part in cfmu.c (state machine,
 * checks, logging, values, the controller's timing). The arithmetic is the controller's
 * C core (ccore_*.c); the designed numbers are in the generated cfmu_design.c.
 */
#include "cfmu_config.h"

#if FMI_VERSION != 2
#error "fmi2Functions.c is the FMI 2.0 glue; cfmu_config.h says another FMI version"
#endif

#include <stdio.h>
#include <string.h>

#include "cfmu.h"
#include "fmi2Functions.h"

/* The shared instance and the importer's callbacks, which allocate memory and log. */
typedef struct {
    CfmuInstance instance; /* first: an fmi2Component is a pointer to both */
    fmi2CallbackFunctions callbacks;
    char name[]; /* the instance name */
} Fmi2Instance;

static fmi2Status to_fmi2(CfmuStatus status) { return status == CFMU_OK ? fmi2OK : fmi2Error; }

/* A message is passed as the logger's format itself, since importers such as fmpy show
 * the format string as it is; a '%' (only a quoted name or GUID could bring one) is
 * doubled so that a printf-style logger shows it unchanged too. */
static void escape_percent(const char *message, char *escaped, size_t size)
{
    size_t n = 0;
    for (const char *p = message; *p != '\0' && n + 2 < size; p++) {
        escaped[n++] = *p;
        if (*p == '%') {
            escaped[n++] = '%';
        }
    }
    escaped[n] = '\0';
}

static void host_log(const CfmuInstance *instance, CfmuStatus status, const char *category, const char *message)
{
    const fmi2CallbackFunctions *callbacks = &((const Fmi2Instance *)instance)->callbacks;
    if (callbacks->logger == NULL) {
        return;
    }
    char escaped[2048];
    escape_percent(message, escaped, sizeof escaped);
    callbacks->logger(callbacks->componentEnvironment, instance->name, to_fmi2(status), category, escaped);
}

#define INSTANCE(c) ((CfmuInstance *)(c))

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    return to_fmi2(cfmu_set_debug_logging(INSTANCE(c), "fmi2SetDebugLogging", loggingOn != fmi2False, nCategories,
                                          categories));
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation; /* the FMU needs no resources: everything is compiled in */
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL; /* no way to allocate or to report */
    }
    char message[400] = "";
    if (cfmu_check_instantiation("fmi2Instantiate", "GUID", instanceName, fmuGUID, message, sizeof message) &&
        fmuType != fmi2CoSimulation) {
        snprintf(message, sizeof message,
                 "fmi2Instantiate: fmuType %d refused: this controller FMU offers Co-Simulation only", (int)fmuType);
    }
    if (message[0] != '\0') {
        if (functions->logger) {
            char escaped[900];
            escape_percent(message, escaped, sizeof escaped);
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "(null)", fmi2Error,
                              "logStatusError", escaped);
        }
        return NULL;
    }
    const size_t length = strlen(instanceName);
    Fmi2Instance *fmi2 = (Fmi2Instance *)functions->allocateMemory(1, sizeof(Fmi2Instance) + length + 1);
    if (fmi2 == NULL) {
        return NULL;
    }
    memcpy(fmi2->name, instanceName, length + 1);
    fmi2->callbacks = *functions;
    cfmu_init(&fmi2->instance, host_log, fmi2->name, "StepComplete", loggingOn != fmi2False);
    cfmu_log(&fmi2->instance, CFMU_OK, "logEvents", "fmi2Instantiate: Co-Simulation instance \"%s\"", instanceName);
    return fmi2;
}

void fmi2FreeInstance(fmi2Component c)
{
    Fmi2Instance *fmi2 = (Fmi2Instance *)c;
    if (fmi2 == NULL) {
        return;
    }
    fmi2->callbacks.freeMemory(fmi2);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    return to_fmi2(cfmu_setup_experiment(INSTANCE(c), "fmi2SetupExperiment", startTime, stopTimeDefined != fmi2False,
                                         stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return to_fmi2(cfmu_enter_state(INSTANCE(c), "fmi2EnterInitializationMode", CFMU_INSTANTIATED,
                                    CFMU_INITIALIZATION));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return to_fmi2(cfmu_exit_initialization(INSTANCE(c), "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    return to_fmi2(cfmu_enter_state(INSTANCE(c), "fmi2Terminate", CFMU_STEP, CFMU_TERMINATED));
}

fmi2Status fmi2Reset(fmi2Component c) { return to_fmi2(cfmu_reset(INSTANCE(c), "fmi2Reset")); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return to_fmi2(cfmu_get_float64(INSTANCE(c), "fmi2GetReal", vr, nvr, value, nvr));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return to_fmi2(cfmu_set_float64(INSTANCE(c), "fmi2SetReal", vr, nvr, value, nvr));
}

/* The FMU has no variables of the other types: any value reference is unknown. */
#define NO_VARIABLES_OF_TYPE(function, type_name, value_type, states)                                          \
    fmi2Status function(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, value_type value[])      \
    {                                                                                                        \
        (void)value;                                                                                         \
        return to_fmi2(cfmu_no_variables(INSTANCE(c), #function, states, type_name, vr, nvr));               \
    }

NO_VARIABLES_OF_TYPE(fmi2GetInteger, "Integer", fmi2Integer, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi2SetInteger, "Integer", const fmi2Integer, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi2GetBoolean, "Boolean", fmi2Boolean, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi2SetBoolean, "Boolean", const fmi2Boolean, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi2GetString, "String", fmi2String, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi2SetString, "String", const fmi2String, CFMU_SETTER_STATES)

static fmi2Status unsupported(fmi2Component c, const char *function, const char *why)
{
    return to_fmi2(cfmu_fail(INSTANCE(c), function, "%s", why));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return unsupported(c, "fmi2GetFMUstate", "the FMU state cannot be saved (canGetAndSetFMUstate = false)");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    (void)FMUstate;
    return unsupported(c, "fmi2SetFMUstate", "the FMU state cannot be restored (canGetAndSetFMUstate = false)");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return unsupported(c, "fmi2FreeFMUstate", "the FMU state cannot be saved (canGetAndSetFMUstate = false)");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize", "serialisation is not supported");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return unsupported(c, "fmi2SerializeFMUstate", "serialisation is not supported");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return unsupported(c, "fmi2DeSerializeFMUstate", "serialisation is not supported");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative",
                       "directional derivatives are not provided (providesDirectionalDerivative = false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives",
                       "inputs are sampled at the communication points (canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives",
                       "output derivatives are not provided (maxOutputDerivativeOrder = 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    return to_fmi2(
        cfmu_do_step(INSTANCE(c), "fmi2DoStep", currentCommunicationPoint, communicationStepSize, NULL));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return unsupported(c, "fmi2CancelStep", "doStep always completes synchronously; there is no step to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStatus", "doStep never returns fmi2Pending; no status to query");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    CfmuInstance *instance = INSTANCE(c);
    if (!cfmu_allowed(instance, "fmi2GetRealStatus", CFMU_ANY_ALIVE)) {
        return fmi2Error;
    }
    if (s != fmi2LastSuccessfulTime) {
        return to_fmi2(cfmu_fail(instance, "fmi2GetRealStatus", "status kind %d is not a Real status", (int)s));
    }
    if (!cfmu_require_pointer(instance, "fmi2GetRealStatus", value, 1, "value")) {
        return fmi2Error;
    }
    *value = cfmu_time(instance);
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetIntegerStatus", "no Integer status is defined");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    CfmuInstance *instance = INSTANCE(c);
    if (!cfmu_allowed(instance, "fmi2GetBooleanStatus", CFMU_ANY_ALIVE)) {
        return fmi2Error;
    }
    if (s != fmi2Terminated) {
        return to_fmi2(cfmu_fail(instance, "fmi2GetBooleanStatus", "status kind %d is not a Boolean status", (int)s));
    }
    if (!cfmu_require_pointer(instance, "fmi2GetBooleanStatus", value, 1, "value")) {
        return fmi2Error;
    }
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStringStatus", "no String status is defined");
}
