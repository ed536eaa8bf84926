/* See controller_step.h. */
#include "controller_step.h"

#include <math.h>
#include <stddef.h>

#define FMI2_WARNING 1

double cosim_fmu_controller_step(const double *par, double *state, const double *e, double r, double *sig)
{
    (void)r; /* a controller FMU carries its own reference input */
    const cosim_fmu_controller *c = (const cosim_fmu_controller *)(const void *)par;
    if (state[1] != 0.0) {
        return NAN; /* failed before: the FMU is not called again */
    }
    int64_t k = (int64_t)state[0];
    double t = c->t0 + (double)k * c->h;
    const double *z = c->z_ref + 4 * k;
    for (int i = 0; i < 4; i++) {
        double y = e[i] + z[i];
        c->inputs[i] = (y - c->input_offset[i]) / c->input_scale[i];
    }
    int status = ((cosim_fmi2_reals)c->set_real)(c->instance, c->input_vrs, 4, c->inputs);
    int call = COSIM_FMU_CONTROLLER_SET_REAL;
    if (status <= FMI2_WARNING) {
        status = ((cosim_fmi2_reals)c->get_real)(c->instance, c->output_vrs, (size_t)c->n_outputs, c->outputs);
        call = COSIM_FMU_CONTROLLER_GET_REAL;
    }
    if (status <= FMI2_WARNING) {
        status = ((cosim_fmi2_do_step)c->do_step)(c->instance, t, c->h, 1);
        call = COSIM_FMU_CONTROLLER_DO_STEP;
    }
    if (status > FMI2_WARNING) {
        state[1] = (double)status;
        state[2] = (double)call;
        return NAN;
    }
    state[0] = (double)(k + 1);
    double u = NAN;
    int32_t j = 0;
    for (int32_t i = 0; i < c->n_outputs; i++) {
        double value = c->output_scale[i] * c->outputs[i] + c->output_offset[i];
        if (i == c->u_index) {
            u = value;
        } else {
            sig[j++] = value;
        }
    }
    return u;
}

int64_t cosim_fmu_controller_layout(int64_t i)
{
    static const size_t offsets[] = {
        offsetof(cosim_fmu_controller, instance),      offsetof(cosim_fmu_controller, set_real),
        offsetof(cosim_fmu_controller, get_real),      offsetof(cosim_fmu_controller, do_step),
        offsetof(cosim_fmu_controller, input_vrs),     offsetof(cosim_fmu_controller, output_vrs),
        offsetof(cosim_fmu_controller, input_scale),   offsetof(cosim_fmu_controller, input_offset),
        offsetof(cosim_fmu_controller, output_scale),  offsetof(cosim_fmu_controller, output_offset),
        offsetof(cosim_fmu_controller, inputs),        offsetof(cosim_fmu_controller, outputs),
        offsetof(cosim_fmu_controller, z_ref),         offsetof(cosim_fmu_controller, t0),
        offsetof(cosim_fmu_controller, h),             offsetof(cosim_fmu_controller, n_outputs),
        offsetof(cosim_fmu_controller, u_index),
    };
    int64_t count = (int64_t)(sizeof offsets / sizeof offsets[0]);
    if (i < 0) {
        return (int64_t)sizeof(cosim_fmu_controller);
    }
    return i < count ? (int64_t)offsets[i] : -1;
}
