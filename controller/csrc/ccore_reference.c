/*
 * ccore_reference.c -- one step of the reference model z_r' = A z_r + B r(t) (eq. 12),
 * in the discretisation of cosim/loop/blocks.py's ReferenceModel, CC_REFERENCE_*.
 *
 * r(t) = offset + sum_i (a_i sin(w_i t) + b_i cos(w_i t)) is the output of the linear
 * exosystem w' = S w, w = [sin(w_1 t), cos(w_1 t), ..., sin(w_m t), cos(w_m t), 1], so
 * the augmented system [z_r; w] is linear and time-invariant and one matrix exponential
 * of it over h gives the exact step (the ODE driven by the continuous r, not a hold):
 *
 *   z_r(t_(k+1)) = Phi z_r(t_k) + Gamma w(t_k),   [Phi Gamma] = the first 4 rows of expm(M h)
 *
 * The caller packs Phi and Gamma (their columns in the order of w) and the w_i; w(t_k)
 * is evaluated afresh from t_k = t0 + k h at each step (no phase error builds up).
 */
#include <math.h>

#include "ccore_internal.h"

CC_CHECK(reference_exo, CC_REFERENCE_MAX_EXO == 2 * CC_REFERENCE_MAX_TERMS + 1);
CC_CHECK(reference_gamma, CC_REFERENCE_P_GAMMA == CC_REFERENCE_P_PHI + 16);
CC_CHECK(reference_omega, CC_REFERENCE_P_OMEGA == CC_REFERENCE_P_GAMMA + 4 * CC_REFERENCE_MAX_EXO);
CC_CHECK(reference_par, CC_REFERENCE_PAR_SIZE == CC_REFERENCE_P_OMEGA + CC_REFERENCE_MAX_TERMS);

void cc_reference_step(const double *par, const double *zr, double t, double *zr_next)
{
    int m = (int)par[CC_REFERENCE_P_N_TERMS];
    if (m < 0) {
        m = 0;
    }
    if (m > CC_REFERENCE_MAX_TERMS) {
        m = CC_REFERENCE_MAX_TERMS;
    }
    double w[CC_REFERENCE_MAX_EXO];
    for (int i = 0; i < m; ++i) {
        const double arg = par[CC_REFERENCE_P_OMEGA + i] * t;
        w[2 * i] = sin(arg);
        w[2 * i + 1] = cos(arg);
    }
    w[2 * m] = 1.0; /* the offset's constant state */
    double next[4];
    for (int i = 0; i < 4; ++i) {
        double acc = 0.0;
        for (int j = 0; j < 4; ++j) {
            acc += par[CC_REFERENCE_P_PHI + 4 * i + j] * zr[j];
        }
        for (int j = 0; j <= 2 * m; ++j) {
            acc += par[CC_REFERENCE_P_GAMMA + CC_REFERENCE_MAX_EXO * i + j] * w[j];
        }
        next[i] = acc;
    }
    for (int i = 0; i < 4; ++i) {
        zr_next[i] = next[i];
    }
}

void cc_reference_trajectory(const double *par, const double *z0, double t0, double h, long long n_steps,
                             double *out)
{
    for (int i = 0; i < 4; ++i) {
        out[i] = z0[i];
    }
    for (long long k = 0; k < n_steps; ++k) {
        cc_reference_step(par, out + 4 * k, t0 + (double)k * h, out + 4 * (k + 1));
    }
}
