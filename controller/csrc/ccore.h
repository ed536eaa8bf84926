/*
 * ccore.h -- the controller's arithmetic in C99: the public interface of libccore.
 *
 * Every controller kind has a reset and a step of one shape each (cc_reset_fn,
 * cc_step_fn), so that a compiled loop can call any of them through one function
 * pointer. A kind keeps nothing of its own: its parameters, states and recorded
 * signals live in caller-provided double arrays laid out as ccore_layout.h says (the
 * *_PAR_SIZE, *_STATE_SIZE, *_SIG_SIZE entries give their lengths). No function
 * allocates, keeps globals or touches anything but its arguments; only libc and
 * libm are needed.
 *
 * Timing (controller/base.py): reset once with the error e(t0); then once per
 * communication step k, u_k = step(par, state, e_k, r_k, sig) uses e_k and the states
 * at t_k only, writes the signals as used for u_k into sig and advances state to
 * t_(k+1). None of the controllers uses r or t (no feed-forward, time-invariant);
 * both are in the signature so that every kind has the same one.
 *
 * Units: e in [m, rad, m/s, rad/s], u in N, times in s.
 */
#ifndef CCORE_H
#define CCORE_H

#include "ccore_layout.h"

/* Only the functions marked CC_API are exported; build with -fvisibility=hidden. A library
 * that compiles the core in without exporting it (the controller FMU) defines CC_API empty. */
#if defined(CC_API)
/* as the includer defined it */
#elif defined(_WIN32)
#define CC_API __declspec(dllexport)
#elif defined(__GNUC__)
#define CC_API __attribute__((visibility("default")))
#else
#define CC_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* The layout entries of ccore_layout.h as enumerators. */
#define CC_ENUMERATOR(name, value) name = value,
enum cc_layout_entry { CC_LAYOUT(CC_ENUMERATOR) };
#undef CC_ENUMERATOR

/* Bumped when a signature changes; the Python binding refuses another version. */
#define CC_ABI_VERSION 1

/* Reset a controller for a run that starts at t0 (s) with the error e0 (4). */
typedef void (*cc_reset_fn)(const double *par, double *state, const double *e0, double t0, double *sig);
/* One communication step: return u_k (N) for e_k (4); see the timing above. */
typedef double (*cc_step_fn)(const double *par, double *state, const double *e, double r, double *sig);

/* --- the library ------------------------------------------------------------------ */
CC_API int cc_abi_version(void);
/* Write up to `capacity` entries of the layout table (names and values of
 * ccore_layout.h, in its order) and return the number of entries there are. */
CC_API int cc_layout(const char **names, int *values, int capacity);

/* --- building blocks (exported for tests) ----------------------------------------- */
/* sg(y) of Remark 5: kind is a CC_SIGN_* code; b for CC_SIGN_SMOOTH, eps otherwise. */
CC_API double cc_sign(double y, int kind, double b, double eps);
/* Smallest eigenvalue of the symmetric 4x4 matrix m (16, row-major; symmetrised). */
CC_API double cc_sym4_min_eigenvalue(const double *m);

/* --- the proposed controller, both variants (eq. 17-37, 46-48): CC_PROPOSED_* ------ */
CC_API void cc_proposed_reset(const double *par, double *state, const double *e0, double t0, double *sig);
CC_API double cc_proposed_step(const double *par, double *state, const double *e, double r, double *sig);

/* --- linear state feedback u = H e: CC_LINEAR_* ----------------------------------- */
CC_API void cc_linear_reset(const double *par, double *state, const double *e0, double t0, double *sig);
CC_API double cc_linear_step(const double *par, double *state, const double *e, double r, double *sig);

/* --- conventional sliding-mode control: CC_SMC_* ---------------------------------- */
CC_API void cc_smc_reset(const double *par, double *state, const double *e0, double t0, double *sig);
CC_API double cc_smc_step(const double *par, double *state, const double *e, double r, double *sig);

/* --- the reference model (eq. 12), one exact step: CC_REFERENCE_* ------------------ */
/* zr_next = Phi zr + Gamma w(t), w(t) = [sin(w_i t), cos(w_i t)]_i, 1; t = t_k (s).
 * zr and zr_next (4 each) may be the same array. */
CC_API void cc_reference_step(const double *par, const double *zr, double t, double *zr_next);
/* z_r at t_k = t0 + k h, k = 0..n_steps, into out ((n_steps + 1) x 4, row-major) from z0:
 * cc_reference_step from t_k, exactly as an instance that steps it once per point does
 * (the controller FMU), so a loop that takes its z_r from here sees the same bits. */
CC_API void cc_reference_trajectory(const double *par, const double *z0, double t0, double h, long long n_steps,
                                    double *out);

#ifdef __cplusplus
}
#endif

#endif /* CCORE_H */
