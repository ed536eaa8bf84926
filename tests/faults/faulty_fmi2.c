/*
 * FaultyPlant, FMI 2.0 Co-Simulation front end. The plant and the fault modes are in
 * faulty_core.h (see there). Compiled with -fvisibility=hidden: only the fmi2* functions,
 * marked FMI2_Export by the standard header, are exported.
 *
 * Messages: every fault is announced through the logger callback, whatever loggingOn
 * says, as "faulty FMU: ..." with the status being returned (Error for crash, abort and
 * hang, given just before). Status-OK messages follow loggingOn.
 */

#include "fmi2Functions.h"
#include "faulty_core.h"

#define MODEL_GUID "{8c3f2a5e-6d41-4b7a-9e2f-faa17f0c0de2}"

typedef struct {
    Plant plant;
    fmi2CallbackFunctions callbacks;
    char *instance_name;
    fmi2Boolean logging_on;
} Instance;

static void sink2(void *front, int status, const char *category, const char *text) {
    Instance *c = (Instance *)front;
    if (c == NULL || c->callbacks.logger == NULL) return;
    if (status == fmi2OK && !c->logging_on) return;
    /* the text goes as an argument, never as the format string */
    c->callbacks.logger(c->callbacks.componentEnvironment, c->instance_name, (fmi2Status)status,
                        category, "%s", text);
}

static fmi2Status error2(Instance *c, const char *fmt, const char *function, double value) {
    plant_log(&c->plant, fmi2Error, "logStatusError", fmt, function, value);
    return fmi2Error;
}

#define CHECK_INSTANCE(c, function) \
    do { \
        if ((c) == NULL) return fmi2Error; \
        if (plant_after_fatal(&(c)->plant, (function), fmi2Fatal)) return fmi2Fatal; \
    } while (0)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    Instance *c = (Instance *)component;
    (void)nCategories; (void)categories;
    CHECK_INSTANCE(c, "fmi2SetDebugLogging");
    c->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *c;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) return NULL;
    if (instanceName == NULL) instanceName = "FaultyPlant";
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger) functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", "%s", "faulty FMU: Co-Simulation only");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (functions->logger) functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", "%s", "faulty FMU: wrong GUID");
        return NULL;
    }
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (c == NULL) return NULL;
    c->instance_name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    if (c->instance_name == NULL) { functions->freeMemory(c); return NULL; }
    strcpy(c->instance_name, instanceName);
    c->callbacks = *functions;
    c->logging_on = loggingOn;
    if (plant_init(&c->plant, fmuResourceLocation, sink2, c, fmi2Error) != 0) {
        functions->freeMemory(c->instance_name);
        functions->freeMemory(c);
        return NULL;
    }
    plant_log(&c->plant, fmi2OK, "logEvents", "instantiated, mode %s, fault_time %g, slow_ms %g (resources/fault.txt)",
              mode_name(c->plant.mode), c->plant.fault_time, c->plant.slow_ms);
    if (c->plant.mode == MODE_HANG_IN_INSTANTIATE) {
        plant_log(&c->plant, fmi2Error, "logStatusError", "hanging in fmi2Instantiate, busy loop (mode hang_in_instantiate)");
        spin_forever();
    }
    return c;
}

void fmi2FreeInstance(fmi2Component component) {
    Instance *c = (Instance *)component;
    fmi2CallbackFreeMemory free_memory;
    if (c == NULL) return;
    plant_after_fatal(&c->plant, "fmi2FreeInstance", fmi2Fatal);
    if (plant_get_mode(&c->plant) == MODE_CRASH_IN_FREE) {
        plant_log(&c->plant, fmi2Error, "logStatusError", "SIGSEGV in fmi2FreeInstance (mode crash_in_free)");
        crash_now();
    }
    free_memory = c->callbacks.freeMemory;
    free_memory(c->instance_name);
    free_memory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = (Instance *)component;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    CHECK_INSTANCE(c, "fmi2SetupExperiment");
    if (c->plant.phase != PH_INSTANTIATED) return error2(c, "%s called in the wrong state (t = %g)", "fmi2SetupExperiment", c->plant.time);
    c->plant.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component) {
    Instance *c = (Instance *)component;
    CHECK_INSTANCE(c, "fmi2EnterInitializationMode");
    if (c->plant.phase != PH_INSTANTIATED) return error2(c, "%s called in the wrong state (t = %g)", "fmi2EnterInitializationMode", c->plant.time);
    c->plant.phase = PH_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
    Instance *c = (Instance *)component;
    CHECK_INSTANCE(c, "fmi2ExitInitializationMode");
    if (c->plant.phase != PH_INIT) return error2(c, "%s called in the wrong state (t = %g)", "fmi2ExitInitializationMode", c->plant.time);
    plant_start(&c->plant);
    plant_log(&c->plant, fmi2OK, "logEvents", "initialised, mode %s, fault_time %g, slow_ms %g",
              mode_name(c->plant.mode), c->plant.fault_time, c->plant.slow_ms);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component component) {
    Instance *c = (Instance *)component;
    CHECK_INSTANCE(c, "fmi2Terminate");
    c->plant.phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component component) {
    Instance *c = (Instance *)component;
    CHECK_INSTANCE(c, "fmi2Reset");
    return error2(c, "%s is not supported (t = %g)", "fmi2Reset", c->plant.time);
}

static int valid_real(unsigned vr) { return is_output(vr) || is_input(vr) || is_real_parameter(vr); }

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *c = (Instance *)component;
    size_t i;
    CHECK_INSTANCE(c, "fmi2GetReal");
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (!valid_real(vr[i])) return error2(c, "%s: no Real variable with value reference %g", "fmi2GetReal", (double)vr[i]);
        value[i] = plant_get_real(&c->plant, vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *c = (Instance *)component;
    size_t i;
    CHECK_INSTANCE(c, "fmi2SetReal");
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (is_settable_before_start(vr[i])) {
            if (c->plant.phase != PH_INSTANTIATED && c->plant.phase != PH_INIT)
                return error2(c, "%s: parameter or state start value with value reference %g is fixed after initialisation", "fmi2SetReal", (double)vr[i]);
        } else if (!is_input(vr[i])) {
            return error2(c, "%s: value reference %g cannot be set", "fmi2SetReal", (double)vr[i]);
        }
        c->plant.values[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *c = (Instance *)component;
    size_t i;
    CHECK_INSTANCE(c, "fmi2GetInteger");
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR_FAULT_MODE) return error2(c, "%s: no Integer variable with value reference %g", "fmi2GetInteger", (double)vr[i]);
        value[i] = plant_get_mode(&c->plant);
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *c = (Instance *)component;
    size_t i;
    CHECK_INSTANCE(c, "fmi2SetInteger");
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR_FAULT_MODE) return error2(c, "%s: no Integer variable with value reference %g", "fmi2SetInteger", (double)vr[i]);
        if (c->plant.phase != PH_INSTANTIATED && c->plant.phase != PH_INIT)
            return error2(c, "%s: fault_mode is fixed after initialisation (value reference %g)", "fmi2SetInteger", (double)vr[i]);
        if (value[i] >= N_MODES) return error2(c, "%s: fault_mode %g out of range", "fmi2SetInteger", (double)value[i]);
        c->plant.mode_parameter = value[i] < 0 ? -1 : value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *c = (Instance *)component;
    (void)vr; (void)value;
    CHECK_INSTANCE(c, "fmi2GetBoolean");
    return nvr == 0 ? fmi2OK : error2(c, "%s: no Boolean variables (nvr = %g)", "fmi2GetBoolean", (double)nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *c = (Instance *)component;
    (void)vr; (void)value;
    CHECK_INSTANCE(c, "fmi2SetBoolean");
    return nvr == 0 ? fmi2OK : error2(c, "%s: no Boolean variables (nvr = %g)", "fmi2SetBoolean", (double)nvr);
}
fmi2Status fmi2GetString(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *c = (Instance *)component;
    (void)vr; (void)value;
    CHECK_INSTANCE(c, "fmi2GetString");
    return nvr == 0 ? fmi2OK : error2(c, "%s: no String variables (nvr = %g)", "fmi2GetString", (double)nvr);
}
fmi2Status fmi2SetString(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *c = (Instance *)component;
    (void)vr; (void)value;
    CHECK_INSTANCE(c, "fmi2SetString");
    return nvr == 0 ? fmi2OK : error2(c, "%s: no String variables (nvr = %g)", "fmi2SetString", (double)nvr);
}

/* FMU state, directional and input derivatives: declared unsupported in the XML. */
#define UNSUPPORTED(name) \
    do { \
        Instance *c = (Instance *)component; \
        CHECK_INSTANCE(c, name); \
        return error2(c, "%s is not supported (t = %g)", name, c->plant.time); \
    } while (0)

fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate *s) { (void)s; UNSUPPORTED("fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate s) { (void)s; UNSUPPORTED("fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate *s) { (void)s; UNSUPPORTED("fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate s, size_t *n) { (void)s; (void)n; UNSUPPORTED("fmi2SerializedFMUstateSize"); }
fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)s; (void)b; (void)n; UNSUPPORTED("fmi2SerializeFMUstate"); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)b; (void)n; (void)s; UNSUPPORTED("fmi2DeSerializeFMUstate"); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference vu[], size_t nu, const fmi2ValueReference vk[], size_t nk, const fmi2Real dvk[], fmi2Real dvu[]) {
    (void)vu; (void)nu; (void)vk; (void)nk; (void)dvk; (void)dvu;
    UNSUPPORTED("fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    UNSUPPORTED("fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    UNSUPPORTED("fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = (Instance *)component;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL) return fmi2Error;
    switch (plant_do_step(&c->plant, currentCommunicationPoint, communicationStepSize, "fmi2DoStep",
                          fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal)) {
    case STEP_OK: return fmi2OK;
    case STEP_WARNING: return fmi2Warning;
    case STEP_DISCARD: return fmi2Discard;
    case STEP_ERROR: return fmi2Error;
    default: return fmi2Fatal;
    }
}

fmi2Status fmi2CancelStep(fmi2Component component) {
    Instance *c = (Instance *)component;
    CHECK_INSTANCE(c, "fmi2CancelStep");
    return error2(c, "%s: doStep never returns fmi2Pending (t = %g)", "fmi2CancelStep", c->plant.time);
}

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status *value) {
    Instance *c = (Instance *)component;
    CHECK_INSTANCE(c, "fmi2GetStatus");
    if (value == NULL) return fmi2Error;
    if (s != fmi2DoStepStatus) return fmi2Discard;
    *value = c->plant.terminated ? fmi2Discard : c->plant.phase == PH_ERROR ? fmi2Error : fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = (Instance *)component;
    CHECK_INSTANCE(c, "fmi2GetRealStatus");
    if (value == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = c->plant.last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind s, fmi2Integer *value) {
    Instance *c = (Instance *)component;
    (void)s; (void)value;
    CHECK_INSTANCE(c, "fmi2GetIntegerStatus");
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *c = (Instance *)component;
    CHECK_INSTANCE(c, "fmi2GetBooleanStatus");
    if (value == NULL) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = c->plant.terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind s, fmi2String *value) {
    Instance *c = (Instance *)component;
    CHECK_INSTANCE(c, "fmi2GetStringStatus");
    if (value == NULL) return fmi2Error;
    if (s != fmi2PendingStatus) return fmi2Discard;
    *value = "not pending";
    return fmi2OK;
}
