/*
 * VendorCart: a vendor-style cart-pendulum plant, FMI 2.0 Model Exchange only.
 *
 * It stands for a plant FMU from another tool: its own variable names and units
 * (cart position in mm, angle in degrees, a force input named F_motor, a disturbance
 * torque in N.mm, parameters named m_cart, m_pole, ...), but the same physics as the
 * project's CartPendulum FMU, eq. (1) of Chen et al., Actuators 2025, 14, 245
 * (spec: shared/spec/plant.md), so a test can check that the master tracks it as well
 * as ours once the variable mapping converts the units.
 *
 * States (FMU units): x_mm [mm], phi_deg [deg], v_mm_s [mm/s], omega_deg_s [deg/s].
 * They are outputs with initial="exact": their start values, set before initialisation
 * ends (fmi2SetReal in Instantiated or Initialization Mode), are the initial state, as
 * for the Reference FMUs' VanDerPol. The equations are evaluated in SI and the
 * derivatives converted back.
 *
 * Standalone C99, no dependency beyond the FMI 2.0 headers.
 */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define MODEL_GUID "{5f0c6a52-2b7e-4a61-9d0e-3c1a2b4d5e6f}"

#define PI 3.14159265358979323846
#define MM_TO_M 1.0e-3
#define DEG_TO_RAD (PI / 180.0)
#define NMM_TO_NM 1.0e-3

/* value references; must match modelDescription.xml (written by build.py) */
enum {
    VR_X_MM = 0, VR_PHI_DEG = 1, VR_V_MM_S = 2, VR_OMEGA_DEG_S = 3,
    VR_DER_X_MM = 4, VR_DER_PHI_DEG = 5, VR_DER_V_MM_S = 6, VR_DER_OMEGA_DEG_S = 7,
    VR_F_MOTOR = 8, VR_F_LOAD = 9, VR_M_LOAD = 10,
    VR_M_CART = 20, VR_M_POLE = 21, VR_L_COM = 22, VR_J_POLE = 23,
    VR_B_CART = 24, VR_B_POLE = 25, VR_G_ACC = 26,
    N_VR = 27
};

#define N_STATES 4

typedef enum { ST_INSTANTIATED, ST_INIT, ST_EVENT, ST_CONTINUOUS, ST_TERMINATED, ST_ERROR } Phase;

typedef struct {
    fmi2CallbackFunctions callbacks;
    char *instance_name;
    fmi2Boolean logging_on;
    Phase phase;
    double time;
    double values[N_VR];   /* indexed by value reference; holes unused */
    fmi2Boolean valid[N_VR];
} Model;

static void log_msg(Model *m, fmi2Status status, const char *category, const char *fmt, ...) {
    char buffer[512];
    va_list args;
    if (m == NULL || m->callbacks.logger == NULL) return;
    if (status == fmi2OK && !m->logging_on) return;
    va_start(args, fmt);
    vsnprintf(buffer, sizeof buffer, fmt, args);
    va_end(args);
    /* pass the formatted text as an argument, never as the format string */
    m->callbacks.logger(m->callbacks.componentEnvironment, m->instance_name, status,
                        category, "%s", buffer);
}

static fmi2Status fail(Model *m, const char *function, const char *fmt, const char *detail, double value) {
    char text[400];
    snprintf(text, sizeof text, fmt, detail, value);
    log_msg(m, fmi2Error, "logStatusError", "%s: %s", function, text);
    return fmi2Error;
}

static void set_defaults(Model *m) {
    int i;
    for (i = 0; i < N_VR; i++) { m->values[i] = 0.0; m->valid[i] = fmi2False; }
    for (i = VR_X_MM; i <= VR_M_LOAD; i++) m->valid[i] = fmi2True;
    for (i = VR_M_CART; i <= VR_G_ACC; i++) m->valid[i] = fmi2True;
    m->values[VR_M_CART] = 18.04;
    m->values[VR_M_POLE] = 4.06;
    m->values[VR_L_COM] = 0.2;
    m->values[VR_J_POLE] = 0.14;
    m->values[VR_B_CART] = 44.84;
    m->values[VR_B_POLE] = 0.0015;
    m->values[VR_G_ACC] = 9.81;
}

static int is_parameter(fmi2ValueReference vr) { return vr >= VR_M_CART && vr <= VR_G_ACC; }
static int is_state(fmi2ValueReference vr) { return vr <= VR_OMEGA_DEG_S; }
static int is_input(fmi2ValueReference vr) { return vr >= VR_F_MOTOR && vr <= VR_M_LOAD; }

/* Check the parameters; on a bad one log it and return fmi2Error. */
static fmi2Status check_parameters(Model *m, const char *function) {
    static const struct { int vr; const char *name; int positive; } checks[] = {
        {VR_M_CART, "m_cart", 1}, {VR_M_POLE, "m_pole", 1}, {VR_L_COM, "l_com", 1},
        {VR_J_POLE, "J_pole", 1}, {VR_B_CART, "b_cart", 0}, {VR_B_POLE, "b_pole", 0},
        {VR_G_ACC, "g_acc", 0},
    };
    size_t i;
    for (i = 0; i < sizeof checks / sizeof checks[0]; i++) {
        double v = m->values[checks[i].vr];
        if (!isfinite(v)) return fail(m, function, "parameter %s = %g is not finite", checks[i].name, v);
        if (checks[i].positive && !(v > 0.0))
            return fail(m, function, "parameter %s = %g must be > 0", checks[i].name, v);
        if (!checks[i].positive && v < 0.0)
            return fail(m, function, "parameter %s = %g must be >= 0", checks[i].name, v);
    }
    return fmi2OK;
}

/* Eq. (1) in SI; derivatives written back in the FMU's units. */
static fmi2Status compute_derivatives(Model *m, const char *function) {
    const double *v = m->values;
    double d_dot = v[VR_V_MM_S] * MM_TO_M;
    double theta = v[VR_PHI_DEG] * DEG_TO_RAD;
    double theta_dot = v[VR_OMEGA_DEG_S] * DEG_TO_RAD;
    double Mc = v[VR_M_CART], Mp = v[VR_M_POLE], lg = v[VR_L_COM], Ir = v[VR_J_POLE];
    double eta_c = v[VR_B_CART], eta_p = v[VR_B_POLE], g = v[VR_G_ACC];
    double force = v[VR_F_MOTOR] + v[VR_F_LOAD];
    double torque = v[VR_M_LOAD] * NMM_TO_NM;
    double c = cos(theta), s = sin(theta);
    double m11 = Mc + Mp, m12 = Mp * lg * c, m22 = Ir + Mp * lg * lg;
    double r1 = force - eta_c * d_dot + Mp * lg * theta_dot * theta_dot * s;
    double r2 = torque - eta_p * theta_dot - Mp * g * lg * s;
    double det = m11 * m22 - m12 * m12;
    double d_ddot = (m22 * r1 - m12 * r2) / det;
    double theta_ddot = (m11 * r2 - m12 * r1) / det;
    int i;
    for (i = VR_X_MM; i <= VR_M_LOAD; i++)
        if (!isfinite(v[i])) return fail(m, function, "%s = %g is not finite", i <= VR_OMEGA_DEG_S ? "a state" : "an input", v[i]);
    m->values[VR_DER_X_MM] = v[VR_V_MM_S];
    m->values[VR_DER_PHI_DEG] = v[VR_OMEGA_DEG_S];
    m->values[VR_DER_V_MM_S] = d_ddot / MM_TO_M;
    m->values[VR_DER_OMEGA_DEG_S] = theta_ddot / DEG_TO_RAD;
    return fmi2OK;
}

/* ---------------------------------------------------------------- common API */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    (void)nCategories; (void)categories;
    if (c == NULL) return fmi2Error;
    ((Model *)c)->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Model *m;
    (void)fmuResourceLocation; (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) return NULL;
    if (instanceName == NULL || instanceName[0] == '\0') {
        if (functions->logger) functions->logger(functions->componentEnvironment, "VendorCart", fmi2Error, "logStatusError", "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (fmuType != fmi2ModelExchange) {
        if (functions->logger) functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", "fmi2Instantiate: VendorCart supports Model Exchange only");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (functions->logger) functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", "fmi2Instantiate: wrong GUID %s, expected %s", fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    m = (Model *)functions->allocateMemory(1, sizeof(Model));
    if (m == NULL) return NULL;
    m->instance_name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    if (m->instance_name == NULL) { functions->freeMemory(m); return NULL; }
    strcpy(m->instance_name, instanceName);
    m->callbacks = *functions;
    m->logging_on = loggingOn;
    m->phase = ST_INSTANTIATED;
    m->time = 0.0;
    set_defaults(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    Model *m = (Model *)c;
    fmi2CallbackFreeMemory free_memory;
    if (m == NULL) return;
    free_memory = m->callbacks.freeMemory;
    free_memory(m->instance_name);
    free_memory(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Model *m = (Model *)c;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (m == NULL) return fmi2Error;
    if (m->phase != ST_INSTANTIATED) return fail(m, "fmi2SetupExperiment", "%s (time %g)", "called in the wrong state", m->time);
    m->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    if (m->phase != ST_INSTANTIATED) return fail(m, "fmi2EnterInitializationMode", "%s (time %g)", "called in the wrong state", m->time);
    m->phase = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Model *m = (Model *)c;
    fmi2Status status;
    if (m == NULL) return fmi2Error;
    if (m->phase != ST_INIT) return fail(m, "fmi2ExitInitializationMode", "%s (time %g)", "called in the wrong state", m->time);
    status = check_parameters(m, "fmi2ExitInitializationMode");
    if (status != fmi2OK) { m->phase = ST_ERROR; return status; }
    status = compute_derivatives(m, "fmi2ExitInitializationMode");
    if (status != fmi2OK) { m->phase = ST_ERROR; return status; }
    m->phase = ST_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    m->phase = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    m->phase = ST_INSTANTIATED;
    m->time = 0.0;
    set_defaults(m);
    return fmi2OK;
}

static fmi2Status check_vr(Model *m, const char *function, fmi2ValueReference vr) {
    if (vr >= N_VR || !m->valid[vr])
        return fail(m, function, "%s %g", "unknown value reference", (double)vr);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Model *m = (Model *)c;
    size_t i;
    if (m == NULL) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    if (m->phase == ST_INIT || m->phase == ST_CONTINUOUS || m->phase == ST_EVENT) {
        if (compute_derivatives(m, "fmi2GetReal") != fmi2OK) return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        if (check_vr(m, "fmi2GetReal", vr[i]) != fmi2OK) return fmi2Error;
        value[i] = m->values[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Model *m = (Model *)c;
    size_t i;
    if (m == NULL) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (check_vr(m, "fmi2SetReal", vr[i]) != fmi2OK) return fmi2Error;
        if (is_parameter(vr[i])) {
            if (m->phase != ST_INSTANTIATED && m->phase != ST_INIT)
                return fail(m, "fmi2SetReal", "%s (value reference %g) is a fixed parameter, settable only before initialisation ends", "parameter", (double)vr[i]);
        } else if (is_state(vr[i])) {
            if (m->phase != ST_INSTANTIATED && m->phase != ST_INIT)
                return fail(m, "fmi2SetReal", "%s (value reference %g) takes a start value only before initialisation ends", "state", (double)vr[i]);
        } else if (!is_input(vr[i])) {
            return fail(m, "fmi2SetReal", "%s (value reference %g) cannot be set", "variable", (double)vr[i]);
        }
        if (!isfinite(value[i]))
            return fail(m, "fmi2SetReal", "%s (value reference %g) set to a non-finite value", "variable", (double)vr[i]);
        m->values[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr; (void)value;
    return nvr == 0 ? fmi2OK : fail((Model *)c, "fmi2GetInteger", "%s %g", "VendorCart has no Integer variables; nvr =", (double)nvr);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr == 0 ? fmi2OK : fail((Model *)c, "fmi2GetBoolean", "%s %g", "VendorCart has no Boolean variables; nvr =", (double)nvr);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return nvr == 0 ? fmi2OK : fail((Model *)c, "fmi2GetString", "%s %g", "VendorCart has no String variables; nvr =", (double)nvr);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr; (void)value;
    return nvr == 0 ? fmi2OK : fail((Model *)c, "fmi2SetInteger", "%s %g", "VendorCart has no Integer variables; nvr =", (double)nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr == 0 ? fmi2OK : fail((Model *)c, "fmi2SetBoolean", "%s %g", "VendorCart has no Boolean variables; nvr =", (double)nvr);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return nvr == 0 ? fmi2OK : fail((Model *)c, "fmi2SetString", "%s %g", "VendorCart has no String variables; nvr =", (double)nvr);
}

/* FMU state and directional derivatives are not provided (declared false in the XML). */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return fail((Model *)c, "fmi2GetFMUstate", "%s%g", "not supported", 0.0); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; return fail((Model *)c, "fmi2SetFMUstate", "%s%g", "not supported", 0.0); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return fail((Model *)c, "fmi2FreeFMUstate", "%s%g", "not supported", 0.0); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)s; (void)n; return fail((Model *)c, "fmi2SerializedFMUstateSize", "%s%g", "not supported", 0.0); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)s; (void)b; (void)n; return fail((Model *)c, "fmi2SerializeFMUstate", "%s%g", "not supported", 0.0); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)b; (void)n; (void)s; return fail((Model *)c, "fmi2DeSerializeFMUstate", "%s%g", "not supported", 0.0); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vu[], size_t nu, const fmi2ValueReference vk[], size_t nk, const fmi2Real dvk[], fmi2Real dvu[]) {
    (void)vu; (void)nu; (void)vk; (void)nk; (void)dvk; (void)dvu;
    return fail((Model *)c, "fmi2GetDirectionalDerivative", "%s%g", "not supported", 0.0);
}

/* ---------------------------------------------------------- Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    if (m->phase != ST_CONTINUOUS && m->phase != ST_EVENT) return fail(m, "fmi2EnterEventMode", "%s (time %g)", "called in the wrong state", m->time);
    m->phase = ST_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Model *m = (Model *)c;
    if (m == NULL || info == NULL) return fmi2Error;
    if (m->phase != ST_EVENT) return fail(m, "fmi2NewDiscreteStates", "%s (time %g)", "called outside event mode", m->time);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    if (m->phase != ST_EVENT) return fail(m, "fmi2EnterContinuousTimeMode", "%s (time %g)", "called outside event mode", m->time);
    m->phase = ST_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    Model *m = (Model *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (m == NULL || enterEventMode == NULL || terminateSimulation == NULL) return fmi2Error;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    Model *m = (Model *)c;
    if (m == NULL) return fmi2Error;
    if (!isfinite(time)) return fail(m, "fmi2SetTime", "%s %g", "non-finite time", time);
    m->time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Model *m = (Model *)c;
    size_t i;
    if (m == NULL || x == NULL) return fmi2Error;
    if (nx != N_STATES) return fail(m, "fmi2SetContinuousStates", "%s %g, expected 4", "nx =", (double)nx);
    if (m->phase != ST_CONTINUOUS) return fail(m, "fmi2SetContinuousStates", "%s (time %g)", "called outside continuous-time mode", m->time);
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(x[i])) return fail(m, "fmi2SetContinuousStates", "%s = %g is not finite", "a state", x[i]);
        m->values[VR_X_MM + i] = x[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Model *m = (Model *)c;
    size_t i;
    if (m == NULL || dx == NULL) return fmi2Error;
    if (nx != N_STATES) return fail(m, "fmi2GetDerivatives", "%s %g, expected 4", "nx =", (double)nx);
    if (compute_derivatives(m, "fmi2GetDerivatives") != fmi2OK) return fmi2Error;
    for (i = 0; i < N_STATES; i++) dx[i] = m->values[VR_DER_X_MM + i];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    (void)z;
    return nz == 0 ? fmi2OK : fail((Model *)c, "fmi2GetEventIndicators", "%s %g", "VendorCart has no event indicators; nz =", (double)nz);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Model *m = (Model *)c;
    size_t i;
    if (m == NULL || x == NULL) return fmi2Error;
    if (nx != N_STATES) return fail(m, "fmi2GetContinuousStates", "%s %g, expected 4", "nx =", (double)nx);
    for (i = 0; i < N_STATES; i++) x[i] = m->values[VR_X_MM + i];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    size_t i;
    if (c == NULL || x_nominal == NULL) return fmi2Error;
    if (nx != N_STATES) return fmi2Error;
    for (i = 0; i < N_STATES; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}
