/* MeStatusPlant, FMI 3.0 Model Exchange glue; the behaviour is in me_status_core.h.
 *
 * Only the types of the FMI 3 headers are included, not the prototypes, so that the
 * functions this FMU does not offer can be stubs returning fmi3Error (3) without
 * spelling out their argument lists: fmpy binds every FMI 3 function on load.
 */
#include <stdbool.h>
#include "fmi3FunctionTypes.h"
#include "me_status_core.h"

typedef struct {
    Plant plant;  /* first: a Plant* is the instance */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log_message;
} Instance;

#define PL (&((Instance *)c)->plant)

static void log_fmi3(void *plant, int status, const char *category, const char *message) {
    Instance *c = (Instance *)plant;
    if (c->log_message) c->log_message(c->env, (fmi3Status)status, category, message);
}

const char *fmi3GetVersion(void) { return "3.0"; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cats[]) { return fmi3OK; }

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
                                          fmi3Boolean logging, fmi3InstanceEnvironment env, fmi3LogMessageCallback log_message) {
    trace("Instantiate");
    Instance *c = calloc(1, sizeof(Instance));
    if (c == NULL) return NULL;
    c->env = env;
    c->log_message = log_message;
    c->plant.log = log_fmi3;
    plant_init(&c->plant, name);
    return c;
}
void fmi3FreeInstance(fmi3Instance c) { trace("FreeInstance"); free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tol_defined, fmi3Float64 tol, fmi3Float64 t0,
                                       fmi3Boolean stop_defined, fmi3Float64 stop) {
    trace("EnterInitializationMode");
    PL->t = t0;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { trace("ExitInitializationMode"); plant_exit_initialization(PL); return fmi3OK; }
fmi3Status fmi3EnterEventMode(fmi3Instance c) { trace_value("EnterEventMode", PL->t, 0); return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { trace("Terminate"); return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { return fmi3OK; }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 value[], size_t nv) {
    for (size_t i = 0; i < n; i++) if (plant_get_real(PL, vr[i], &value[i])) return fmi3Error;
    trace_value("GetReal", PL->t, 0);
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 value[], size_t nv) {
    for (size_t i = 0; i < n; i++) if (plant_set_real(PL, vr[i], value[i])) return fmi3Error;
    trace_value("SetReal", PL->u, 0);
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Int32 value[], size_t nv) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 10) return fmi3Error; value[i] = PL->mode; }
    return fmi3OK;
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Int32 value[], size_t nv) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 10) return fmi3Error; PL->mode = value[i]; }
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *need_update, fmi3Boolean *terminate,
                                    fmi3Boolean *nominals_changed, fmi3Boolean *values_changed,
                                    fmi3Boolean *next_defined, fmi3Float64 *next_time) {
    int defined;
    plant_update_discrete_states(PL, &defined, next_time);
    *need_update = false;
    *terminate = false;
    *nominals_changed = false;
    *values_changed = true;
    *next_defined = defined ? true : false;
    return fmi3OK;
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { trace("EnterContinuousTimeMode"); return fmi3OK; }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean no_prior, fmi3Boolean *enter_event, fmi3Boolean *terminate) {
    int enter, term;
    fmi3Status status = (fmi3Status)plant_completed_step(PL, &enter, &term);
    *enter_event = enter ? true : false;
    *terminate = term ? true : false;
    return status;
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { return (fmi3Status)plant_set_time(PL, t); }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) { return (fmi3Status)plant_set_states(PL, x, nx); }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx) { return (fmi3Status)plant_derivatives(PL, dx, nx); }
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t ni) { return ni ? fmi3Error : fmi3OK; }
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) { return (fmi3Status)plant_get_states(PL, x, nx); }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x_nominal[], size_t nx) {
    for (size_t i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi3OK;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { *n = 0; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { *n = 2; return fmi3OK; }

/* not offered */
int fmi3ActivateModelPartition(void) { return 3; }
int fmi3DeserializeFMUState(void) { return 3; }
int fmi3DoStep(void) { return 3; }
int fmi3EnterConfigurationMode(void) { return 3; }
int fmi3EnterStepMode(void) { return 3; }
int fmi3EvaluateDiscreteStates(void) { return 3; }
int fmi3ExitConfigurationMode(void) { return 3; }
int fmi3FreeFMUState(void) { return 3; }
int fmi3GetAdjointDerivative(void) { return 3; }
int fmi3GetBinary(void) { return 3; }
int fmi3GetBoolean(void) { return 3; }
int fmi3GetClock(void) { return 3; }
int fmi3GetDirectionalDerivative(void) { return 3; }
int fmi3GetFMUState(void) { return 3; }
int fmi3GetFloat32(void) { return 3; }
int fmi3GetInt16(void) { return 3; }
int fmi3GetInt64(void) { return 3; }
int fmi3GetInt8(void) { return 3; }
int fmi3GetIntervalDecimal(void) { return 3; }
int fmi3GetIntervalFraction(void) { return 3; }
int fmi3GetNumberOfVariableDependencies(void) { return 3; }
int fmi3GetOutputDerivatives(void) { return 3; }
int fmi3GetShiftDecimal(void) { return 3; }
int fmi3GetShiftFraction(void) { return 3; }
int fmi3GetString(void) { return 3; }
int fmi3GetUInt16(void) { return 3; }
int fmi3GetUInt32(void) { return 3; }
int fmi3GetUInt64(void) { return 3; }
int fmi3GetUInt8(void) { return 3; }
int fmi3GetVariableDependencies(void) { return 3; }
int fmi3InstantiateCoSimulation(void) { return 3; }
int fmi3InstantiateScheduledExecution(void) { return 3; }
int fmi3SerializeFMUState(void) { return 3; }
int fmi3SerializedFMUStateSize(void) { return 3; }
int fmi3SetBinary(void) { return 3; }
int fmi3SetBoolean(void) { return 3; }
int fmi3SetClock(void) { return 3; }
int fmi3SetFMUState(void) { return 3; }
int fmi3SetFloat32(void) { return 3; }
int fmi3SetInt16(void) { return 3; }
int fmi3SetInt64(void) { return 3; }
int fmi3SetInt8(void) { return 3; }
int fmi3SetIntervalDecimal(void) { return 3; }
int fmi3SetIntervalFraction(void) { return 3; }
int fmi3SetShiftDecimal(void) { return 3; }
int fmi3SetShiftFraction(void) { return 3; }
int fmi3SetString(void) { return 3; }
int fmi3SetUInt16(void) { return 3; }
int fmi3SetUInt32(void) { return 3; }
int fmi3SetUInt64(void) { return 3; }
int fmi3SetUInt8(void) { return 3; }
