/*
 * Dormand-Prince 5(4); see dopri5.h. Coefficients from Dormand & Prince (1980),
 * J. Comp. Appl. Math. 6, 19-26, the fifth-order solution propagated (local
 * extrapolation) and the first-same-as-last stage reused.
 */
#include "dopri5.h"

#include <float.h>
#include <math.h>

/* The nodes c_i are not needed: the right-hand side is autonomous (inputs held). */
static const double A21 = 1.0 / 5.0;
static const double A31 = 3.0 / 40.0, A32 = 9.0 / 40.0;
static const double A41 = 44.0 / 45.0, A42 = -56.0 / 15.0, A43 = 32.0 / 9.0;
static const double A51 = 19372.0 / 6561.0, A52 = -25360.0 / 2187.0, A53 = 64448.0 / 6561.0,
                    A54 = -212.0 / 729.0;
static const double A61 = 9017.0 / 3168.0, A62 = -355.0 / 33.0, A63 = 46732.0 / 5247.0,
                    A64 = 49.0 / 176.0, A65 = -5103.0 / 18656.0;
static const double B1 = 35.0 / 384.0, B3 = 500.0 / 1113.0, B4 = 125.0 / 192.0,
                    B5 = -2187.0 / 6784.0, B6 = 11.0 / 84.0;
/* fifth-order weights minus the embedded fourth-order weights */
static const double E1 = 71.0 / 57600.0, E3 = -71.0 / 16695.0, E4 = 71.0 / 1920.0,
                    E5 = -17253.0 / 339200.0, E6 = 22.0 / 525.0, E7 = -1.0 / 40.0;

static const double SAFETY = 0.9, MIN_FACTOR = 0.2, MAX_FACTOR = 10.0;

static int first_nonfinite(const double *v, int n) {
    for (int i = 0; i < n; i++) {
        if (!isfinite(v[i])) {
            return i;
        }
    }
    return -1;
}

/*
 * Root-mean-square norm of v / (tolerance * (1 + |w|)), scaled by the largest entry
 * first so that squaring cannot overflow for states near the limits of double.
 */
static double weighted_rms(const double *v, const double *w, int n, double tolerance) {
    double scaled[DOPRI5_MAX_DIM];
    double largest = 0.0;
    for (int i = 0; i < n; i++) {
        scaled[i] = fabs(v[i]) / (tolerance * (1.0 + fabs(w[i])));
        if (!(scaled[i] <= largest)) largest = scaled[i];  /* also propagates NaN */
    }
    if (largest == 0.0 || !isfinite(largest)) {
        return largest;
    }
    double sum = 0.0;
    for (int i = 0; i < n; i++) {
        const double ratio = scaled[i] / largest;
        sum += ratio * ratio;
    }
    return largest * sqrt(sum / n);
}

/* Initial step from Hairer et al., Sec. II.4, "Starting step size", simplified. */
static double initial_step(const double *x, const double *f0, int n, double tolerance, double span) {
    const double d0 = weighted_rms(x, x, n, tolerance);
    const double d1 = weighted_rms(f0, x, n, tolerance);
    double h = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    return fmin(h, span);
}

Dopri5Status dopri5_integrate(Dopri5Rhs rhs, void *context, int n, double *x,
                              double t_start, double t_end, double tolerance, long max_steps,
                              double *step_size, Dopri5Report *report) {
    double k1[DOPRI5_MAX_DIM], k2[DOPRI5_MAX_DIM], k3[DOPRI5_MAX_DIM], k4[DOPRI5_MAX_DIM];
    double k5[DOPRI5_MAX_DIM], k6[DOPRI5_MAX_DIM], k7[DOPRI5_MAX_DIM];
    double stage[DOPRI5_MAX_DIM], x_new[DOPRI5_MAX_DIM], err[DOPRI5_MAX_DIM], scale[DOPRI5_MAX_DIM];

    report->time = t_start;
    report->bad_index = -1;
    report->steps = 0;
    report->rejected = 0;
    for (int i = 0; i < DOPRI5_MAX_DIM; i++) report->trial_state[i] = 0.0;
    if (n < 1 || n > DOPRI5_MAX_DIM || !(t_end > t_start) || !(tolerance > 0.0) || max_steps < 1) {
        return DOPRI5_BAD_ARGUMENT;
    }

    double t = t_start;
    rhs(context, x, k1);
    report->bad_index = first_nonfinite(k1, n);
    if (report->bad_index >= 0) {
        return DOPRI5_NONFINITE_DERIVATIVE;
    }

    double h = *step_size;
    if (!(h > 0.0) || !isfinite(h)) {
        h = initial_step(x, k1, n, tolerance, t_end - t_start);
    }

    for (;;) {
        if (report->steps + report->rejected >= max_steps) {
            return DOPRI5_TOO_MANY_STEPS;
        }
        const double remaining = t_end - t;
        /* Stretch a step that would leave a sliver shorter than 1e-10 of itself. */
        const int last = h >= remaining * (1.0 - 1e-10);
        const double h_step = last ? remaining : h;
        if (h_step <= 16.0 * DBL_EPSILON * fmax(fabs(t), 1e-300) && !last) {
            return DOPRI5_STEP_SIZE_UNDERFLOW;
        }

        /* Each coefficient is scaled by h before it meets a slope, so that slopes near the
           limit of double do not overflow in the sums for short steps. */
        for (int i = 0; i < n; i++) stage[i] = x[i] + (h_step * A21) * k1[i];
        rhs(context, stage, k2);
        for (int i = 0; i < n; i++) stage[i] = x[i] + (h_step * A31) * k1[i] + (h_step * A32) * k2[i];
        rhs(context, stage, k3);
        for (int i = 0; i < n; i++)
            stage[i] = x[i] + (h_step * A41) * k1[i] + (h_step * A42) * k2[i] + (h_step * A43) * k3[i];
        rhs(context, stage, k4);
        for (int i = 0; i < n; i++)
            stage[i] = x[i] + (h_step * A51) * k1[i] + (h_step * A52) * k2[i] + (h_step * A53) * k3[i] + (h_step * A54) * k4[i];
        rhs(context, stage, k5);
        for (int i = 0; i < n; i++)
            stage[i] = x[i] + (h_step * A61) * k1[i] + (h_step * A62) * k2[i] + (h_step * A63) * k3[i] + (h_step * A64) * k4[i] +
                       (h_step * A65) * k5[i];
        rhs(context, stage, k6);
        for (int i = 0; i < n; i++)
            x_new[i] = x[i] + (h_step * B1) * k1[i] + (h_step * B3) * k3[i] + (h_step * B4) * k4[i] + (h_step * B5) * k5[i] +
                       (h_step * B6) * k6[i];
        rhs(context, x_new, k7);
        for (int i = 0; i < n; i++) {
            err[i] = (h_step * E1) * k1[i] + (h_step * E3) * k3[i] + (h_step * E4) * k4[i] + (h_step * E5) * k5[i] +
                     (h_step * E6) * k6[i] + (h_step * E7) * k7[i];
            scale[i] = fmax(fabs(x[i]), fabs(x_new[i]));
        }
        const double error_norm = weighted_rms(err, scale, n, tolerance);

        if (!isfinite(error_norm) || first_nonfinite(x_new, n) >= 0) {
            /* A trial stage left the finite numbers: retry much shorter. */
            report->rejected++;
            if (h_step <= 16.0 * DBL_EPSILON * fmax(fabs(t), 1e-300) || h_step < 1e-300) {
                report->bad_index = first_nonfinite(x_new, n);
                for (int i = 0; i < n; i++) report->trial_state[i] = x_new[i];
                return DOPRI5_STEP_SIZE_UNDERFLOW;
            }
            report->bad_index = first_nonfinite(x_new, n);
            for (int i = 0; i < n; i++) report->trial_state[i] = x_new[i];
            h = MIN_FACTOR * h_step;
            continue;
        }

        const double factor = error_norm == 0.0
            ? MAX_FACTOR
            : fmin(MAX_FACTOR, fmax(MIN_FACTOR, SAFETY * pow(error_norm, -0.2)));
        report->bad_index = -1;  /* a finite trial: any earlier non-finite one is no longer the cause */
        if (error_norm <= 1.0) {
            for (int i = 0; i < n; i++) {
                x[i] = x_new[i];
                k1[i] = k7[i];
            }
            report->steps++;
            if (last) {
                t = t_end;
                report->time = t;
                /* A shortened last step says little about the next; keep the larger proposal. */
                *step_size = fmax(h, h_step * factor);
                /* The state is finite at t_end; a non-finite slope there is reported by the next call. */
                return DOPRI5_OK;
            }
            t += h_step;
            report->time = t;
            report->bad_index = first_nonfinite(k1, n);
            if (report->bad_index >= 0) {
                return DOPRI5_NONFINITE_DERIVATIVE;
            }
            h = h_step * factor;
        } else {
            report->rejected++;
            h = h_step * fmin(1.0, factor);
        }
    }
}
