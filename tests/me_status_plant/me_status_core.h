/* MeStatusPlant: a Model Exchange FMU (FMI 2.0: me_status_fmi2.c, FMI 3.0:
 * me_status_fmi3.c, the behaviour here, shared) that returns chosen statuses and raises
 * events, for the compiled closed loop's hand-back to the ME integrator
 * (tests/test_compiled_loop_me.py).
 *
 * Dynamics: a 20 kg cart, d'' = u / 20 (theta = theta_dot = 0), states (d, d_dot).
 * Integer parameter `mode` (vr 10):
 *   0 normal;
 *   1 the derivative call logs a Warning and returns Warning for 0.02 <= t <= 0.03;
 *   2 CompletedIntegratorStep asks to terminate the simulation at t >= 0.035;
 *   3 the derivative call logs an error and returns Error at t >= 0.035;
 *   4 events: time events at t = 0.0255 and 0.0655 reverse d_dot; the first
 *     CompletedIntegratorStep at t >= 0.045 asks for event mode, whose event adds
 *     0.01 to d; after the second time event no next event time is defined;
 *   5 CompletedIntegratorStep logs a Warning and returns Warning for 0.02 <= t <= 0.03;
 *   6 the derivative call returns Fatal at t >= 0.035.
 * When the environment variable STATUS_PLANT_TRACE names a file, every call appends its
 * name (without the fmi2/fmi3 prefix), its time or state arguments (%.17g) and the
 * status it returns there, so a test can compare the exact call sequences of two runs.
 * Statuses: 0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal (FMI 2 and 3 alike).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define EPS 1e-12
#define INV_MASS 0.05

typedef void (*plant_logger)(void *plant, int status, const char *category, const char *message);

typedef struct {
    plant_logger log;
    void *env;          /* the glue's own pointer for log */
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
static void plant_log(Plant *p, int status, const char *category, const char *what, double t) {
    char message[128];
    snprintf(message, sizeof message, what, t);
    if (p->log) p->log(p, status, category, message);
}

static void plant_init(Plant *p, const char *name) {
    p->next_event = -1.0;
    strncpy(p->name, name ? name : "me_status", sizeof p->name - 1);
}
static void plant_exit_initialization(Plant *p) {
    if (p->mode == 4) p->next_event = 0.0255;
}

/* value references: 0 d, 1 theta, 2 d_dot, 3 theta_dot, 4 u, 5 F_dist, 6 tau_dist, 7 der(d), 8 der(d_dot) */
static int plant_get_real(Plant *p, unsigned vr, double *value) {
    switch (vr) {
    case 0: *value = p->x; return 0;
    case 2: *value = p->v; return 0;
    case 1: case 3: *value = 0.0; return 0;
    case 4: *value = p->u; return 0;
    case 5: *value = p->f; return 0;
    case 6: *value = p->tau; return 0;
    case 7: *value = p->v; return 0;
    case 8: *value = INV_MASS * p->u; return 0;
    default: return 3;
    }
}
static int plant_set_real(Plant *p, unsigned vr, double value) {
    if (vr == 4) p->u = value;
    else if (vr == 5) p->f = value;
    else if (vr == 6) p->tau = value;
    else return 3;
    return 0;
}

static int plant_set_time(Plant *p, double t) {
    p->t = t;
    trace_value("SetTime", t, 0);
    return 0;
}
static int plant_set_states(Plant *p, const double x[], size_t nx) {
    if (nx != 2) return 3;
    p->x = x[0];
    p->v = x[1];
    trace_pair("SetContinuousStates", x[0], x[1], 0);
    return 0;
}
static int plant_get_states(Plant *p, double x[], size_t nx) {
    if (nx != 2) return 3;
    x[0] = p->x;
    x[1] = p->v;
    trace_pair("GetContinuousStates", x[0], x[1], 0);
    return 0;
}
static int plant_derivatives(Plant *p, double dx[], size_t nx) {
    int status = 0;
    if (nx != 2) return 3;
    dx[0] = p->v;
    dx[1] = INV_MASS * p->u;
    if (p->mode == 1 && p->t >= 0.02 - EPS && p->t <= 0.03 + EPS) {
        plant_log(p, 1, "logStatusWarning", "derivatives at t = %g are inaccurate", p->t);
        status = 1;
    }
    if ((p->mode == 3 || p->mode == 6) && p->t >= 0.035 - EPS) {
        status = p->mode == 3 ? 3 : 4;
        plant_log(p, status, "logStatusError", "derivatives failed at t = %g", p->t);
    }
    trace_pair("GetDerivatives", dx[0], dx[1], status);
    return status;
}
static int plant_completed_step(Plant *p, int *enter_event, int *terminate) {
    int status = 0;
    *enter_event = 0;
    *terminate = 0;
    if (p->mode == 2 && p->t >= 0.035 - EPS) *terminate = 1;
    if (p->mode == 4 && !p->step_event_done && p->t >= 0.045 - EPS) {
        p->step_event_done = p->step_event_pending = 1;
        *enter_event = 1;
    }
    if (p->mode == 5 && p->t >= 0.02 - EPS && p->t <= 0.03 + EPS) {
        plant_log(p, 1, "logStatusWarning", "step to t = %g is inaccurate", p->t);
        status = 1;
    }
    trace_pair("CompletedIntegratorStep", p->t, (double)(*enter_event + 2 * *terminate), status);
    return status;
}
/* One event iteration: the discrete states converge at once. */
static void plant_update_discrete_states(Plant *p, int *next_defined, double *next_time) {
    if (p->next_event >= 0.0 && p->t >= p->next_event - EPS) {
        p->v = -p->v;
        p->next_event = p->next_event < 0.05 ? 0.0655 : -1.0;
    }
    if (p->step_event_pending) {
        p->x += 0.01;
        p->step_event_pending = 0;
    }
    *next_defined = p->next_event >= 0.0;
    *next_time = p->next_event >= 0.0 ? p->next_event : 0.0;
    trace_pair("UpdateDiscreteStates", p->t, p->next_event, 0);
}
