/* MeStatusPlant: an FMI 2.0 Model Exchange FMU that returns chosen statuses and raises
 * events, for the compiled closed loop's hand-back to the ME integrator
 * (tests/test_compiled_loop_me.py).
 *
 * Dynamics: a 20 kg cart, d'' = u / 20 (theta = theta_dot = 0), states (d, d_dot).
 * Integer parameter `mode` (vr 10):
 *   0 normal;
 *   1 fmi2GetDerivatives logs a Warning and returns fmi2Warning for 0.02 <= t <= 0.03;
 *   2 fmi2CompletedIntegratorStep asks to terminate the simulation at t >= 0.035;
 *   3 fmi2GetDerivatives logs an error and returns fmi2Error at t >= 0.035;
 *   4 events: time events at t = 0.0255 and 0.0655 reverse d_dot; the first
 *     fmi2CompletedIntegratorStep at t >= 0.045 asks for event mode, whose event adds
 *     0.01 to d; after the second time event no next event time is defined;
 *   5 fmi2CompletedIntegratorStep logs a Warning and returns fmi2Warning for
 *     0.02 <= t <= 0.03;
 *   6 fmi2GetDerivatives returns fmi2Fatal at t >= 0.035.
 * When the environment variable STATUS_PLANT_TRACE names a file, every FMI call appends
 * its name, its time or state arguments (%.17g) and the status it returns there, so a
 * test can compare the exact call sequences of two runs.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    const fmi2CallbackFunctions *cb;
    char name[64];
    double x, v, u, f, tau, t;
    double next_event;  /* < 0: none */
    int mode, step_event_done, step_event_pending;
} Plant;

static FILE *trace_file(void) {
    const char *path = getenv("STATUS_PLANT_TRACE");
    return path == NULL ? NULL : fopen(path, "a");
}
static void trace(const char *what) {
    FILE *f = trace_file();
    if (f) { fprintf(f, "%s\n", what); fclose(f); }
}
static void trace_value(const char *what, double a, int status) {
    FILE *f = trace_file();
    if (f) { fprintf(f, "%s %.17g ->%d\n", what, a, status); fclose(f); }
}
static void trace_pair(const char *what, double a, double b, int status) {
    FILE *f = trace_file();
    if (f) { fprintf(f, "%s %.17g %.17g ->%d\n", what, a, b, status); fclose(f); }
}

#define P ((Plant *)c)
#define EPS 1e-12
#define INV_MASS 0.05

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    trace("fmi2Instantiate");
    Plant *p = calloc(1, sizeof(Plant));
    if (p == NULL) return NULL;
    p->cb = cb;
    p->next_event = -1.0;
    strncpy(p->name, name ? name : "me_status", sizeof p->name - 1);
    return p;
}
void fmi2FreeInstance(fmi2Component c) { trace("fmi2FreeInstance"); free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real t0, fmi2Boolean stop_defined, fmi2Real stop) { P->t = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { trace("fmi2EnterInitializationMode"); return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    trace("fmi2ExitInitializationMode");
    if (P->mode == 4) P->next_event = 0.0255;
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { trace("fmi2Terminate"); return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: value[i] = P->x; break;
        case 2: value[i] = P->v; break;
        case 1: case 3: value[i] = 0.0; break;
        case 4: value[i] = P->u; break;
        case 5: value[i] = P->f; break;
        case 6: value[i] = P->tau; break;
        case 7: value[i] = P->v; break;   /* der(d) */
        case 8: value[i] = INV_MASS * P->u; break;   /* der(d_dot) */
        default: return fmi2Error;
        }
    }
    trace_value("fmi2GetReal", P->t, 0);
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 4) P->u = value[i];
        else if (vr[i] == 5) P->f = value[i];
        else if (vr[i] == 6) P->tau = value[i];
        else return fmi2Error;
    }
    trace_value("fmi2SetReal", P->u, 0);
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 10) return fmi2Error; value[i] = P->mode; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 10) return fmi2Error; P->mode = value[i]; }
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

/* Model Exchange */
fmi2Status fmi2EnterEventMode(fmi2Component c) { trace_value("fmi2EnterEventMode", P->t, 0); return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Plant *p = P;
    if (p->next_event >= 0.0 && p->t >= p->next_event - EPS) {
        p->v = -p->v;
        p->next_event = p->next_event < 0.05 ? 0.0655 : -1.0;
    }
    if (p->step_event_pending) {
        p->x += 0.01;
        p->step_event_pending = 0;
    }
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2True;
    info->nextEventTimeDefined = p->next_event >= 0.0 ? fmi2True : fmi2False;
    info->nextEventTime = p->next_event >= 0.0 ? p->next_event : 0.0;
    trace_pair("fmi2NewDiscreteStates", p->t, p->next_event, 0);
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { trace("fmi2EnterContinuousTimeMode"); return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_prior, fmi2Boolean *enter_event, fmi2Boolean *terminate) {
    Plant *p = P;
    fmi2Status status = fmi2OK;
    *enter_event = fmi2False;
    *terminate = fmi2False;
    if (p->mode == 2 && p->t >= 0.035 - EPS) *terminate = fmi2True;
    if (p->mode == 4 && !p->step_event_done && p->t >= 0.045 - EPS) {
        p->step_event_done = p->step_event_pending = 1;
        *enter_event = fmi2True;
    }
    if (p->mode == 5 && p->t >= 0.02 - EPS && p->t <= 0.03 + EPS) {
        p->cb->logger(p->cb->componentEnvironment, p->name, fmi2Warning, "logStatusWarning", "step to t = %g is inaccurate", p->t);
        status = fmi2Warning;
    }
    trace_pair("fmi2CompletedIntegratorStep", p->t, (double)(*enter_event + 2 * *terminate), status);
    return status;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { P->t = t; trace_value("fmi2SetTime", t, 0); return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    if (nx != 2) return fmi2Error;
    P->x = x[0];
    P->v = x[1];
    trace_pair("fmi2SetContinuousStates", x[0], x[1], 0);
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Plant *p = P;
    fmi2Status status = fmi2OK;
    if (nx != 2) return fmi2Error;
    dx[0] = p->v;
    dx[1] = INV_MASS * p->u;
    if (p->mode == 1 && p->t >= 0.02 - EPS && p->t <= 0.03 + EPS) {
        p->cb->logger(p->cb->componentEnvironment, p->name, fmi2Warning, "logStatusWarning", "derivatives at t = %g are inaccurate", p->t);
        status = fmi2Warning;
    }
    if ((p->mode == 3 || p->mode == 6) && p->t >= 0.035 - EPS) {
        status = p->mode == 3 ? fmi2Error : fmi2Fatal;
        p->cb->logger(p->cb->componentEnvironment, p->name, status, "logStatusError", "derivatives failed at t = %g", p->t);
    }
    trace_pair("fmi2GetDerivatives", dx[0], dx[1], status);
    return status;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t ni) { return ni ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    if (nx != 2) return fmi2Error;
    x[0] = P->x;
    x[1] = P->v;
    trace_pair("fmi2GetContinuousStates", x[0], x[1], 0);
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    for (size_t i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}
