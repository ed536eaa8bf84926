/*
 * Dormand-Prince 5(4) embedded Runge-Kutta integrator with error control
 * (Hairer, Norsett, Wanner, Solving ODEs I, 2nd ed., Sec. II.4 and II.5; the
 * method of DOPRI5 and scipy's RK45). Numerics only: no physics, no FMI.
 */
#ifndef CARTPENDULUM_DOPRI5_H
#define CARTPENDULUM_DOPRI5_H

#include <stddef.h>

#define DOPRI5_MAX_DIM 8

/* dx = f(x); the system is autonomous over one call (inputs held constant). */
typedef void (*Dopri5Rhs)(void *context, const double *x, double *dx);

typedef enum {
    DOPRI5_OK = 0,
    DOPRI5_NONFINITE_DERIVATIVE,   /* f is not finite at an accepted state: bad_index names it */
    DOPRI5_STEP_SIZE_UNDERFLOW,    /* the error test failed down to a negligible step; bad_index
                                      >= 0 if the trial states were non-finite (see trial_state) */
    DOPRI5_TOO_MANY_STEPS,         /* max_steps steps (accepted + rejected) did not reach t_end */
    DOPRI5_BAD_ARGUMENT
} Dopri5Status;

typedef struct {
    double time;      /* time reached (t_end on success, last accepted time on failure) */
    int bad_index;    /* component that failed, or -1 */
    long steps;       /* accepted steps */
    long rejected;    /* rejected steps */
    /* on DOPRI5_STEP_SIZE_UNDERFLOW after non-finite trials: the last non-finite trial state */
    double trial_state[DOPRI5_MAX_DIM];
} Dopri5Report;

/*
 * Integrate x (dimension n <= DOPRI5_MAX_DIM) in place from t_start to t_end > t_start
 * with the per-component error weight tolerance * (1 + max(|x_old|, |x_new|)), i.e.
 * relative and absolute tolerance both equal to tolerance. *step_size carries the
 * step-size proposal between calls (pass <= 0 to let the integrator choose); the
 * last step is shortened to hit t_end exactly. On failure x holds the last accepted
 * state. At most max_steps steps (accepted and rejected) are tried, so that
 * extremely fast dynamics cannot hang the caller.
 */
Dopri5Status dopri5_integrate(Dopri5Rhs rhs, void *context, int n, double *x,
                              double t_start, double t_end, double tolerance, long max_steps,
                              double *step_size, Dopri5Report *report);

#endif /* CARTPENDULUM_DOPRI5_H */
