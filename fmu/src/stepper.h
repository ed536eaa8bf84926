/*
 * Co-Simulation stepping of the CartPendulum model with the Dormand-Prince 5(4)
 * integrator, inputs held constant over the step. Shared by both FMI glues;
 * knows the model but no FMI types.
 */
#ifndef CARTPENDULUM_STEPPER_H
#define CARTPENDULUM_STEPPER_H

#include <stdbool.h>
#include <stddef.h>

#include "model.h"

/*
 * Advance model->x from time t by h > 0 with tolerance model->rk_tolerance.
 * *step_size carries the integrator's step proposal between calls (<= 0: choose).
 * Returns true on success; on failure writes a message naming the state and its
 * value into message, and model->x holds the last accepted state.
 */
bool stepper_advance(ModelData *model, double t, double h, double *step_size,
                     char *message, size_t message_size);

/*
 * Check that the state and its derivatives are finite; on failure write a message
 * naming the offending variable and value and return false.
 */
bool stepper_check_state(const ModelData *model, double t, char *message, size_t message_size);

#endif /* CARTPENDULUM_STEPPER_H */
