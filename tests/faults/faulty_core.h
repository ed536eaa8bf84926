/*
 * FaultyPlant: the plant and the faults shared by the FMI 2.0 and FMI 3.0 Co-Simulation
 * front ends (faulty_fmi2.c, faulty_fmi3.c). Included once by each; everything here is
 * static, so the only exported symbols are the fmi2* / fmi3* API functions.
 *
 * The plant (SI units, inputs held constant over each communication step):
 *
 *     d_ddot     = u + F_dist
 *     theta_ddot = -theta - u + tau_dist
 *
 * a double integrator for the cart and a unit-frequency oscillator for the angle, driven
 * by -u (like a load swinging back when its trolley accelerates). Linear and
 * controllable, so a state-feedback or LQR design on A = [[0,0,1,0],[0,0,0,1],
 * [0,0,0,0],[0,-1,0,0]], B = [0,0,1,-1] stabilises it. Over a step of length tau from
 * (d, theta, d_dot, theta_dot) with a = u + F_dist and b = tau_dist - u, each doStep
 * applies the exact solution
 *
 *     d(tau)         = d + d_dot tau + a tau^2 / 2
 *     d_dot(tau)     = d_dot + a tau
 *     theta(tau)     = b + (theta - b) cos(tau) + theta_dot sin(tau)
 *     theta_dot(tau) = -(theta - b) sin(tau) + theta_dot cos(tau)
 *
 * so a healthy run equals the analytic solution to rounding.
 *
 * Faults: the mode and fault_time are read at instantiation from resources/fault.txt
 * (lines "key = value": mode, fault_time, slow_ms; '#' starts a comment); the
 * parameters fault_mode (Integer), fault_time and slow_ms (Real) override the file
 * when set to a value >= 0 before initialisation ends. A doStep "reaches" fault_time
 * when currentCommunicationPoint + communicationStepSize >= fault_time (within 1e-9
 * relative), so every output at t < fault_time is healthy.
 */

#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

enum {
    MODE_NONE = 0, MODE_CRASH = 1, MODE_ABORT = 2, MODE_HANG = 3, MODE_NAN = 4,
    MODE_WARNING = 5, MODE_DISCARD = 6, MODE_ERROR = 7, MODE_FATAL = 8,
    MODE_CRASH_IN_FREE = 9, MODE_HANG_IN_INSTANTIATE = 10, MODE_SLOW = 11,
    N_MODES = 12
};

static const char *const MODE_NAMES[N_MODES] = {
    "none", "crash", "abort", "hang", "nan", "warning", "discard", "error", "fatal",
    "crash_in_free", "hang_in_instantiate", "slow",
};

/* value references; must match the modelDescription.xml files */
enum {
    VR_D = 0, VR_THETA = 1, VR_D_DOT = 2, VR_THETA_DOT = 3,
    VR_U = 4, VR_F_DIST = 5, VR_TAU_DIST = 6,
    VR_FAULT_TIME = 20, VR_SLOW_MS = 21, VR_FAULT_MODE = 22,
    N_VR = 23
};

typedef enum { PH_INSTANTIATED, PH_INIT, PH_STEP, PH_TERMINATED, PH_ERROR, PH_FATAL } Phase;

/* How a front end passes a formatted message to its logger (status in its own codes). */
typedef void (*LogSink)(void *front, int status, const char *category, const char *text);

typedef struct {
    double values[N_VR];
    int mode;               /* effective mode (resource file, then the parameter) */
    int mode_parameter;     /* < 0: not set */
    double fault_time;
    double slow_ms;
    double time;
    double last_successful_time;
    int terminated;         /* discard mode: the FMU asked to end the simulation */
    int warned;             /* warning mode: the single warning has been given */
    int faulted;            /* nan mode: the state has been poisoned */
    Phase phase;
    LogSink sink;
    void *front;
} Plant;

/* Kept behind a volatile pointer so the compiler cannot see the NULL and turn the
 * dereference into a trap instruction (SIGILL): the crash must be a real SIGSEGV. */
static int *volatile faulty_null_pointer = NULL;
static volatile unsigned long faulty_spin_counter = 0;

static void plant_log(Plant *p, int status, const char *category, const char *fmt, ...) {
    char buffer[512];
    int n;
    va_list args;
    if (p == NULL || p->sink == NULL) return;
    n = snprintf(buffer, sizeof buffer, "faulty FMU: ");
    va_start(args, fmt);
    vsnprintf(buffer + n, sizeof buffer - (size_t)n, fmt, args);
    va_end(args);
    p->sink(p->front, status, category, buffer);
}

static void crash_now(void) { *faulty_null_pointer = 42; }

static void spin_forever(void) {
    /* a busy loop: no syscall that a signal could interrupt */
    for (;;) faulty_spin_counter++;
}

static void sleep_ms(double ms) {
    struct timespec request;
    if (!(ms > 0.0)) return;
    request.tv_sec = (time_t)(ms / 1000.0);
    request.tv_nsec = (long)((ms - 1000.0 * (double)request.tv_sec) * 1.0e6);
    nanosleep(&request, NULL);
}

static int mode_from_name(const char *name) {
    int i;
    for (i = 0; i < N_MODES; i++)
        if (strcmp(name, MODE_NAMES[i]) == 0) return i;
    return -1;
}

static const char *mode_name(int mode) {
    return mode >= 0 && mode < N_MODES ? MODE_NAMES[mode] : "invalid";
}

static char *trim(char *s) {
    char *end;
    while (*s == ' ' || *s == '\t' || *s == '"') s++;
    end = s + strlen(s);
    while (end > s && (end[-1] == ' ' || end[-1] == '\t' || end[-1] == '\r' || end[-1] == '\n' || end[-1] == '"')) end--;
    *end = '\0';
    return s;
}

/* A file:// URI (FMI 2) or a plain path (FMI 3) of the resources folder -> a path. */
static void resource_path(const char *location, const char *file, char *out, size_t size) {
    char decoded[1024];
    size_t j = 0;
    const char *s = location;
    if (strncmp(s, "file://", 7) == 0) {
        s += 7;
        if (strncmp(s, "localhost/", 10) == 0) s += 9;
    } else if (strncmp(s, "file:", 5) == 0) {
        s += 5;
    }
    for (; *s != '\0' && j + 1 < sizeof decoded; s++) {
        if (s[0] == '%' && s[1] != '\0' && s[2] != '\0') {
            char hex[3] = {s[1], s[2], '\0'};
            decoded[j++] = (char)strtol(hex, NULL, 16);
            s += 2;
        } else {
            decoded[j++] = *s;
        }
    }
    decoded[j] = '\0';
    if (j > 0 && decoded[j - 1] == '/')
        snprintf(out, size, "%s%s", decoded, file);
    else
        snprintf(out, size, "%s/%s", decoded, file);
}

/* Read resources/fault.txt; return 0, or -1 with the reason logged. */
static int read_fault_file(Plant *p, const char *location, int error_status) {
    char path[1200], line[256];
    FILE *f;
    int line_number = 0;
    if (location == NULL) {
        plant_log(p, error_status, "logStatusError", "no resource location given: cannot read fault.txt");
        return -1;
    }
    resource_path(location, "fault.txt", path, sizeof path);
    f = fopen(path, "r");
    if (f == NULL) {
        plant_log(p, error_status, "logStatusError", "cannot open %s", path);
        return -1;
    }
    while (fgets(line, sizeof line, f) != NULL) {
        char *hash = strchr(line, '#'), *eq, *key, *value;
        line_number++;
        if (hash) *hash = '\0';
        eq = strchr(line, '=');
        if (eq == NULL) {
            if (trim(line)[0] != '\0') {
                plant_log(p, error_status, "logStatusError", "%s:%d: expected key = value", path, line_number);
                fclose(f);
                return -1;
            }
            continue;
        }
        *eq = '\0';
        key = trim(line);
        value = trim(eq + 1);
        if (strcmp(key, "mode") == 0) {
            p->mode = mode_from_name(value);
            if (p->mode < 0) {
                plant_log(p, error_status, "logStatusError", "%s:%d: unknown mode '%s'", path, line_number, value);
                fclose(f);
                return -1;
            }
        } else if (strcmp(key, "fault_time") == 0) {
            p->fault_time = strtod(value, NULL);
        } else if (strcmp(key, "slow_ms") == 0) {
            p->slow_ms = strtod(value, NULL);
        } else {
            plant_log(p, error_status, "logStatusError", "%s:%d: unknown key '%s'", path, line_number, key);
            fclose(f);
            return -1;
        }
    }
    fclose(f);
    return 0;
}

/* Set up a plant; returns -1 when the resource file is bad (instantiation fails). */
static int plant_init(Plant *p, const char *resource_location, LogSink sink, void *front, int error_status) {
    int i;
    memset(p, 0, sizeof *p);
    p->sink = sink;
    p->front = front;
    p->mode = MODE_NONE;
    p->mode_parameter = -1;
    p->fault_time = 1.0;
    p->slow_ms = 0.0;
    for (i = 0; i < N_VR; i++) p->values[i] = 0.0;
    p->values[VR_FAULT_TIME] = -1.0;
    p->values[VR_SLOW_MS] = -1.0;
    p->values[VR_FAULT_MODE] = -1.0;
    p->phase = PH_INSTANTIATED;
    return read_fault_file(p, resource_location, error_status);
}

static int is_input(unsigned vr) { return vr >= VR_U && vr <= VR_TAU_DIST; }
static int is_real_parameter(unsigned vr) {
    return vr == VR_FAULT_TIME || vr == VR_SLOW_MS;
}
static int is_output(unsigned vr) { return vr <= VR_THETA_DOT; }
/* The outputs are the states, with initial="exact": their start values, settable like the
 * fixed parameters before initialisation ends, are the initial state. */
static int is_settable_before_start(unsigned vr) { return is_real_parameter(vr) || is_output(vr); }

/* At the end of initialisation: apply the parameter overrides (the states hold their start values). */
static void plant_start(Plant *p) {
    if (p->mode_parameter >= 0) p->mode = p->mode_parameter;
    if (p->values[VR_FAULT_TIME] >= 0.0) p->fault_time = p->values[VR_FAULT_TIME];
    if (p->values[VR_SLOW_MS] >= 0.0) p->slow_ms = p->values[VR_SLOW_MS];
    p->last_successful_time = p->time;
    p->phase = PH_STEP;
}

/* The effective value of a Real variable (the fault parameters as in effect). */
static double plant_get_real(const Plant *p, unsigned vr) {
    if (vr == VR_FAULT_TIME) return p->values[vr] >= 0.0 ? p->values[vr] : p->fault_time;
    if (vr == VR_SLOW_MS) return p->values[vr] >= 0.0 ? p->values[vr] : p->slow_ms;
    return p->values[vr];
}

static int plant_get_mode(const Plant *p) {
    return p->mode_parameter >= 0 ? p->mode_parameter : p->mode;
}

/* After a Fatal status the importer must make no further call: log any that comes. */
static int plant_after_fatal(Plant *p, const char *function, int st_fatal) {
    if (p == NULL || p->phase != PH_FATAL) return 0;
    plant_log(p, st_fatal, "logStatusFatal", "%s called after a Fatal status", function);
    return 1;
}

/* The exact solution over one step with the inputs held. */
static void plant_advance(Plant *p, double tau) {
    double *v = p->values;
    double a = v[VR_U] + v[VR_F_DIST];
    double b = v[VR_TAU_DIST] - v[VR_U];
    double c = cos(tau), s = sin(tau);
    double dev = v[VR_THETA] - b;
    v[VR_D] = v[VR_D] + v[VR_D_DOT] * tau + 0.5 * a * tau * tau;
    v[VR_D_DOT] = v[VR_D_DOT] + a * tau;
    v[VR_THETA] = b + dev * c + v[VR_THETA_DOT] * s;
    v[VR_THETA_DOT] = -dev * s + v[VR_THETA_DOT] * c;
}

typedef enum { STEP_OK, STEP_WARNING, STEP_DISCARD, STEP_ERROR, STEP_FATAL } StepResult;

/* One communication step; the front end maps the result onto its status codes and
 * passes its own OK/warning/error/fatal codes for the log messages. */
static StepResult plant_do_step(Plant *p, double t, double h, const char *function,
                                int st_ok, int st_warning, int st_discard, int st_error, int st_fatal) {
    double end = t + h;
    int reached = end >= p->fault_time - 1.0e-9 * fmax(1.0, fabs(p->fault_time));
    (void)st_ok;
    if (plant_after_fatal(p, function, st_fatal)) return STEP_FATAL;
    if (p->phase == PH_ERROR) {
        plant_log(p, st_error, "logStatusError", "%s called after an Error status", function);
        return STEP_ERROR;
    }
    if (p->phase != PH_STEP || p->terminated) {
        plant_log(p, st_error, "logStatusError", "%s called in the wrong state (t = %.17g)", function, t);
        return STEP_ERROR;
    }
    if (!isfinite(t) || !(h > 0.0)) {
        plant_log(p, st_error, "logStatusError", "%s: bad step t = %g, h = %g", function, t, h);
        return STEP_ERROR;
    }
    if (reached) {
        switch (p->mode) {
        case MODE_CRASH:
            plant_log(p, st_error, "logStatusError", "SIGSEGV in %s at t = %.17g (mode crash, fault_time %g)", function, t, p->fault_time);
            crash_now();
            break;
        case MODE_ABORT:
            plant_log(p, st_error, "logStatusError", "abort() in %s at t = %.17g (mode abort, fault_time %g)", function, t, p->fault_time);
            abort();
        case MODE_HANG:
            plant_log(p, st_error, "logStatusError", "hanging in %s at t = %.17g, busy loop (mode hang, fault_time %g)", function, t, p->fault_time);
            spin_forever();
            break;
        case MODE_NAN:
            if (!p->faulted)
                plant_log(p, st_warning, "logStatusWarning", "outputs become NaN from t = %.17g (mode nan, fault_time %g)", end, p->fault_time);
            p->faulted = 1;
            break;
        case MODE_WARNING:
            if (!p->warned) {
                p->warned = 1;
                plant_advance(p, h);
                p->time = end;
                p->last_successful_time = end;
                plant_log(p, st_warning, "logStatusWarning", "warning in %s at t = %.17g, values fine (mode warning, fault_time %g)", function, t, p->fault_time);
                return STEP_WARNING;
            }
            break;
        case MODE_DISCARD:
            p->terminated = 1;
            plant_log(p, st_discard, "logStatusDiscard", "%s discarded at t = %.17g, the simulation must terminate; last successful time %.17g (mode discard, fault_time %g)", function, t, p->last_successful_time, p->fault_time);
            return STEP_DISCARD;
        case MODE_ERROR:
            p->phase = PH_ERROR;
            plant_log(p, st_error, "logStatusError", "error in %s at t = %.17g (mode error, fault_time %g)", function, t, p->fault_time);
            return STEP_ERROR;
        case MODE_FATAL:
            p->phase = PH_FATAL;
            plant_log(p, st_fatal, "logStatusFatal", "fatal error in %s at t = %.17g (mode fatal, fault_time %g)", function, t, p->fault_time);
            return STEP_FATAL;
        case MODE_SLOW:
            sleep_ms(p->slow_ms);
            break;
        default:
            break;
        }
    }
    if (p->faulted) {
        p->values[VR_D] = p->values[VR_THETA] = p->values[VR_D_DOT] = p->values[VR_THETA_DOT] = NAN;
    } else {
        plant_advance(p, h);
    }
    p->time = end;
    p->last_successful_time = end;
    return STEP_OK;
}
