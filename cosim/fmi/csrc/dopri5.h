/* The arithmetic of one Dormand-Prince 5(4) step, shared by both Model Exchange integrators.
 *
 * The Python integrator (cosim.fmi.me_integrator, its FMU calls through ctypes) calls
 * these functions through ctypes; the compiled step (me_step.c) calls them directly. So
 * the two paths compute the same stage states, error norm and step-size control with the
 * same machine code, and agree to the last bit when the FMU answers alike.
 *
 * Tableau: Dormand & Prince 1980; Hairer, Norsett, Wanner I, II.5 (local extrapolation,
 * FSAL: stage 6 is evaluated at the 5th-order solution). K is 7 x n, row-major.
 */
#ifndef COSIM_DOPRI5_H
#define COSIM_DOPRI5_H

#include <stdint.h>

#include "fmi_calls.h"

/* Nodes c_i of the 7 stages. */
extern const double cosim_dp_c[7];

/* The nodes c_0 .. c_6 into out (7), for the Python integrator's stage times. */
COSIM_EXPORT void cosim_dp_nodes(double *out);

COSIM_EXPORT void cosim_dp_stage_state(int64_t i, const double *K, int64_t n, double hs, const double *x, double *xs);
COSIM_EXPORT double cosim_dp_error_norm(const double *K, int64_t n, double hs, const double *x, const double *xs,
                                        const double *atol, double rtol);
COSIM_EXPORT double cosim_dp_step_factor(double norm);
COSIM_EXPORT int64_t cosim_dp_trial_step(double t, double stop, double step, double *hs);
COSIM_EXPORT double cosim_dp_next_step(double step, double hs, int64_t last, double factor, int64_t accepted);
COSIM_EXPORT int64_t cosim_dp_step_collapsed(double step, double t);

#endif
