"""Where the proposed controller's numba kernel keeps each quantity: offsets into ``par``,
``state`` and the signal vector, and the sign-function codes.

A copy, for numba (which freezes module-level integers into the compiled code), of the
``CC_PROPOSED_*`` and ``CC_SIGN_*`` entries of ``controller/csrc/ccore_layout.h``, the
one source of the layout: ``P_A`` here is ``CC_PROPOSED_P_A`` there. The C core and the
numba kernel work on the same arrays (the compiled loop runs :func:`controller.kernels.proposed_step`
on the arrays of a :class:`controller.proposed.ProposedController` stepped in C), and
tests/test_controller_core.py checks that every value here agrees with the header.

Apart from :mod:`controller.kernels` (numba source) so that it imports without numba.
"""

from controller.aot import AotModule

# --- sign-function kinds (Remark 5) -------------------------------------------------
SIGN_SMOOTH = 0  # tanh(b y / 2) = (1 - exp(-b y)) / (1 + exp(-b y))
SIGN_SIGN = 1  # sign(y), sign(0) = 0
SIGN_SAT = 2  # max(-1, min(1, y / eps))
SIGN_TANH = 3  # tanh(y / eps)

# --- layout of ``par`` (parameters, fixed during a run) -----------------------------
P_A = 0  # A, 16 entries, row-major
P_B = 16  # B, 4
P_H = 20  # H, 4
P_E = 24  # E, 4
P_CENTRES = 28  # RBF centres c_i, 16 entries, row i = centre i
P_INV2S2 = 44  # 1 / (2 sigma_i^2), 4
P_LAMBDA = 48  # diagonal of Lambda, 4
P_EAH = 52  # E (A + B H), 4 (the integrand row of eq. 33)
P_PHI = 56  # Phi = E B
P_A1 = 57
P_A2 = 58
P_A3 = 59
P_A4 = 60
P_EPS = 61  # epsilon of the a2 term
P_TAU = 62
P_KF = 63  # exp(-h / tau)
P_KR = 64  # exp(-rho h)
P_GR = 65  # (1 - exp(-rho h)) / rho
P_NB2 = 66  # ||B||^2
P_MU = 67  # coefficient of Gamma in eq. (31)
P_MU_CUBIC = 68  # coefficient of ||Gamma|| Gamma in eq. (31)
P_MU0 = 69  # coefficient of sg(Gamma) in eq. (31)
P_SIGN_KIND = 70
P_SIGN_B = 71
P_SIGN_EPS = 72
P_ESTIMATOR = 73  # 1.0: estimator on (u_d used, estimator states advanced)
P_VARIANT = 74  # 1.0: adaptive-bound variant, eq. (46)-(48)
P_ZETA = 75
P_ETA = 76
P_H_STEP = 77  # communication step h (s)
P_DEADZONE = 78  # eps / (zeta - 1) of eq. (47)-(48)
P_UMAX = 79  # output saturation u_max (N); inf = none (anti-windup of the integral surface)
P_EPS_R0 = 80  # eps_r_hat(0) of the variant (read by the C core's reset only)
PAR_SIZE = 81

# --- layout of ``state`` -------------------------------------------------------------
S_EF = 0  # e_f, 4
S_UF = 4  # u_f
S_PHIF = 5  # phi_f, 4
S_P = 9  # P, 16 entries, row-major
S_Q = 25  # Q, 4
S_W = 29  # w_hat, 4
S_INTEGRAL = 33  # integral_0^t E (A + B H) e dt
S_EE0 = 34  # E e(0)
S_EPS_R = 35  # eps_r_hat (variant)
S_LMIN_MAX = 36  # largest lambda_min(P) seen since reset
STATE_SIZE = 37

# --- layout of the signal vector -----------------------------------------------------
G_S = 0
G_XI = 1
G_W = 2  # w_hat_1..4 at indices 2..5
G_UN = 6
G_UD = 7
G_US = 8
G_GAMMA_NORM = 9
G_LMIN = 10
G_EPS_R = 11  # variant only
SIG_SIZE = 12

# --- the compiled module -------------------------------------------------------------
#: :mod:`controller.kernels` compiled ahead of time; ``.load()``
#: gives the functions, from the extension or (``COSIM_KERNELS=jit``) from numba's JIT.
CONTROLLER_KERNELS = AotModule(
    "cartpendulum_controller_kernels",
    table="controller.kernels",
    sources=("controller.kernels", "controller.kernel_layout"),
    exports={
        # the functions the Python side calls (the compiled loop compiles proposed_step in its own)
        "proposed_step": ("f8", ("readonly f8[:]", "f8[:]", "readonly f8[:]", "f8[:]")),
        "memory_decay_gain": ("(f8, f8)", ("f8", "f8")),
        "smooth_sign": ("f8", ("f8", "i8", "f8", "f8")),
    },
)
