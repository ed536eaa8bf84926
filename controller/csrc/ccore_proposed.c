/*
 * ccore_proposed.c -- the paper's adaptive fixed-time integral sliding-mode controller
 * (RBF estimator, eq. 17-37) and its adaptive-bound variant (eq. 46-48, Corollary 1),
 * as shared/spec/controller.md reads them. Layout: CC_PROPOSED_* of ccore_layout.h.
 *
 * Continuous-time law (Phi = E B):
 *
 *   phi_i(e) = exp(-||e - c_i||^2 / (2 sigma_i^2))                        (17, 52)
 *   tau e_f' + e_f = e,  tau u_f' + u_f = u,  tau phi_f' + phi_f = phi(e)  (19-21)
 *   y_f = (e - e_f)/tau - A e_f - B u_f                                   (22-24)
 *   P' = -rho P + ||B||^2 phi_f phi_f^T,  Q' = -rho Q + phi_f (B^T y_f)   (25-26)
 *   Gamma = P w_hat - Q                                                   (30)
 *   w_hat' = Lambda (Phi phi s - mu Gamma - mu ||Gamma|| Gamma - mu0 sg(Gamma))     (31)
 *   s = E e - E e(0) - integral_0^t E (A + B H) e dt                      (33)
 *   u = H e + u_d + u_s,  u_d = -phi^T w_hat                              (32, 36)
 *   u_s = -a1 Phi s - a2 Phi s |Phi s| / ((Phi s)^2 + eps)
 *         - a3 Phi s |s| - a4 Phi sg(Phi s)                               (37)
 *
 * Variant: a2 -> eps_r_hat zeta, last term -a4 Phi sg(s) (46); while |Phi s| > eps /
 * (zeta - 1): eps_r_hat' = eta |Phi s| (47), w_hat' = Lambda Phi phi s (48); else 0.
 *
 * Error filters (option error_filter, off by default): the law sees, in place of the
 * measured error e_k, y_k = y_(k-1) + (1 - k_e)(e_k - y_(k-1)) per component, y_(-1) =
 * e(0), k_e = exp(-h / tau_e): a first-order low-pass of time constant tau_e (exact for
 * an input held over the step), e.g. on the noisy velocity errors; k_e = 0 passes e_k.
 *
 * Discretisation at the step h: u_k and the signals use e_k and the states at t_k;
 * then the filters and the -rho decay of P, Q advance exactly with their inputs held
 * (k_f = exp(-h/tau), k_r = exp(-rho h), g_r = (1 - k_r)/rho), the adaptive laws by one
 * forward-Euler step, the integral of (33) by the left-rectangle rule with e_k. With an
 * output limit u_max, u_k = sat(u_c,k) and the integral adds Phi (u_k - u_c,k) (back-
 * calculation anti-windup, so s' = Phi (u_d + u_s) + E B d whether saturated or not);
 * u_f takes the applied u_k. The operations are those of controller/kernels.py's
 * proposed_step in the same order, so both give the same bits.
 */
#include <math.h>

#include "ccore_internal.h"

CC_CHECK(proposed_par, CC_PROPOSED_P_KE + 4 <= CC_PROPOSED_PAR_SIZE);
CC_CHECK(proposed_state, CC_PROPOSED_S_EIN + 4 <= CC_PROPOSED_STATE_SIZE);
CC_CHECK(proposed_sig, CC_PROPOSED_G_EPS_R < CC_PROPOSED_SIG_SIZE && CC_PROPOSED_G_W + 4 <= CC_PROPOSED_G_UN);

/* phi_i(e) = exp(-||e - c_i||^2 / (2 sigma_i^2)), i = 1..4 (eq. 17, 52) */
static void rbf_eval(const double *par, const double *e, double *out)
{
    for (int i = 0; i < 4; ++i) {
        double d2 = 0.0;
        for (int j = 0; j < 4; ++j) {
            const double d = e[j] - par[CC_PROPOSED_P_CENTRES + 4 * i + j];
            d2 += d * d;
        }
        out[i] = exp(-d2 * par[CC_PROPOSED_P_INV2S2 + i]);
    }
}

void cc_proposed_reset(const double *par, double *state, const double *e0, double t0, double *sig)
{
    (void)t0;
    for (int i = 0; i < CC_PROPOSED_STATE_SIZE; ++i) {
        state[i] = 0.0;
    }
    double ee0 = 0.0;
    for (int j = 0; j < 4; ++j) {
        ee0 += par[CC_PROPOSED_P_E + j] * e0[j];
    }
    state[CC_PROPOSED_S_EE0] = ee0; /* s(0) = 0: no reaching phase (eq. 33) */
    for (int j = 0; j < 4; ++j) {
        state[CC_PROPOSED_S_EIN + j] = e0[j]; /* the error filters start at e(0): no start transient */
    }
    state[CC_PROPOSED_S_EPS_R] = par[CC_PROPOSED_P_EPS_R0];
    const int n_sig = par[CC_PROPOSED_P_VARIANT] != 0.0 ? CC_PROPOSED_G_EPS_R + 1 : CC_PROPOSED_G_EPS_R;
    for (int i = 0; i < n_sig; ++i) {
        sig[i] = 0.0;
    }
}

double cc_proposed_step(const double *par, double *state, const double *e_measured, double r, double *sig)
{
    (void)r;
    /* the error the law sees: each component through its filter, or as measured (k_e = 0) */
    double e[4];
    for (int j = 0; j < 4; ++j) {
        const double ke = par[CC_PROPOSED_P_KE + j];
        if (ke == 0.0) {
            e[j] = e_measured[j];
        } else {
            const double previous = state[CC_PROPOSED_S_EIN + j];
            e[j] = previous + (1.0 - ke) * (e_measured[j] - previous);
        }
        state[CC_PROPOSED_S_EIN + j] = e[j];
    }
    double phi[4];
    rbf_eval(par, e, phi);

    /* sliding variable, eq. (33) */
    double Ee = 0.0;
    for (int j = 0; j < 4; ++j) {
        Ee += par[CC_PROPOSED_P_E + j] * e[j];
    }
    const double s = Ee - state[CC_PROPOSED_S_EE0] - state[CC_PROPOSED_S_INTEGRAL];
    const double Phi = par[CC_PROPOSED_P_PHI];
    const double ps = Phi * s;

    const int estimator_on = par[CC_PROPOSED_P_ESTIMATOR] != 0.0;
    const int variant = par[CC_PROPOSED_P_VARIANT] != 0.0;
    const int kind = (int)par[CC_PROPOSED_P_SIGN_KIND];
    const double sgb = par[CC_PROPOSED_P_SIGN_B];
    const double sgeps = par[CC_PROPOSED_P_SIGN_EPS];

    /* estimate xi_hat = phi^T w_hat and the nominal and estimator terms, eq. (32), (36) */
    double xi = 0.0;
    for (int i = 0; i < 4; ++i) {
        xi += phi[i] * state[CC_PROPOSED_S_W + i];
    }
    double un = 0.0;
    for (int j = 0; j < 4; ++j) {
        un += par[CC_PROPOSED_P_H + j] * e[j];
    }
    const double ud = estimator_on ? -xi : 0.0;

    /* robust part, eq. (37) or (46) */
    const double unit = ps * fabs(ps) / (ps * ps + par[CC_PROPOSED_P_EPS]);
    double us;
    if (variant) {
        us = -par[CC_PROPOSED_P_A1] * ps - state[CC_PROPOSED_S_EPS_R] * par[CC_PROPOSED_P_ZETA] * unit -
             par[CC_PROPOSED_P_A3] * ps * fabs(s) - par[CC_PROPOSED_P_A4] * Phi * cc_sign(s, kind, sgb, sgeps);
    } else {
        us = -par[CC_PROPOSED_P_A1] * ps - par[CC_PROPOSED_P_A2] * unit - par[CC_PROPOSED_P_A3] * ps * fabs(s) -
             par[CC_PROPOSED_P_A4] * Phi * cc_sign(ps, kind, sgb, sgeps);
    }
    const double u_command = un + ud + us;
    const double umax = par[CC_PROPOSED_P_UMAX];
    double u = u_command; /* sat(u_c); NaN stays NaN */
    if (u < -umax) {
        u = -umax;
    }
    if (u > umax) {
        u = umax;
    }

    /* the record of step k: values as used for u_k, before any state advances */
    sig[CC_PROPOSED_G_S] = s;
    sig[CC_PROPOSED_G_XI] = xi;
    for (int i = 0; i < 4; ++i) {
        sig[CC_PROPOSED_G_W + i] = state[CC_PROPOSED_S_W + i];
    }
    sig[CC_PROPOSED_G_UN] = un;
    sig[CC_PROPOSED_G_UD] = ud;
    sig[CC_PROPOSED_G_US] = us;
    if (variant) {
        sig[CC_PROPOSED_G_EPS_R] = state[CC_PROPOSED_S_EPS_R];
    }

    const double h = par[CC_PROPOSED_P_H_STEP];
    double gamma_norm = 0.0;
    double lmin = 0.0;
    if (estimator_on) {
        /* Gamma = P w_hat - Q (eq. 30), with the memory at t_k */
        double gamma[4];
        double g2 = 0.0;
        for (int i = 0; i < 4; ++i) {
            double acc = -state[CC_PROPOSED_S_Q + i];
            for (int j = 0; j < 4; ++j) {
                acc += state[CC_PROPOSED_S_P + 4 * i + j] * state[CC_PROPOSED_S_W + j];
            }
            gamma[i] = acc;
            g2 += acc * acc;
        }
        gamma_norm = sqrt(g2);
        lmin = cc_sym4_min_eigenvalue(state + CC_PROPOSED_S_P);
        if (lmin > state[CC_PROPOSED_S_LMIN_MAX]) {
            state[CC_PROPOSED_S_LMIN_MAX] = lmin;
        }

        /* regression target y_f = (e - e_f)/tau - A e_f - B u_f (eq. 22-24), projected: B^T y_f */
        const double tau = par[CC_PROPOSED_P_TAU];
        const double uf = state[CC_PROPOSED_S_UF];
        double bty = 0.0;
        for (int i = 0; i < 4; ++i) {
            double yi = (e[i] - state[CC_PROPOSED_S_EF + i]) / tau - par[CC_PROPOSED_P_B + i] * uf;
            for (int j = 0; j < 4; ++j) {
                yi -= par[CC_PROPOSED_P_A + 4 * i + j] * state[CC_PROPOSED_S_EF + j];
            }
            bty += par[CC_PROPOSED_P_B + i] * yi;
        }

        /* adaptive law (eq. 31 or 48), evaluated at t_k, forward-Euler step */
        const int dead = variant && fabs(ps) <= par[CC_PROPOSED_P_DEADZONE];
        for (int i = 0; i < 4; ++i) {
            double wdot;
            if (variant) {
                wdot = dead ? 0.0 : par[CC_PROPOSED_P_LAMBDA + i] * Phi * phi[i] * s;
            } else {
                const double gi = gamma[i];
                wdot = par[CC_PROPOSED_P_LAMBDA + i] *
                       (Phi * phi[i] * s - par[CC_PROPOSED_P_MU] * gi - par[CC_PROPOSED_P_MU_CUBIC] * gamma_norm * gi -
                        par[CC_PROPOSED_P_MU0] * cc_sign(gi, kind, sgb, sgeps));
            }
            state[CC_PROPOSED_S_W + i] += h * wdot;
        }

        /* memory P, Q (eq. 25-26): exact decay, integrand held at its t_k value */
        const double kr = par[CC_PROPOSED_P_KR];
        const double gr = par[CC_PROPOSED_P_GR] * par[CC_PROPOSED_P_NB2];
        for (int i = 0; i < 4; ++i) {
            const double pfi = state[CC_PROPOSED_S_PHIF + i];
            for (int j = 0; j < 4; ++j) {
                state[CC_PROPOSED_S_P + 4 * i + j] =
                    kr * state[CC_PROPOSED_S_P + 4 * i + j] + gr * pfi * state[CC_PROPOSED_S_PHIF + j];
            }
            state[CC_PROPOSED_S_Q + i] = kr * state[CC_PROPOSED_S_Q + i] + par[CC_PROPOSED_P_GR] * pfi * bty;
        }

        /* filters (eq. 19-21): exact, inputs held over the step */
        const double kf = par[CC_PROPOSED_P_KF];
        for (int i = 0; i < 4; ++i) {
            state[CC_PROPOSED_S_EF + i] = cc_lowpass(state[CC_PROPOSED_S_EF + i], e[i], kf);
            state[CC_PROPOSED_S_PHIF + i] = cc_lowpass(state[CC_PROPOSED_S_PHIF + i], phi[i], kf);
        }
        state[CC_PROPOSED_S_UF] = cc_lowpass(uf, u, kf);
    }

    /* the bound estimate, eq. (47), outside its dead zone */
    if (variant && fabs(ps) > par[CC_PROPOSED_P_DEADZONE]) {
        state[CC_PROPOSED_S_EPS_R] += h * par[CC_PROPOSED_P_ETA] * fabs(ps);
    }

    /* the integral of eq. (33): left-rectangle rule with e_k; under saturation plus
     * Phi (u - u_command), so that s' = Phi (u_d + u_s) + E d as without it (anti-windup) */
    double acc = Phi * (u - u_command);
    for (int j = 0; j < 4; ++j) {
        acc += par[CC_PROPOSED_P_EAH + j] * e[j];
    }

    sig[CC_PROPOSED_G_GAMMA_NORM] = gamma_norm;
    sig[CC_PROPOSED_G_LMIN] = lmin;
    state[CC_PROPOSED_S_INTEGRAL] += h * acc;
    return u;
}
