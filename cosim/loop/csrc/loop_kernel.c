/* The compiled closed loop's kernel: see loop_kernel.h. The arithmetic is the Python
 * loop's (cosim/loop/master.py, cosim/loop/hardware.py) in the same order, compiled with
 * -ffp-contract=off. */
#if !defined(_WIN32)
#define _POSIX_C_SOURCE 200809L /* clock_gettime, clock_nanosleep under -std=c99 */
#endif
#include "loop_kernel.h"

#include <math.h>
#include <stddef.h>
#if defined(_WIN32)
#include <windows.h>
#else
#include <time.h>
#endif

/* The plant step from t over h (doStep, or the Model Exchange step), then its outputs
 * read into y at t + h; COSIM_STOP_NONE when all is well, the FMU status in *status. */
static int32_t plant_step(const cosim_plant *plant, double t, double h, double *y, int32_t *status)
{
    *status = COSIM_FMI_OK;
    if (plant->me_advance == NULL) {
        if (plant->fmi_version == 2) {
            *status = ((cosim_fmi2_do_step)plant->do_step)(plant->instance, t, h, 1);
        } else {
            *status = ((cosim_fmi3_do_step)plant->do_step)(plant->instance, t, h, true, plant->event_needed,
                                                            plant->terminate, plant->early_return, plant->last_time);
        }
        if (*status != COSIM_FMI_OK || (plant->fmi_version == 3 && *plant->terminate)) {
            return COSIM_STOP_DO_STEP;
        }
    } else if (plant->me_advance(plant->me, t, h) != 0) { /* handed back to the integrator already */
        return COSIM_STOP_DO_STEP;
    }
    plant->time_cell[0] = t + h; /* FmuPlant.do_step: the plant time is t + h while it reads the outputs */
    size_t n_out = (size_t)plant->n_outputs;
    if (plant->fmi_version == 2) {
        *status = ((cosim_fmi2_reals)plant->get_real)(plant->instance, plant->output_vrs, n_out, plant->outputs_fmu);
    } else {
        *status = ((cosim_fmi3_float64s)plant->get_real)(plant->instance, plant->output_vrs, n_out,
                                                          plant->outputs_fmu, n_out);
    }
    if (*status != COSIM_FMI_OK) {
        return COSIM_STOP_GET_OUTPUTS;
    }
    for (int j = 0; j < 4; j++) {
        y[j] = plant->output_identity ? plant->outputs_fmu[j]
                                      : plant->outputs_fmu[j] * plant->output_scale[j] + plant->output_offset[j];
    }
    if (!(isfinite(y[0]) && isfinite(y[1]) && isfinite(y[2]) && isfinite(y[3]) &&
          isfinite(y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3]))) {
        return COSIM_STOP_GET_OUTPUTS; /* the plant's own check decides (it also lists the culprits) */
    }
    return COSIM_STOP_NONE;
}

/* The disturbance forces at t from the outputs y (cosim.loop.blocks.DisturbanceGenerator). */
static void disturbance(const double *dist, double rand, double t, const double *y, double *f_dist, double *tau_dist)
{
    if (dist[0] == 0.0) {
        *f_dist = 0.0;
        *tau_dist = 0.0;
        return;
    }
    double scale = dist[1] != 0.0 ? dist[10] * rand : 1.0;
    double dd1 = scale * dist[6] * sin(dist[8] * y[0] * t);
    double dd2 = scale * dist[7] * cos(dist[9] * y[1] * t);
    *f_dist = -(dist[2] * dd1 + dist[3] * dd2);
    *tau_dist = -(dist[4] * dd1 + dist[5] * dd2);
}

/* The monotonic clock (s): time.perf_counter's on Linux, so a deadline means the same on both loops. */
static double monotonic_now(void)
{
#if defined(_WIN32)
    LARGE_INTEGER count, frequency;
    QueryPerformanceCounter(&count);
    QueryPerformanceFrequency(&frequency);
    return (double)count.QuadPart / (double)frequency.QuadPart;
#else
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
#endif
}

/* Sleep to `spin` before the absolute time `deadline` (s, monotonic clock), then spin to it. */
static void wait_until(double deadline, double spin)
{
    double sleep_to = deadline - spin;
#if defined(_WIN32)
    double remaining = sleep_to - monotonic_now();
    if (remaining > 0.0) {
        Sleep((DWORD)(remaining * 1e3));
    }
#else
    if (sleep_to > monotonic_now()) {
        struct timespec wake;
        wake.tv_sec = (time_t)floor(sleep_to);
        wake.tv_nsec = (long)((sleep_to - floor(sleep_to)) * 1e9);
        if (wake.tv_nsec > 999999999L) {
            wake.tv_nsec = 999999999L;
        }
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, NULL) != 0) {
            /* interrupted by a signal: sleep on to the same absolute time */
        }
    }
#endif
    while (monotonic_now() < deadline) {
        /* spin: a sleep wakes late by up to a scheduler tick */
    }
}

/* Row k has arrived (its inputs set): its lateness into *late, then wait for its deadline.
 * Returns 1 for an overrun (k > 0 and late), 0 otherwise (RealtimePacer.on_step). */
static int pace(cosim_pacing *pacing, int64_t k, double *late)
{
    double now = monotonic_now();
    if (!pacing->started) {
        pacing->t_wall0 = now - (double)k * pacing->period;
        pacing->started = 1;
    }
    double deadline = pacing->t_wall0 + (double)k * pacing->period;
    int overrun = 0;
    if (now - deadline > 0.0) {
        *late = now - deadline;
        if (k > 0) {
            overrun = 1;
            pacing->overruns += 1;
            if (pacing->first_overrun < 0) {
                pacing->first_overrun = k;
            }
        }
    } else {
        *late = 0.0;
        wait_until(deadline, pacing->spin);
    }
    pacing->t_wall_last = monotonic_now();
    return overrun;
}

/* The measurement of the true outputs y at a row after the first (HardwareChain.measure):
 * noise added, quantised, delayed; written to hw->measured. */
static void measure(cosim_hardware *hw, const double *y, const double *noise)
{
    double m[4];
    for (int j = 0; j < 4; j++) {
        m[j] = hw->noisy ? y[j] + noise[j] : y[j];
        if (hw->quantised && hw->resolution[j] > 0.0) {
            m[j] = nearbyint(m[j] / hw->resolution[j]) * hw->resolution[j]; /* numpy's round: half to even */
        }
    }
    if (hw->delay_steps == 0) {
        for (int j = 0; j < 4; j++) {
            hw->measured[j] = m[j];
        }
        return;
    }
    double *oldest = hw->delay_line + 4 * hw->delay_head;
    for (int j = 0; j < 4; j++) {
        hw->measured[j] = oldest[j];
        oldest[j] = m[j];
    }
    hw->delay_head = (hw->delay_head + 1) % hw->delay_steps;
}

/* The command reaching the actuator now, u_(k - c) (0 before the first); u_k recorded. */
static double delayed_command(cosim_hardware *hw, double u)
{
    if (hw->computation_delay == 0) {
        return u;
    }
    double out = hw->command_line[hw->command_head];
    hw->command_line[hw->command_head] = u;
    hw->command_head = (hw->command_head + 1) % hw->computation_delay;
    return out;
}

/* The force the actuator makes for `demand` (N): saturated, then rate limited (HardwareChain.limit,
 * with Python's min and max: the first argument unless the other is strictly beyond it). */
static double limit(cosim_hardware *hw, double demand)
{
    double low = -hw->u_max;
    double target = low > demand ? low : demand;
    target = hw->u_max < target ? hw->u_max : target;
    double last = hw->last_force;
    double change = target - last;
    double force = fabs(change) <= hw->rate_step ? target : last + copysign(hw->rate_step, change);
    hw->last_force = force;
    return force;
}

/* Set the plant's inputs from the master's (u_tilde, F, tau); the FMU status. */
static int set_inputs(const cosim_plant *plant, const double *applied)
{
    for (int32_t j = 0; j < plant->n_inputs; j++) {
        double value = applied[plant->input_order[j]];
        plant->inputs_fmu[j] =
            plant->input_identity ? value : (value - plant->input_offset[j]) * plant->input_inv_scale[j];
    }
    size_t n_in = (size_t)plant->n_inputs;
    if (plant->fmi_version == 2) {
        return ((cosim_fmi2_reals)plant->set_real)(plant->instance, plant->input_vrs, n_in, plant->inputs_fmu);
    }
    return ((cosim_fmi3_float64s)plant->set_real)(plant->instance, plant->input_vrs, n_in, plant->inputs_fmu, n_in);
}

int32_t cosim_run_block(const cosim_plant *plant, const cosim_controller *controller, const cosim_signals *signals,
                        cosim_block *block)
{
    const double t0 = signals->t0;
    const double h = signals->h;
    const double *g = signals->fault_gains;
    double *y = block->y;
    double e[4];
    double e_meas[4];
    double applied[3];
    int32_t status = COSIM_FMI_OK;
    block->rows_done = 0;
    block->status = COSIM_FMI_OK;
    if (block->step_first) {
        int32_t code = plant_step(plant, t0 + (double)(block->k_start - 1) * h, h, y, &status);
        if (code != COSIM_STOP_NONE) {
            block->status = status;
            return code;
        }
    }
    cosim_hardware *hw = signals->hardware;
    cosim_pacing *pacing = signals->pacing;
    const int sensors_on = hw != NULL && hw->sensors_on;
    const int actuator_on = hw != NULL && hw->actuator_on;
    for (int64_t i = 0; i < block->n_rows; i++) {
        int64_t k = block->k_start + i;
        double t = t0 + (double)k * h;
        const double *z = signals->z_ref + 4 * k;
        for (int j = 0; j < 4; j++) {
            e[j] = y[j] - z[j];
        }
        double r = signals->r_values[k];
        const double *e_controller = e;
        if (sensors_on) {
            if (k > 0) { /* row 0's measurement is the one the controller was reset with */
                measure(hw, y, block->noise + 4 * i);
            }
            for (int j = 0; j < 4; j++) {
                e_meas[j] = hw->measured[j] - z[j];
            }
            e_controller = e_meas;
        }
        double u = controller->u_values != NULL
                       ? controller->u_values[k]
                       : controller->step(controller->par, controller->state, e_controller, r, controller->sig);
        const double *sig_row = controller->sig;
        if (controller->hold) {
            /* jacobi (cosim/loop/coupling.py): this row goes on with what the controller gave at
             * t_(k-1), kept in pending since; at k = 0 with its own values */
            int32_t n = controller->n_signals;
            double *pending = controller->held;
            double *now = controller->held + 1 + n;
            if (k == 0) {
                pending[0] = u;
                for (int32_t j = 0; j < n; j++) {
                    pending[1 + j] = controller->sig[j];
                }
            }
            now[0] = pending[0];
            pending[0] = u;
            for (int32_t j = 0; j < n; j++) {
                now[1 + j] = pending[1 + j];
                pending[1 + j] = controller->sig[j];
            }
            u = now[0];
            sig_row = now + 1;
        }
        /* the master-side blocks act on the value the plant receives, in either coupling */
        double u_applied = actuator_on ? delayed_command(hw, u) : u; /* what reaches the actuator */
        double xi = g[0] * u_applied + signals->fault_terms[k] + g[1] * e[0] + g[2] * e[1] + g[3] * e[2] +
                    g[4] * e[3];
        double f_dist;
        double tau_dist;
        disturbance(signals->disturbance, block->rand[i], t, y, &f_dist, &tau_dist);
        double u_tilde = u_applied + xi; /* the demand, with the hardware on */
        double demand = u_tilde;
        if (actuator_on && isfinite(demand)) { /* a non-finite demand is named below, not limited */
            u_tilde = limit(hw, demand);
        }
        if (!isfinite(u_tilde + f_dist + tau_dist)) {
            double *stop = block->stop_values;
            stop[0] = t;
            stop[1] = u;
            stop[2] = xi;
            stop[3] = u_tilde;
            stop[4] = f_dist;
            stop[5] = tau_dist;
            block->rows_done = i;
            return COSIM_STOP_NON_FINITE;
        }
        double *row = block->rows + i * block->n_columns;
        row[0] = t;
        for (int j = 0; j < 4; j++) {
            row[1 + j] = y[j];
            row[5 + j] = z[j];
            row[9 + j] = e[j];
        }
        row[13] = r;
        row[14] = u;
        row[15] = xi;
        row[16] = u_tilde;
        row[17] = f_dist;
        row[18] = tau_dist;
        for (int32_t j = 0; j < controller->n_columns; j++) {
            int32_t signal = controller->column_signals[j];
            row[COSIM_BASE_COLUMNS + j] = signal >= 0 ? sig_row[signal] : NAN;
        }
        if (hw != NULL) { /* the hardware's columns come last */
            double *hw_row = row + COSIM_BASE_COLUMNS + controller->n_columns;
            if (sensors_on) {
                for (int j = 0; j < 4; j++) {
                    *hw_row++ = hw->measured[j];
                }
            }
            if (actuator_on) {
                *hw_row++ = u_applied;
                *hw_row = demand;
            }
        }
        block->progress_ints[COSIM_PROGRESS_BEAT] += 1;
        block->progress_ints[COSIM_PROGRESS_STEP] = k;
        block->progress_times[COSIM_PROGRESS_TIME] = t;
        block->progress_ints[COSIM_PROGRESS_STAGE] = block->progress_stage;
        if (k == signals->n_steps) {
            block->rows_done = i + 1;
            if (pacing != NULL && pace(pacing, k, block->lateness + i) && pacing->fail_on_overrun) {
                return COSIM_STOP_OVERRUN;
            }
            return COSIM_STOP_NONE;
        }
        applied[0] = u_tilde;
        applied[1] = f_dist;
        applied[2] = tau_dist;
        status = set_inputs(plant, applied);
        if (status != COSIM_FMI_OK) {
            double *stop = block->stop_values;
            stop[0] = t;
            stop[1] = u_tilde;
            stop[2] = f_dist;
            stop[3] = tau_dist;
            block->rows_done = i;
            block->status = status;
            return COSIM_STOP_SET_INPUTS;
        }
        if (pacing != NULL && pace(pacing, k, block->lateness + i) && pacing->fail_on_overrun) {
            block->rows_done = i + 1; /* recorded, its inputs set; the step from it not done */
            return COSIM_STOP_OVERRUN;
        }
        if (i == block->n_rows - 1) {
            /* the step from the block's last row begins the next call (step_first), so the
             * observers have its rows before the FMU is stepped from them: a crash in that
             * step loses no row that the Python loop would have kept */
            block->rows_done = i + 1;
            return COSIM_STOP_NONE;
        }
        int32_t code = plant_step(plant, t, h, y, &status);
        if (code != COSIM_STOP_NONE) {
            block->rows_done = i + 1;
            block->status = status;
            return code;
        }
    }
    block->rows_done = block->n_rows;
    return COSIM_STOP_NONE;
}

#define FIELD(type, name) offsetof(type, name)

int64_t cosim_loop_layout(int64_t record, int64_t i)
{
    static const size_t plant[] = {
        FIELD(cosim_plant, fmi_version),    FIELD(cosim_plant, n_inputs),        FIELD(cosim_plant, n_outputs),
        FIELD(cosim_plant, input_identity), FIELD(cosim_plant, output_identity), FIELD(cosim_plant, instance),
        FIELD(cosim_plant, set_real),       FIELD(cosim_plant, get_real),        FIELD(cosim_plant, do_step),
        FIELD(cosim_plant, input_vrs),      FIELD(cosim_plant, output_vrs),      FIELD(cosim_plant, inputs_fmu),
        FIELD(cosim_plant, outputs_fmu),    FIELD(cosim_plant, input_order),     FIELD(cosim_plant, input_offset),
        FIELD(cosim_plant, input_inv_scale), FIELD(cosim_plant, output_scale),   FIELD(cosim_plant, output_offset),
        FIELD(cosim_plant, time_cell),      FIELD(cosim_plant, event_needed),    FIELD(cosim_plant, terminate),
        FIELD(cosim_plant, early_return),   FIELD(cosim_plant, last_time),       FIELD(cosim_plant, me_advance),
        FIELD(cosim_plant, me),
    };
    static const size_t controller[] = {
        FIELD(cosim_controller, step),  FIELD(cosim_controller, par),       FIELD(cosim_controller, state),
        FIELD(cosim_controller, sig),   FIELD(cosim_controller, column_signals), FIELD(cosim_controller, n_columns),
        FIELD(cosim_controller, u_values), FIELD(cosim_controller, hold),     FIELD(cosim_controller, n_signals),
        FIELD(cosim_controller, held),
    };
    static const size_t signals[] = {
        FIELD(cosim_signals, t0),          FIELD(cosim_signals, h),           FIELD(cosim_signals, n_steps),
        FIELD(cosim_signals, z_ref),       FIELD(cosim_signals, r_values),    FIELD(cosim_signals, fault_terms),
        FIELD(cosim_signals, fault_gains), FIELD(cosim_signals, disturbance), FIELD(cosim_signals, hardware),
        FIELD(cosim_signals, pacing),
    };
    static const size_t block[] = {
        FIELD(cosim_block, k_start),       FIELD(cosim_block, n_rows),         FIELD(cosim_block, step_first),
        FIELD(cosim_block, n_columns),     FIELD(cosim_block, rand),           FIELD(cosim_block, y),
        FIELD(cosim_block, rows),          FIELD(cosim_block, stop_values),    FIELD(cosim_block, progress_ints),
        FIELD(cosim_block, progress_times), FIELD(cosim_block, progress_stage), FIELD(cosim_block, rows_done),
        FIELD(cosim_block, status),        FIELD(cosim_block, noise),          FIELD(cosim_block, lateness),
    };
    static const size_t hardware[] = {
        FIELD(cosim_hardware, sensors_on),   FIELD(cosim_hardware, actuator_on),       FIELD(cosim_hardware, noisy),
        FIELD(cosim_hardware, quantised),    FIELD(cosim_hardware, delay_steps),       FIELD(cosim_hardware, computation_delay),
        FIELD(cosim_hardware, delay_head),   FIELD(cosim_hardware, command_head),      FIELD(cosim_hardware, resolution),
        FIELD(cosim_hardware, measured),     FIELD(cosim_hardware, u_max),             FIELD(cosim_hardware, rate_step),
        FIELD(cosim_hardware, last_force),   FIELD(cosim_hardware, delay_line),        FIELD(cosim_hardware, command_line),
    };
    static const size_t pacing[] = {
        FIELD(cosim_pacing, period),  FIELD(cosim_pacing, spin),        FIELD(cosim_pacing, fail_on_overrun),
        FIELD(cosim_pacing, started), FIELD(cosim_pacing, t_wall0),     FIELD(cosim_pacing, t_wall_last),
        FIELD(cosim_pacing, overruns), FIELD(cosim_pacing, first_overrun),
    };
    static const size_t sizes[] = {sizeof(cosim_plant), sizeof(cosim_controller), sizeof(cosim_signals),
                                   sizeof(cosim_block), sizeof(cosim_hardware), sizeof(cosim_pacing)};
    const size_t *fields[] = {plant, controller, signals, block, hardware, pacing};
    const int64_t counts[] = {(int64_t)(sizeof plant / sizeof plant[0]), (int64_t)(sizeof controller / sizeof controller[0]),
                              (int64_t)(sizeof signals / sizeof signals[0]), (int64_t)(sizeof block / sizeof block[0]),
                              (int64_t)(sizeof hardware / sizeof hardware[0]), (int64_t)(sizeof pacing / sizeof pacing[0])};
    if (record < 0 || record > 5) {
        return -1;
    }
    if (i < 0) {
        return (int64_t)sizes[record];
    }
    return i < counts[record] ? (int64_t)fields[record][i] : -1;
}
