/* The compiled closed loop's kernel: one block of rows per call.
 *
 * cosim/loop/compiled.py drives it and documents what it computes; this file declares
 * the records it takes, each built once per run on the Python side (ctypes mirrors in
 * cosim/loop/kernel.py, checked field by field against cosim_loop_layout). Every
 * function of the plant and of the controller is called by address: the FMU's
 * set-real, doStep and get-real (FMI 2 or FMI 3), the Model Exchange step of
 * cosim/fmi/csrc/me_step.c in place of doStep, the controller core's step
 * (controller/csrc). Which plant step runs is fixed by the plant record (me_advance
 * NULL in Co-Simulation), so the loop itself has no CS/ME branch.
 */
#ifndef COSIM_LOOP_KERNEL_H
#define COSIM_LOOP_KERNEL_H

#include <stdint.h>

#include "../../fmi/csrc/fmi_calls.h"
#include "../../fmi/csrc/me_step.h"

/* Stop codes (0: the block is done). */
enum {
    COSIM_STOP_NONE = 0,
    COSIM_STOP_NON_FINITE = 1,  /* u_tilde + F + tau not finite at the row's time; row not recorded */
    COSIM_STOP_SET_INPUTS = 2,  /* set-real status > 0; row not recorded */
    COSIM_STOP_DO_STEP = 3,     /* doStep status > 0, or a terminate request; row recorded */
    COSIM_STOP_TERMINATE = 4,   /* reserved */
    COSIM_STOP_GET_OUTPUTS = 5, /* get-real status > 0 or outputs that may be non-finite; row recorded */
    COSIM_STOP_OVERRUN = 6      /* a real-time overrun with fail_on_overrun; row recorded, its step not done */
};

/* The progress cell's slots the kernel writes each row into (the runner's shared cell). */
enum { COSIM_PROGRESS_BEAT = 0, COSIM_PROGRESS_STEP = 1, COSIM_PROGRESS_TIME = 2, COSIM_PROGRESS_STAGE = 3 };

/* Columns of a row before the controller's signals (cosim.loop.columns.BASE_COLUMNS). */
#define COSIM_BASE_COLUMNS 19

/* The plant: its FMU calls and buffers (cosim.fmi.native.NativeStepInterface). */
typedef struct cosim_plant {
    int32_t fmi_version; /* 2 or 3 */
    int32_t n_inputs;
    int32_t n_outputs;
    int32_t input_identity;  /* inputs copied without conversion */
    int32_t output_identity; /* outputs copied without conversion */
    void *instance;
    cosim_function set_real; /* fmi2SetReal / fmi3SetFloat64 */
    cosim_function get_real; /* fmi2GetReal / fmi3GetFloat64 */
    cosim_function do_step;  /* fmi2DoStep / fmi3DoStep; NULL in Model Exchange */
    const uint32_t *input_vrs;
    const uint32_t *output_vrs;
    double *inputs_fmu;
    double *outputs_fmu;
    const int64_t *input_order; /* the master input (u_tilde, F, tau) each plant input takes */
    const double *input_offset;
    const double *input_inv_scale;
    const double *output_scale;
    const double *output_offset;
    double *time_cell; /* the plant time while the loop runs */
    bool *event_needed; /* FMI 3 doStep outputs, which the plant reads afterwards */
    bool *terminate;
    bool *early_return;
    double *last_time;
    cosim_me_advance_fn me_advance; /* the Model Exchange step; NULL in Co-Simulation */
    const cosim_me_step *me;
} cosim_plant;

/* A controller step: u_k from e_k and r_k; its signals written to sig (controller/csrc). */
typedef double (*cosim_controller_step)(const double *par, double *state, const double *e, double r, double *sig);

/* The controller: its step and arrays, and which signal each controller column of a row
 * holds (cosim.loop.columns: the standard columns, then its extra signals). An open-loop
 * input has no step: its u(t_k) on the grid is u_values (n_steps + 1), step is NULL. */
typedef struct cosim_controller {
    cosim_controller_step step;
    const double *par;
    double *state;
    double *sig;
    const int32_t *column_signals; /* per controller column: its index in sig, or -1 for NaN */
    int32_t n_columns;             /* controller columns of a row */
    const double *u_values;        /* the open-loop input u(t_k), or NULL for a closed-loop step */
    int32_t hold;                  /* 1: jacobi coupling, the loop goes on with u and sig of t_(k-1) */
    int32_t n_signals;             /* entries of sig */
    double *held;                  /* hold: 2 (1 + n_signals): the last step's u, sig; then the row's */
} cosim_controller;

/* The hardware chain between controller and plant (cosim.loop.hardware.HardwareChain):
 * its settings and its per-run state (delay lines, last force), carried across blocks.
 * The sensor noise is drawn by numpy and handed over with each block (block->noise). */
typedef struct cosim_hardware {
    int32_t sensors_on;        /* the controller sees measurements; 4 columns d_meas .. */
    int32_t actuator_on;       /* delay, saturation, rate limit; 2 columns u_delayed, u_demand */
    int32_t noisy;             /* noise added (any sd > 0) */
    int32_t quantised;         /* any resolution > 0 */
    int32_t delay_steps;       /* sensor delay (steps) */
    int32_t computation_delay; /* command delay (steps) */
    int32_t delay_head;        /* the oldest measurement in delay_line */
    int32_t command_head;      /* the oldest command in command_line */
    double resolution[4];      /* per output; 0: exact */
    double measured[4];        /* the measurement the controller got at the last row */
    double u_max;              /* N; inf: none */
    double rate_step;          /* N per step (rate_max h); inf: none */
    double last_force;         /* the force of the last row (N), 0 before t0 */
    double *delay_line;        /* delay_steps x 4: measurements waiting */
    double *command_line;      /* computation_delay: commands waiting */
} cosim_hardware;

/* Real-time pacing (cosim.loop.pacing.RealtimePacer): each row, once its inputs are set,
 * waits for its absolute deadline t_wall0 + k period on the monotonic clock. */
typedef struct cosim_pacing {
    double period;           /* wall seconds per step: h / factor */
    double spin;             /* seconds before a deadline at which sleeping gives way to spinning */
    int32_t fail_on_overrun; /* 1: stop at the first overrun (COSIM_STOP_OVERRUN) */
    int32_t started;         /* t_wall0 set (at row 0) */
    double t_wall0;          /* the monotonic clock at row 0 (s) */
    double t_wall_last;      /* the clock after the last row's wait (s) */
    int64_t overruns;        /* rows k > 0 that arrived after their deadline */
    int64_t first_overrun;   /* k of the first of them, -1 before */
} cosim_pacing;

/* The blocks' values on the run's grid t_k = t0 + k h (made before the loop). */
typedef struct cosim_signals {
    double t0;
    double h;
    int64_t n_steps;
    const double *z_ref;       /* (n_steps + 1) x 4, row-major */
    const double *r_values;    /* n_steps + 1 */
    const double *fault_terms; /* bias and sinusoids of the actuator fault at t_k */
    double fault_gains[5];     /* on u (effectiveness - 1), then on e_d, e_theta, e_d_dot, e_theta_dot */
    double disturbance[11];    /* active, random, m11, m12, m21, m22, a1, a2, c1, c2, gain */
    cosim_hardware *hardware;  /* NULL: ideal actuator and sensors */
    cosim_pacing *pacing;      /* NULL: as fast as it goes */
} cosim_signals;

/* One call's block: its rows, where to put them and the progress cell. */
typedef struct cosim_block {
    int64_t k_start;
    int64_t n_rows;
    int32_t step_first;  /* first the plant step from row k_start - 1 (its inputs are set) */
    int32_t n_columns;   /* columns of a row in rows */
    const double *rand;  /* the disturbance draws of rows k_start .. k_start + n_rows - 1 */
    double *y;           /* the plant outputs at row k_start (SI, master order); updated */
    double *rows;        /* n_rows x n_columns, row-major */
    double *stop_values; /* 6: what a stop leaves for the Python side to report */
    int64_t *progress_ints;
    double *progress_times;
    int64_t progress_stage;
    int64_t rows_done; /* out: rows written */
    int32_t status;    /* out: the FMU status of the call that stopped the block */
    const double *noise; /* hardware: the sensor noise of rows k_start .. (n_rows x 4; row 0's unused) */
    double *lateness;    /* pacing: each row's arrival after its deadline (s, 0 on time), n_rows */
} cosim_block;

/* Fill rows with rows k_start .. k_start + m - 1 and return the stop code; m in
 * block->rows_done. A block that ends before the run does leaves the step from its last
 * row (its inputs set) to the next call, which makes it first (step_first). A stop at
 * set-inputs leaves its row complete at rows[m] but not counted. Each recorded row k at
 * t is written to the progress cell before the step from it (beat += 1, k, stage; t). */
COSIM_EXPORT int32_t cosim_run_block(const cosim_plant *plant, const cosim_controller *controller,
                                     const cosim_signals *signals, cosim_block *block);

/* The layout of the records for the ctypes mirror's test: record r (0 plant, 1
 * controller, 2 signals, 3 block, 4 hardware, 5 pacing); its size for i < 0, else the offset of its field i
 * in declaration order (-1 past the last). */
COSIM_EXPORT int64_t cosim_loop_layout(int64_t record, int64_t i);

#endif
