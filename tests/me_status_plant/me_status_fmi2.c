/* MeStatusPlant, FMI 2.0 Model Exchange glue; the behaviour is in me_status_core.h. */
#include "fmi2Functions.h"
#include "me_status_core.h"

typedef struct {
    Plant plant;  /* first: a Plant* is the instance */
    const fmi2CallbackFunctions *cb;
} Instance;

#define I ((Instance *)c)
#define PL (&I->plant)

static void log_fmi2(void *plant, int status, const char *category, const char *message) {
    Instance *c = (Instance *)plant;
    c->cb->logger(c->cb->componentEnvironment, c->plant.name, (fmi2Status)status, category, message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    trace("Instantiate");
    Instance *c = calloc(1, sizeof(Instance));
    if (c == NULL) return NULL;
    c->cb = cb;
    c->plant.log = log_fmi2;
    plant_init(&c->plant, name);
    return c;
}
void fmi2FreeInstance(fmi2Component c) { trace("FreeInstance"); free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real t0, fmi2Boolean stop_defined, fmi2Real stop) { PL->t = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { trace("EnterInitializationMode"); return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { trace("ExitInitializationMode"); plant_exit_initialization(PL); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { trace("Terminate"); return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    for (size_t i = 0; i < n; i++) if (plant_get_real(PL, vr[i], &value[i])) return fmi2Error;
    trace_value("GetReal", PL->t, 0);
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    for (size_t i = 0; i < n; i++) if (plant_set_real(PL, vr[i], value[i])) return fmi2Error;
    trace_value("SetReal", PL->u, 0);
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 10) return fmi2Error; value[i] = PL->mode; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 10) return fmi2Error; PL->mode = value[i]; }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na, const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real r[]) { return fmi2Error; }

fmi2Status fmi2EnterEventMode(fmi2Component c) { trace_value("EnterEventMode", PL->t, 0); return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    int next_defined;
    double next_time;
    plant_update_discrete_states(PL, &next_defined, &next_time);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2True;
    info->nextEventTimeDefined = next_defined ? fmi2True : fmi2False;
    info->nextEventTime = next_time;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { trace("EnterContinuousTimeMode"); return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_prior, fmi2Boolean *enter_event, fmi2Boolean *terminate) {
    int enter, term;
    fmi2Status status = (fmi2Status)plant_completed_step(PL, &enter, &term);
    *enter_event = enter ? fmi2True : fmi2False;
    *terminate = term ? fmi2True : fmi2False;
    return status;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { return (fmi2Status)plant_set_time(PL, t); }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) { return (fmi2Status)plant_set_states(PL, x, nx); }
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) { return (fmi2Status)plant_derivatives(PL, dx, nx); }
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t ni) { return ni ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) { return (fmi2Status)plant_get_states(PL, x, nx); }
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    for (size_t i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}
