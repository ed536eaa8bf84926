/*
 * ccore_layout.h -- where every controller keeps each quantity: the offsets into its
 * parameter vector `par`, its state vector `state` and its signal vector `sig`, and the
 * sign-function codes.
 *
 * This file is the ONE source of the layout. Each entry is X(NAME, VALUE) with a
 * literal integer VALUE; the C code sees them as enumerators (ccore.h), the library
 * exports them as a table (cc_layout), and controller/core_layout.py is generated from
 * this file (`python -m controller.native_build --write-layout`). Tests check that the
 * generated module, controller/kernel_layout.py (the numba kernels' copy) and the
 * built library all agree with it.
 *
 * Keep to the form X(CC_NAME, integer) with C comments only: the generator reads it.
 * Arrays are row-major; "n" after a comment is the number of entries.
 */
#ifndef CCORE_LAYOUT_H
#define CCORE_LAYOUT_H

/* --- sign functions sg of Remark 5 ----------------------------------------------- */
#define CC_LAYOUT_SIGN(X)                                                        \
    X(CC_SIGN_SMOOTH, 0) /* tanh(b y / 2) = (1 - exp(-b y)) / (1 + exp(-b y)) */ \
    X(CC_SIGN_SIGN, 1)   /* sign(y), sign(0) = 0 */                              \
    X(CC_SIGN_SAT, 2)    /* max(-1, min(1, y / eps)) */                          \
    X(CC_SIGN_TANH, 3)   /* tanh(y / eps) */

/* --- the proposed controller (eq. 17-37) and its adaptive-bound variant (eq. 46-48) */
#define CC_LAYOUT_PROPOSED(X)                                                              \
    X(CC_PROPOSED_P_A, 0)          /* A, 16 entries, row-major */                          \
    X(CC_PROPOSED_P_B, 16)         /* B, 4 */                                              \
    X(CC_PROPOSED_P_H, 20)         /* H, 4 */                                              \
    X(CC_PROPOSED_P_E, 24)         /* E, 4 */                                              \
    X(CC_PROPOSED_P_CENTRES, 28)   /* RBF centres c_i, 16 entries, row i = centre i */     \
    X(CC_PROPOSED_P_INV2S2, 44)    /* 1 / (2 sigma_i^2), 4 */                              \
    X(CC_PROPOSED_P_LAMBDA, 48)    /* diagonal of Lambda, 4 */                             \
    X(CC_PROPOSED_P_EAH, 52)       /* E (A + B H), 4 (the integrand row of eq. 33) */      \
    X(CC_PROPOSED_P_PHI, 56)       /* Phi = E B */                                         \
    X(CC_PROPOSED_P_A1, 57)        /* a1 of eq. (37) */                                    \
    X(CC_PROPOSED_P_A2, 58)        /* a2 of eq. (37) */                                    \
    X(CC_PROPOSED_P_A3, 59)        /* a3 (0 without the fixed-time terms) */               \
    X(CC_PROPOSED_P_A4, 60)        /* a4 (0 without the fixed-time terms) */               \
    X(CC_PROPOSED_P_EPS, 61)       /* epsilon of the a2 term */                            \
    X(CC_PROPOSED_P_TAU, 62)       /* filter time constant tau (s) */                      \
    X(CC_PROPOSED_P_KF, 63)        /* exp(-h / tau) */                                     \
    X(CC_PROPOSED_P_KR, 64)        /* exp(-rho h) */                                       \
    X(CC_PROPOSED_P_GR, 65)        /* (1 - exp(-rho h)) / rho */                           \
    X(CC_PROPOSED_P_NB2, 66)       /* ||B||^2 */                                           \
    X(CC_PROPOSED_P_MU, 67)        /* coefficient of Gamma in eq. (31) */                  \
    X(CC_PROPOSED_P_MU_CUBIC, 68)  /* coefficient of ||Gamma|| Gamma in eq. (31) */        \
    X(CC_PROPOSED_P_MU0, 69)       /* coefficient of sg(Gamma) in eq. (31) */              \
    X(CC_PROPOSED_P_SIGN_KIND, 70) /* a CC_SIGN_* code */                                  \
    X(CC_PROPOSED_P_SIGN_B, 71)    /* b of CC_SIGN_SMOOTH */                               \
    X(CC_PROPOSED_P_SIGN_EPS, 72)  /* eps of CC_SIGN_SAT, CC_SIGN_TANH */                  \
    X(CC_PROPOSED_P_ESTIMATOR, 73) /* 1: estimator on (u_d used, its states advanced) */   \
    X(CC_PROPOSED_P_VARIANT, 74)   /* 1: adaptive-bound variant, eq. (46)-(48) */          \
    X(CC_PROPOSED_P_ZETA, 75)      /* zeta > 1 of eq. (46) */                              \
    X(CC_PROPOSED_P_ETA, 76)       /* eta > 0 of eq. (47) */                               \
    X(CC_PROPOSED_P_H_STEP, 77)    /* communication step h (s) */                          \
    X(CC_PROPOSED_P_DEADZONE, 78)  /* eps / (zeta - 1) of eq. (47)-(48) */                 \
    X(CC_PROPOSED_P_UMAX, 79)      /* output saturation u_max (N); inf: none */            \
    X(CC_PROPOSED_P_EPS_R0, 80)    /* eps_r_hat(0) of the variant (reset) */               \
    X(CC_PROPOSED_P_KE, 81)        /* exp(-h / tau_e,i) of the error filters, 4; 0: none */ \
    X(CC_PROPOSED_PAR_SIZE, 85)                                                            \
    X(CC_PROPOSED_S_EF, 0)         /* e_f, 4 */                                            \
    X(CC_PROPOSED_S_UF, 4)         /* u_f */                                               \
    X(CC_PROPOSED_S_PHIF, 5)       /* phi_f, 4 */                                          \
    X(CC_PROPOSED_S_P, 9)          /* P, 16 entries, row-major */                          \
    X(CC_PROPOSED_S_Q, 25)         /* Q, 4 */                                              \
    X(CC_PROPOSED_S_W, 29)         /* w_hat, 4 */                                          \
    X(CC_PROPOSED_S_INTEGRAL, 33)  /* integral_0^t E (A + B H) e dt (+ anti-windup) */     \
    X(CC_PROPOSED_S_EE0, 34)       /* E e(0) */                                            \
    X(CC_PROPOSED_S_EPS_R, 35)     /* eps_r_hat (variant) */                               \
    X(CC_PROPOSED_S_LMIN_MAX, 36)  /* largest lambda_min(P) seen since reset */            \
    X(CC_PROPOSED_S_EIN, 37)       /* the filtered error the law sees, 4 */                \
    X(CC_PROPOSED_STATE_SIZE, 41)                                                          \
    X(CC_PROPOSED_G_S, 0)          /* s */                                                 \
    X(CC_PROPOSED_G_XI, 1)         /* xi_hat */                                            \
    X(CC_PROPOSED_G_W, 2)          /* w_hat_1..4 at 2..5 */                                \
    X(CC_PROPOSED_G_UN, 6)         /* u_n */                                               \
    X(CC_PROPOSED_G_UD, 7)         /* u_d */                                               \
    X(CC_PROPOSED_G_US, 8)         /* u_s */                                               \
    X(CC_PROPOSED_G_GAMMA_NORM, 9) /* gamma_norm */                                        \
    X(CC_PROPOSED_G_LMIN, 10)      /* lambda_min_P */                                      \
    X(CC_PROPOSED_G_EPS_R, 11)     /* eps_r_hat (variant only: the paper's law has 11) */  \
    X(CC_PROPOSED_SIG_SIZE, 12)

/* --- linear state feedback u = H e (state feedback, LQR, the paper's gains) ------ */
#define CC_LAYOUT_LINEAR(X)                           \
    X(CC_LINEAR_P_H, 0)    /* H, 4 */                 \
    X(CC_LINEAR_PAR_SIZE, 4)                          \
    X(CC_LINEAR_STATE_SIZE, 0) /* static: no state */ \
    X(CC_LINEAR_G_UN, 0)   /* u_n = u */              \
    X(CC_LINEAR_SIG_SIZE, 1)

/* --- conventional sliding-mode control, sigma = E e ------------------------------ */
#define CC_LAYOUT_SMC(X)                                           \
    X(CC_SMC_P_E, 0)          /* E, 4 */                           \
    X(CC_SMC_P_EA, 4)         /* E A / (E B), 4 */                 \
    X(CC_SMC_P_INV_PHI, 8)    /* 1 / (E B) */                      \
    X(CC_SMC_P_KR, 9)         /* reaching rate k_r (1/s) */        \
    X(CC_SMC_P_KS, 10)        /* switching gain k_s */             \
    X(CC_SMC_P_SIGN_KIND, 11) /* a CC_SIGN_* code */               \
    X(CC_SMC_P_SIGN_B, 12)    /* b of CC_SIGN_SMOOTH */            \
    X(CC_SMC_P_SIGN_EPS, 13)  /* eps of CC_SIGN_SAT, CC_SIGN_TANH */ \
    X(CC_SMC_PAR_SIZE, 14)                                         \
    X(CC_SMC_STATE_SIZE, 0)   /* static: no state */               \
    X(CC_SMC_G_SIGMA, 0)      /* sigma */                          \
    X(CC_SMC_G_UEQ, 1)        /* u_eq */                           \
    X(CC_SMC_G_USW, 2)        /* u_sw */                           \
    X(CC_SMC_SIG_SIZE, 3)

/* --- the reference model z_r' = A z_r + B r(t) (eq. 12), r a sum of sinusoids ----- */
/* z_r(k+1) = Phi z_r(k) + Gamma w(t_k), w = [sin(w_1 t), cos(w_1 t), ..., 1]         */
#define CC_LAYOUT_REFERENCE(X)                                                     \
    X(CC_REFERENCE_MAX_TERMS, 8)  /* sinusoids at most */                          \
    X(CC_REFERENCE_MAX_EXO, 17)   /* 2 MAX_TERMS + 1: exosystem states at most */  \
    X(CC_REFERENCE_P_N_TERMS, 0)  /* number of sinusoids m */                      \
    X(CC_REFERENCE_P_PHI, 1)      /* Phi = expm(A h), 16 entries, row-major */     \
    X(CC_REFERENCE_P_GAMMA, 17)   /* Gamma, 4 rows of MAX_EXO (2m + 1 used) */     \
    X(CC_REFERENCE_P_OMEGA, 85)   /* angular frequencies w_i (rad/s), MAX_TERMS */ \
    X(CC_REFERENCE_PAR_SIZE, 93)                                                   \
    X(CC_REFERENCE_STATE_SIZE, 4) /* z_r */

#define CC_LAYOUT(X)       \
    CC_LAYOUT_SIGN(X)      \
    CC_LAYOUT_PROPOSED(X)  \
    CC_LAYOUT_LINEAR(X)    \
    CC_LAYOUT_SMC(X)       \
    CC_LAYOUT_REFERENCE(X)

#endif /* CCORE_LAYOUT_H */
