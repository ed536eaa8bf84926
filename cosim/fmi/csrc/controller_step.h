/* A controller FMU (FMI 2.0 Co-Simulation) stepped by address from the compiled loop.
 *
 * cosim_fmu_controller_step has the controller core's step signature
 * (cosim_controller_step of cosim/loop/csrc/loop_kernel.h), so the kernel calls it as it
 * calls any controller: par is the cosim_fmu_controller record (built once per run by
 * cosim.fmi.fmu_controller.FmuController.native_step, mirrored in
 * cosim.fmi.compiled_step.FmuControllerRecord), state is {k, status, call}. Per row it
 * does what FmuController.step does, in the same floating-point order: y_k = e_k + z_r(t_k),
 * the inputs (y - offset) / scale, fmi2SetReal, fmi2GetReal of the outputs, then
 * fmi2DoStep(t_k, h); u and the signals scale * value + offset. A status above
 * fmi2Warning (as fmpy raises on) is kept in state and the step returns NaN from then
 * on, without calling the FMU again; FmuController.native_failure names it.
 */
#ifndef COSIM_CONTROLLER_STEP_H
#define COSIM_CONTROLLER_STEP_H

#include <stdint.h>

#include "fmi_calls.h"

typedef struct cosim_fmu_controller {
    void *instance;             /* the fmi2Component */
    cosim_function set_real;    /* fmi2SetReal */
    cosim_function get_real;    /* fmi2GetReal */
    cosim_function do_step;     /* fmi2DoStep */
    const uint32_t *input_vrs;  /* 4: d, theta, d_dot, theta_dot */
    const uint32_t *output_vrs; /* n_outputs: the mapping's outputs in order, u among them */
    const double *input_scale;  /* 4: SI = scale * fmu + offset */
    const double *input_offset;
    const double *output_scale; /* n_outputs */
    const double *output_offset;
    double *inputs;      /* 4: the FMU's input values of the row */
    double *outputs;     /* n_outputs: the FMU's output values of the row */
    const double *z_ref; /* (n_steps + 1) x 4: the reference the error was taken against */
    double t0;           /* s */
    double h;            /* s */
    int32_t n_outputs;
    int32_t u_index; /* u's place among the outputs */
} cosim_fmu_controller;

/* state[0] = k (the row), state[1] = the failed call's status (0: none), state[2] = which
 * call failed (1 set-real, 2 get-real, 3 doStep). */
enum { COSIM_FMU_CONTROLLER_SET_REAL = 1, COSIM_FMU_CONTROLLER_GET_REAL = 2, COSIM_FMU_CONTROLLER_DO_STEP = 3 };

COSIM_EXPORT double cosim_fmu_controller_step(const double *par, double *state, const double *e, double r,
                                              double *sig);
COSIM_EXPORT int64_t cosim_fmu_controller_layout(int64_t i);

#endif
