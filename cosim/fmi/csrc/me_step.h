/* The Model Exchange step of the compiled loop: Dormand-Prince 5(4) over the FMU's calls.
 *
 * cosim_me_advance is DormandPrinceIntegrator.advance (cosim/fmi/me_integrator.py) in C,
 * line by line: the same trial steps, acceptance test and step-size control
 * (dopri5.c, which the Python integrator calls too), the same FMU calls in the same
 * order (SetTime, SetContinuousStates, GetDerivatives per stage, CompletedIntegratorStep
 * per accepted step), on the integrator's own buffers.
 *
 * Whatever the Python integrator does besides the plain step goes back to it at that
 * very point, through the hand-back callback (a ctypes callback into
 * DormandPrinceIntegrator.handle_compiled_stop): a status other than OK, enterEventMode
 * or terminateSimulation from CompletedIntegratorStep, a time event reached, a
 * non-finite error norm, a step-size collapse, a step that does not start where the
 * integrator stands. The callback returns 0 when the step goes on (a warning counted,
 * an event handled) and 1 when it raised; the step then returns 1.
 */
#ifndef COSIM_ME_STEP_H
#define COSIM_ME_STEP_H

#include <stdint.h>

#include "fmi_calls.h"

/* What the hand-back callback is told (HAND_BACK_* in cosim/fmi/me_integrator.py). */
enum {
    COSIM_HAND_BACK_DERIVATIVES_STATUS = 1,
    COSIM_HAND_BACK_COMPLETED_STEP = 2, /* status, +8 enterEventMode, +16 terminateSimulation */
    COSIM_HAND_BACK_TIME_EVENT = 3,
    COSIM_HAND_BACK_NON_FINITE = 4,   /* aux: the step size */
    COSIM_HAND_BACK_STEP_COLLAPSE = 5, /* aux: the step size */
    COSIM_HAND_BACK_NOT_CONTIGUOUS = 6
};

/* The cells the step shares with the Python integrator. */
enum { COSIM_CELL_TIME = 0, COSIM_CELL_STEP = 1, COSIM_CELL_NEXT_EVENT = 2, COSIM_CELL_RTOL = 3 };

typedef int64_t (*cosim_hand_back)(int64_t what, int64_t status, double t, double aux);

/* One Model Exchange plant: its FMU calls and the integrator's buffers. */
typedef struct cosim_me_step {
    int32_t fmi_version; /* 2 or 3 */
    int32_t n_states;
    void *instance;
    cosim_function set_time;
    cosim_function set_states;
    cosim_function get_derivatives;
    cosim_function completed_step; /* NULL: not called (completedIntegratorStepNotNeeded) */
    void *enter_event;    /* the completed step's enterEventMode output (int for FMI 2, bool for FMI 3) */
    void *terminate;      /* its terminateSimulation output */
    cosim_hand_back hand_back;
    double *x;    /* the state at cells[CELL_TIME] */
    double *xs;   /* the stage state: the buffer the set-states call reads */
    double *K;    /* 7 x n stage derivatives, row i written by stage i */
    double *atol; /* absolute tolerance of each state */
    double *cells; /* time, carried step size (NaN: none), next time event (NaN: none), rtol */
} cosim_me_step;

/* Integrate from t to t + h (s) as the Python integrator does: 0 when done, 1 when a
 * hand-back raised (the loop then re-raises what it raised). */
COSIM_EXPORT int64_t cosim_me_advance(const cosim_me_step *me, double t, double h);

/* Type of cosim_me_advance, which the loop calls by address. */
typedef int64_t (*cosim_me_advance_fn)(const cosim_me_step *, double, double);

/* sizeof(cosim_me_step) and the offset of its field number i (in declaration order), for
 * the test that the ctypes mirror agrees; -1 past the last field. */
COSIM_EXPORT int64_t cosim_me_step_layout(int64_t i);

#endif
