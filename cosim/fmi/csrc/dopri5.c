/* Dormand-Prince 5(4): see dopri5.h. Compiled with -ffp-contract=off: no fused
 * multiply-add, so a product and a sum round as they do in Python. */
#include "dopri5.h"

#include <math.h>

const double cosim_dp_c[7] = {0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0};

void cosim_dp_nodes(double *out)
{
    for (int i = 0; i < 7; i++) {
        out[i] = cosim_dp_c[i];
    }
}

/* a_ij (row i, j < i); row 6 is b, the 5th-order weights. */
static const double dp_a[7][6] = {
    {0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
    {1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0},
    {3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0},
    {44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0},
    {19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0},
    {9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0},
    {35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0},
};

/* b (5th order) minus b_hat (4th order embedded), per stage. */
static const double dp_e[7] = {71.0 / 57600.0,     0.0,          -71.0 / 16695.0, 71.0 / 1920.0,
                               -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0};

void cosim_dp_stage_state(int64_t i, const double *K, int64_t n, double hs, const double *x, double *xs)
{
    /* xs = x + hs * sum_{j<i} a_ij K_j: the sum over j in order, times hs, plus x */
    for (int64_t m = 0; m < n; m++) {
        double acc = dp_a[i][0] * K[m];
        for (int64_t j = 1; j < i; j++) {
            acc += dp_a[i][j] * K[j * n + m];
        }
        xs[m] = acc * hs + x[m];
    }
}

double cosim_dp_error_norm(const double *K, int64_t n, double hs, const double *x, const double *xs,
                           const double *atol, double rtol)
{
    /* RMS norm of the embedded error estimate, component m scaled by atol_m + rtol max(|x_m|, |xs_m|)
     * (Hairer, Norsett, Wanner I, (4.11)); NaN when xs is not finite */
    double total = 0.0;
    for (int64_t m = 0; m < n; m++) {
        double acc = dp_e[0] * K[m];
        for (int64_t j = 1; j < 7; j++) {
            acc += dp_e[j] * K[j * n + m];
        }
        double a = fabs(x[m]);
        double b = fabs(xs[m]);
        double bigger = a >= b ? a : b; /* NaN in xs stays NaN */
        double ratio = acc * hs / (atol[m] + rtol * bigger);
        total += ratio * ratio;
    }
    return sqrt(total / (double)n);
}

double cosim_dp_step_factor(double norm)
{
    /* 0.9 norm^(-1/5), in [0.2, 5] */
    if (norm == 0.0) {
        return 5.0;
    }
    double factor = 0.9 * pow(norm, -0.2);
    if (factor < 0.2) {
        factor = 0.2;
    }
    return factor > 5.0 ? 5.0 : factor;
}

int64_t cosim_dp_trial_step(double t, double stop, double step, double *hs)
{
    /* the step to try from t toward stop; the last one lands on stop exactly */
    double remaining = stop - t;
    int64_t last = step >= remaining * (1.0 - 1e-12);
    *hs = last ? remaining : step;
    return last;
}

double cosim_dp_next_step(double step, double hs, int64_t last, double factor, int64_t accepted)
{
    if (accepted && last && hs < step) {
        double grown = hs * factor; /* a clipped step says little about the size the dynamics allow */
        return step >= grown ? step : grown;
    }
    return hs * factor;
}

int64_t cosim_dp_step_collapsed(double step, double t)
{
    /* a rejected step's new size below rounding at t: the integrator cannot go on */
    double scale = fabs(t) > 1.0 ? fabs(t) : 1.0;
    return step < 1e-14 * scale;
}
