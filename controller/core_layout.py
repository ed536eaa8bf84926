"""The C core's layout: offsets into each controller's ``par``, ``state`` and ``sig``, and the sign codes.

Generated from ``controller/csrc/ccore_layout.h`` by ``python -m controller.native_build
--write-layout``; do not edit. tests/test_controller_core.py checks that it is up to date,
and :func:`controller.native.load` that the built library agrees with it.
"""

from typing import Final

# --- sign functions sg of Remark 5
SIGN_SMOOTH: Final = 0  # tanh(b y / 2) = (1 - exp(-b y)) / (1 + exp(-b y))
SIGN_SIGN: Final = 1  # sign(y), sign(0) = 0
SIGN_SAT: Final = 2  # max(-1, min(1, y / eps))
SIGN_TANH: Final = 3  # tanh(y / eps)

# --- the proposed controller (eq. 17-37) and its adaptive-bound variant (eq. 46-48)
PROPOSED_P_A: Final = 0  # A, 16 entries, row-major
PROPOSED_P_B: Final = 16  # B, 4
PROPOSED_P_H: Final = 20  # H, 4
PROPOSED_P_E: Final = 24  # E, 4
PROPOSED_P_CENTRES: Final = 28  # RBF centres c_i, 16 entries, row i = centre i
PROPOSED_P_INV2S2: Final = 44  # 1 / (2 sigma_i^2), 4
PROPOSED_P_LAMBDA: Final = 48  # diagonal of Lambda, 4
PROPOSED_P_EAH: Final = 52  # E (A + B H), 4 (the integrand row of eq. 33)
PROPOSED_P_PHI: Final = 56  # Phi = E B
PROPOSED_P_A1: Final = 57  # a1 of eq. (37)
PROPOSED_P_A2: Final = 58  # a2 of eq. (37)
PROPOSED_P_A3: Final = 59  # a3 (0 without the fixed-time terms)
PROPOSED_P_A4: Final = 60  # a4 (0 without the fixed-time terms)
PROPOSED_P_EPS: Final = 61  # epsilon of the a2 term
PROPOSED_P_TAU: Final = 62  # filter time constant tau (s)
PROPOSED_P_KF: Final = 63  # exp(-h / tau)
PROPOSED_P_KR: Final = 64  # exp(-rho h)
PROPOSED_P_GR: Final = 65  # (1 - exp(-rho h)) / rho
PROPOSED_P_NB2: Final = 66  # ||B||^2
PROPOSED_P_MU: Final = 67  # coefficient of Gamma in eq. (31)
PROPOSED_P_MU_CUBIC: Final = 68  # coefficient of ||Gamma|| Gamma in eq. (31)
PROPOSED_P_MU0: Final = 69  # coefficient of sg(Gamma) in eq. (31)
PROPOSED_P_SIGN_KIND: Final = 70  # a CC_SIGN_* code
PROPOSED_P_SIGN_B: Final = 71  # b of CC_SIGN_SMOOTH
PROPOSED_P_SIGN_EPS: Final = 72  # eps of CC_SIGN_SAT, CC_SIGN_TANH
PROPOSED_P_ESTIMATOR: Final = 73  # 1: estimator on (u_d used, its states advanced)
PROPOSED_P_VARIANT: Final = 74  # 1: adaptive-bound variant, eq. (46)-(48)
PROPOSED_P_ZETA: Final = 75  # zeta > 1 of eq. (46)
PROPOSED_P_ETA: Final = 76  # eta > 0 of eq. (47)
PROPOSED_P_H_STEP: Final = 77  # communication step h (s)
PROPOSED_P_DEADZONE: Final = 78  # eps / (zeta - 1) of eq. (47)-(48)
PROPOSED_P_UMAX: Final = 79  # output saturation u_max (N); inf: none
PROPOSED_P_EPS_R0: Final = 80  # eps_r_hat(0) of the variant (reset)
PROPOSED_P_KE: Final = 81  # exp(-h / tau_e,i) of the error filters, 4; 0: none
PROPOSED_PAR_SIZE: Final = 85
PROPOSED_S_EF: Final = 0  # e_f, 4
PROPOSED_S_UF: Final = 4  # u_f
PROPOSED_S_PHIF: Final = 5  # phi_f, 4
PROPOSED_S_P: Final = 9  # P, 16 entries, row-major
PROPOSED_S_Q: Final = 25  # Q, 4
PROPOSED_S_W: Final = 29  # w_hat, 4
PROPOSED_S_INTEGRAL: Final = 33  # integral_0^t E (A + B H) e dt (+ anti-windup)
PROPOSED_S_EE0: Final = 34  # E e(0)
PROPOSED_S_EPS_R: Final = 35  # eps_r_hat (variant)
PROPOSED_S_LMIN_MAX: Final = 36  # largest lambda_min(P) seen since reset
PROPOSED_S_EIN: Final = 37  # the filtered error the law sees, 4
PROPOSED_STATE_SIZE: Final = 41
PROPOSED_G_S: Final = 0  # s
PROPOSED_G_XI: Final = 1  # xi_hat
PROPOSED_G_W: Final = 2  # w_hat_1..4 at 2..5
PROPOSED_G_UN: Final = 6  # u_n
PROPOSED_G_UD: Final = 7  # u_d
PROPOSED_G_US: Final = 8  # u_s
PROPOSED_G_GAMMA_NORM: Final = 9  # gamma_norm
PROPOSED_G_LMIN: Final = 10  # lambda_min_P
PROPOSED_G_EPS_R: Final = 11  # eps_r_hat (variant only: the paper's law has 11)
PROPOSED_SIG_SIZE: Final = 12

# --- linear state feedback u = H e (state feedback, LQR, the paper's gains)
LINEAR_P_H: Final = 0  # H, 4
LINEAR_PAR_SIZE: Final = 4
LINEAR_STATE_SIZE: Final = 0  # static: no state
LINEAR_G_UN: Final = 0  # u_n = u
LINEAR_SIG_SIZE: Final = 1

# --- conventional sliding-mode control, sigma = E e
SMC_P_E: Final = 0  # E, 4
SMC_P_EA: Final = 4  # E A / (E B), 4
SMC_P_INV_PHI: Final = 8  # 1 / (E B)
SMC_P_KR: Final = 9  # reaching rate k_r (1/s)
SMC_P_KS: Final = 10  # switching gain k_s
SMC_P_SIGN_KIND: Final = 11  # a CC_SIGN_* code
SMC_P_SIGN_B: Final = 12  # b of CC_SIGN_SMOOTH
SMC_P_SIGN_EPS: Final = 13  # eps of CC_SIGN_SAT, CC_SIGN_TANH
SMC_PAR_SIZE: Final = 14
SMC_STATE_SIZE: Final = 0  # static: no state
SMC_G_SIGMA: Final = 0  # sigma
SMC_G_UEQ: Final = 1  # u_eq
SMC_G_USW: Final = 2  # u_sw
SMC_SIG_SIZE: Final = 3

# --- the reference model z_r' = A z_r + B r(t) (eq. 12), r a sum of sinusoids
REFERENCE_MAX_TERMS: Final = 8  # sinusoids at most
REFERENCE_MAX_EXO: Final = 17  # 2 MAX_TERMS + 1: exosystem states at most
REFERENCE_P_N_TERMS: Final = 0  # number of sinusoids m
REFERENCE_P_PHI: Final = 1  # Phi = expm(A h), 16 entries, row-major
REFERENCE_P_GAMMA: Final = 17  # Gamma, 4 rows of MAX_EXO (2m + 1 used)
REFERENCE_P_OMEGA: Final = 85  # angular frequencies w_i (rad/s), MAX_TERMS
REFERENCE_PAR_SIZE: Final = 93
REFERENCE_STATE_SIZE: Final = 4  # z_r
