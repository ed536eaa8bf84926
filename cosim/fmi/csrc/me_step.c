/* The compiled Model Exchange step: see me_step.h. */
#include "me_step.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "dopri5.h"

/* Derivatives at (t, xs) into K[stage]; 0 when the step must stop (handed back, raised). */
static int rhs(const cosim_me_step *me, int64_t stage, double t)
{
    size_t n = (size_t)me->n_states;
    int status = ((cosim_fmi_set_time)me->set_time)(me->instance, t);
    if (status != COSIM_FMI_OK && me->hand_back(COSIM_HAND_BACK_DERIVATIVES_STATUS, status, t, 0.0) != 0) {
        return 0;
    }
    status = ((cosim_fmi_states)me->set_states)(me->instance, me->xs, n);
    if (status != COSIM_FMI_OK && me->hand_back(COSIM_HAND_BACK_DERIVATIVES_STATUS, status, t, 0.0) != 0) {
        return 0;
    }
    status = ((cosim_fmi_states)me->get_derivatives)(me->instance, me->K + (size_t)stage * n, n);
    if (status != COSIM_FMI_OK && me->hand_back(COSIM_HAND_BACK_DERIVATIVES_STATUS, status, t, 0.0) != 0) {
        return 0;
    }
    return 1;
}

/* completedIntegratorStep after an accepted step at t: 0 when the step must stop. */
static int completed_step(const cosim_me_step *me, double t, int *entered_event)
{
    int status;
    int enter_event;
    int terminate;
    if (me->fmi_version == 2) {
        status = ((cosim_fmi2_completed_step)me->completed_step)(me->instance, 1, (int *)me->enter_event,
                                                                  (int *)me->terminate);
        enter_event = *(int *)me->enter_event != 0;
        terminate = *(int *)me->terminate != 0;
    } else {
        status = ((cosim_fmi3_completed_step)me->completed_step)(me->instance, true, (bool *)me->enter_event,
                                                                  (bool *)me->terminate);
        enter_event = *(bool *)me->enter_event;
        terminate = *(bool *)me->terminate;
    }
    *entered_event = enter_event;
    if (status != COSIM_FMI_OK || enter_event || terminate) {
        int64_t flags = status + (enter_event ? 8 : 0) + (terminate ? 16 : 0);
        if (me->hand_back(COSIM_HAND_BACK_COMPLETED_STEP, flags, t, 0.0) != 0) {
            return 0;
        }
    }
    return 1;
}

int64_t cosim_me_advance(const cosim_me_step *me, double t, double h)
{
    double *cells = me->cells;
    double scale = fabs(t) > 1.0 ? fabs(t) : 1.0;
    if (fabs(t - cells[COSIM_CELL_TIME]) > 1e-9 * scale) {
        me->hand_back(COSIM_HAND_BACK_NOT_CONTIGUOUS, 0, t, 0.0);
        return 1;
    }
    double t_end = t + h;
    int64_t n = me->n_states;
    if (n == 0) {
        ((cosim_fmi_set_time)me->set_time)(me->instance, t_end);
        cells[COSIM_CELL_TIME] = t_end;
        return 0;
    }
    size_t bytes = (size_t)n * sizeof(double);
    double rtol = cells[COSIM_CELL_RTOL];
    double step = isnan(cells[COSIM_CELL_STEP]) ? h : cells[COSIM_CELL_STEP];
    double *x = me->x;
    double *xs = me->xs;
    double *K = me->K;
    memcpy(xs, x, bytes);
    if (!rhs(me, 0, t)) {
        return 1;
    }
    for (;;) {
        double stop = t_end;
        double next_event = cells[COSIM_CELL_NEXT_EVENT];
        if (!isnan(next_event) && t < next_event && next_event < t_end) {
            stop = next_event;
        }
        double hs;
        int64_t last = cosim_dp_trial_step(t, stop, step, &hs);
        for (int64_t i = 1; i < 7; i++) {
            cosim_dp_stage_state(i, K, n, hs, x, xs);
            if (!rhs(me, i, (last && i >= 5) ? stop : t + cosim_dp_c[i] * hs)) {
                return 1;
            }
        }
        double norm = cosim_dp_error_norm(K, n, hs, x, xs, me->atol, rtol);
        if (!isfinite(norm)) {
            me->hand_back(COSIM_HAND_BACK_NON_FINITE, 0, t, hs);
            return 1;
        }
        double factor = cosim_dp_step_factor(norm);
        if (norm <= 1.0) {
            t = last ? stop : t + hs;
            memcpy(x, xs, bytes);
            memcpy(K, K + 6 * n, bytes);
            step = cosim_dp_next_step(step, hs, last, factor, 1);
            if (me->completed_step != NULL) {
                int entered_event = 0;
                if (!completed_step(me, t, &entered_event)) {
                    return 1;
                }
                if (entered_event) {
                    memcpy(xs, x, bytes); /* the event iteration read the new states into x */
                    if (!rhs(me, 0, t)) {
                        return 1;
                    }
                }
            }
            next_event = cells[COSIM_CELL_NEXT_EVENT]; /* an event just handled may have moved it */
            if (last && !isnan(next_event) && stop == next_event) {
                if (me->hand_back(COSIM_HAND_BACK_TIME_EVENT, 0, t, 0.0) != 0) {
                    return 1;
                }
                memcpy(xs, x, bytes);
                if (!rhs(me, 0, t)) {
                    return 1;
                }
            }
            if (last && stop == t_end) {
                break;
            }
        } else {
            step = cosim_dp_next_step(step, hs, last, factor, 0);
            if (cosim_dp_step_collapsed(step, t)) {
                me->hand_back(COSIM_HAND_BACK_STEP_COLLAPSE, 0, t, step);
                return 1;
            }
        }
    }
    cells[COSIM_CELL_STEP] = step;
    cells[COSIM_CELL_TIME] = t_end;
    return 0;
}

int64_t cosim_me_step_layout(int64_t i)
{
    static const size_t offsets[] = {
        offsetof(cosim_me_step, fmi_version),     offsetof(cosim_me_step, n_states),
        offsetof(cosim_me_step, instance),        offsetof(cosim_me_step, set_time),
        offsetof(cosim_me_step, set_states),      offsetof(cosim_me_step, get_derivatives),
        offsetof(cosim_me_step, completed_step),  offsetof(cosim_me_step, enter_event),
        offsetof(cosim_me_step, terminate),       offsetof(cosim_me_step, hand_back),
        offsetof(cosim_me_step, x),               offsetof(cosim_me_step, xs),
        offsetof(cosim_me_step, K),               offsetof(cosim_me_step, atol),
        offsetof(cosim_me_step, cells),
    };
    int64_t count = (int64_t)(sizeof offsets / sizeof offsets[0]);
    if (i < 0) {
        return (int64_t)sizeof(cosim_me_step);
    }
    return i < count ? (int64_t)offsets[i] : -1;
}
