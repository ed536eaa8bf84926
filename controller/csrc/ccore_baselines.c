/*
 * ccore_baselines.c -- the baselines of the comparison study (controller/baselines.py):
 *
 * linear state feedback (the state-feedback, LQR and paper-gain methods), CC_LINEAR_*:
 *
 *   u = H e                                                   (eq. 32 without u_c)
 *
 * conventional sliding-mode control, CC_SMC_* (linear surface, reaching phase):
 *
 *   sigma = E e,  u = u_eq + u_sw,  u_eq = -(E B)^-1 E A e,
 *   u_sw = -(E B)^-1 (k_r sigma + k_s sg(sigma))
 *
 * Both are static: their state arrays are never read or written (size 0).
 */
#include "ccore_internal.h"

CC_CHECK(linear_par, CC_LINEAR_P_H + 4 <= CC_LINEAR_PAR_SIZE);
CC_CHECK(smc_par, CC_SMC_P_SIGN_EPS < CC_SMC_PAR_SIZE);
CC_CHECK(smc_sig, CC_SMC_G_USW < CC_SMC_SIG_SIZE);

void cc_linear_reset(const double *par, double *state, const double *e0, double t0, double *sig)
{
    (void)par;
    (void)state;
    (void)e0;
    (void)t0;
    sig[CC_LINEAR_G_UN] = 0.0;
}

double cc_linear_step(const double *par, double *state, const double *e, double r, double *sig)
{
    (void)state;
    (void)r;
    const double *H = par + CC_LINEAR_P_H;
    const double u = H[0] * e[0] + H[1] * e[1] + H[2] * e[2] + H[3] * e[3];
    sig[CC_LINEAR_G_UN] = u;
    return u;
}

void cc_smc_reset(const double *par, double *state, const double *e0, double t0, double *sig)
{
    (void)par;
    (void)state;
    (void)e0;
    (void)t0;
    sig[CC_SMC_G_SIGMA] = 0.0;
    sig[CC_SMC_G_UEQ] = 0.0;
    sig[CC_SMC_G_USW] = 0.0;
}

double cc_smc_step(const double *par, double *state, const double *e, double r, double *sig)
{
    (void)state;
    (void)r;
    const double *E = par + CC_SMC_P_E;
    const double *c = par + CC_SMC_P_EA;
    const double sigma = E[0] * e[0] + E[1] * e[1] + E[2] * e[2] + E[3] * e[3];
    const double u_eq = -(c[0] * e[0] + c[1] * e[1] + c[2] * e[2] + c[3] * e[3]);
    const double sg = cc_sign(sigma, (int)par[CC_SMC_P_SIGN_KIND], par[CC_SMC_P_SIGN_B], par[CC_SMC_P_SIGN_EPS]);
    const double u_sw = -par[CC_SMC_P_INV_PHI] * (par[CC_SMC_P_KR] * sigma + par[CC_SMC_P_KS] * sg);
    sig[CC_SMC_G_SIGMA] = sigma;
    sig[CC_SMC_G_UEQ] = u_eq;
    sig[CC_SMC_G_USW] = u_sw;
    return u_eq + u_sw;
}
