/* StatusPlant: an FMI 2.0 Co-Simulation FMU that returns a chosen status, for the
 * adapter's status handling (tests/test_fmi_status.py).
 *
 * Dynamics: a double integrator d'' = u (theta = theta_dot = 0), explicit Euler per
 * doStep. Integer parameter `mode` (vr 10): 0 normal; 1 every doStep from t >= 0.02 s
 * logs a Warning and returns fmi2Warning; 2 the doStep from t >= 0.03 s returns
 * fmi2Discard with fmi2Terminated = true and fmi2LastSuccessfulTime = t; 3 the doStep
 * from t >= 0.03 s returns fmi2Fatal. When the environment variable STATUS_PLANT_TRACE
 * names a file, every FMI call appends its name (and the status returned by doStep)
 * there, so a test can check that nothing is called after Fatal.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    const fmi2CallbackFunctions *cb;
    char name[64];
    double x, v, u, f, tau, t;
    int mode, terminated;
} Plant;

static void trace(const char *what) {
    const char *path = getenv("STATUS_PLANT_TRACE");
    if (path == NULL) return;
    FILE *f = fopen(path, "a");
    if (f) { fputs(what, f); fputc('\n', f); fclose(f); }
}

#define P ((Plant *)c)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { trace("fmi2SetDebugLogging"); return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    trace("fmi2Instantiate");
    Plant *p = calloc(1, sizeof(Plant));
    if (p == NULL) return NULL;
    p->cb = cb;
    strncpy(p->name, name ? name : "status", sizeof p->name - 1);
    return p;
}
void fmi2FreeInstance(fmi2Component c) { trace("fmi2FreeInstance"); free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real t0, fmi2Boolean stop_defined, fmi2Real stop) { trace("fmi2SetupExperiment"); P->t = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { trace("fmi2EnterInitializationMode"); return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { trace("fmi2ExitInitializationMode"); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { trace("fmi2Terminate"); return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { trace("fmi2Reset"); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    trace("fmi2GetReal");
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: value[i] = P->x; break;
        case 2: value[i] = P->v; break;
        case 1: case 3: value[i] = 0.0; break;
        case 4: value[i] = P->u; break;
        case 5: value[i] = P->f; break;
        case 6: value[i] = P->tau; break;
        default: return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    trace("fmi2SetReal");
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 4) P->u = value[i];
        else if (vr[i] == 5) P->f = value[i];
        else if (vr[i] == 6) P->tau = value[i];
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    trace("fmi2GetInteger");
    for (size_t i = 0; i < n; i++) { if (vr[i] != 10) return fmi2Error; value[i] = P->mode; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    trace("fmi2SetInteger");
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
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Plant *p = P;
    if (p->mode == 2 && t >= 0.03 - 1e-12) {
        trace("fmi2DoStep->Discard");
        p->terminated = 1;
        p->cb->logger(p->cb->componentEnvironment, p->name, fmi2Discard, "logStatusDiscard", "end stop reached at t = %g", t);
        return fmi2Discard;
    }
    if (p->mode == 3 && t >= 0.03 - 1e-12) {
        trace("fmi2DoStep->Fatal");
        p->cb->logger(p->cb->componentEnvironment, p->name, fmi2Fatal, "logStatusFatal", "memory corrupted at t = %g", t);
        return fmi2Fatal;
    }
    trace("fmi2DoStep");
    p->x += h * p->v;
    p->v += h * p->u;
    p->t = t + h;
    if (p->mode == 1 && t >= 0.02 - 1e-12) {
        p->cb->logger(p->cb->componentEnvironment, p->name, fmi2Warning, "logStatusWarning", "step from t = %g is inaccurate", t);
        return fmi2Warning;
    }
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    trace("fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = P->t;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    trace("fmi2GetBooleanStatus");
    if (s != fmi2Terminated) return fmi2Discard;
    *v = P->terminated ? fmi2True : fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { return fmi2Discard; }
