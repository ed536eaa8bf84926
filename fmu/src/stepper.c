/* See stepper.h. */
#include "stepper.h"

#include <math.h>
#include <stdio.h>

#include "dopri5.h"

/* Bound on integrator steps in one doStep: ordinary use needs a few per millisecond of
   model time; this bound (about a second of CPU) catches pathological inputs. */
#define MAX_STEPS_PER_CALL 1000000L

static void rhs(void *context, const double *x, double *dx) {
    model_derivatives((const ModelData *)context, x, dx);
}

static void describe_state(const double *x, char *buffer, size_t size) {
    snprintf(buffer, size, "d = %g, theta = %g, d_dot = %g, theta_dot = %g",
             x[STATE_D], x[STATE_THETA], x[STATE_D_DOT], x[STATE_THETA_DOT]);
}

bool stepper_check_state(const ModelData *model, double t, char *message, size_t message_size) {
    char state[200];
    const int bad_state = model_first_nonfinite(model->x, N_STATES);
    if (bad_state >= 0) {
        snprintf(message, message_size, "state %s = %g is not finite at t = %.17g",
                 model_state_name(bad_state), model->x[bad_state], t);
        return false;
    }
    double dx[N_STATES];
    model_derivatives(model, model->x, dx);
    const int bad = model_first_nonfinite(dx, N_STATES);
    if (bad >= 0) {
        describe_state(model->x, state, sizeof state);
        snprintf(message, message_size,
                 "%s = %g is not finite at t = %.17g (%s): the state %s becomes non-finite",
                 model_derivative_name(bad), dx[bad], t, state, model_state_name(bad));
        return false;
    }
    return true;
}

bool stepper_advance(ModelData *model, double t, double h, double *step_size,
                     char *message, size_t message_size) {
    Dopri5Report report;
    char state[200];
    const Dopri5Status status = dopri5_integrate(rhs, model, N_STATES, model->x, t, t + h,
                                                 model->rk_tolerance, MAX_STEPS_PER_CALL, step_size,
                                                 &report);
    switch (status) {
    case DOPRI5_OK:
        return true;
    case DOPRI5_NONFINITE_DERIVATIVE: {
        double dx[N_STATES];
        model_derivatives(model, model->x, dx);
        describe_state(model->x, state, sizeof state);
        snprintf(message, message_size,
                 "%s = %g is not finite at t = %.17g (%s): the state %s becomes non-finite",
                 model_derivative_name(report.bad_index), dx[report.bad_index], report.time, state,
                 model_state_name(report.bad_index));
        return false;
    }
    case DOPRI5_STEP_SIZE_UNDERFLOW:
        describe_state(model->x, state, sizeof state);
        if (report.bad_index >= 0) {
            char names[120] = "";
            size_t used = 0;
            for (int i = 0; i < N_STATES; i++) {
                if (!isfinite(report.trial_state[i]) && used < sizeof names) {
                    used += (size_t)snprintf(names + used, sizeof names - used, "%s%s = %g",
                                             used ? ", " : "", model_state_name(i), report.trial_state[i]);
                }
            }
            snprintf(message, message_size,
                     "the state becomes non-finite after t = %.17g (%s), even with the shortest "
                     "step: %s (inputs u = %g, F_dist = %g, tau_dist = %g)",
                     report.time, state, names, model->u, model->F_dist, model->tau_dist);
        } else {
            snprintf(message, message_size,
                     "integrator step size underflow at t = %.17g (%s, rk_tolerance = %g)",
                     report.time, state, model->rk_tolerance);
        }
        return false;
    case DOPRI5_TOO_MANY_STEPS:
        describe_state(model->x, state, sizeof state);
        snprintf(message, message_size,
                 "the integrator took %ld steps without reaching t = %.17g; stopped at t = %.17g "
                 "(%s, inputs u = %g, F_dist = %g, tau_dist = %g): the dynamics are too fast "
                 "for rk_tolerance = %g; shorten the communication step or check the inputs",
                 MAX_STEPS_PER_CALL, t + h, report.time, state, model->u, model->F_dist,
                 model->tau_dist, model->rk_tolerance);
        return false;
    case DOPRI5_BAD_ARGUMENT:
    default:
        snprintf(message, message_size,
                 "integrator called with invalid arguments (t = %.17g, h = %g, rk_tolerance = %g)",
                 t, h, model->rk_tolerance);
        return false;
    }
}
