"""What the compiled Model Exchange step shares with the Python side, without numba.

The slots of its int64 parameter vector ``mp`` and float64 ``cells`` (filled by
:class:`cosim.fmi.native.NativeStepInterface`, read by :mod:`cosim.fmi.me_kernel`) and
the Dormand-Prince tableau (used by :mod:`cosim.fmi.dopri5` and the Python integrator's
stage times). Apart from the numba sources so that a run whose kernels come ahead-of-time
compiled (:mod:`controller.aot`) never imports numba.
"""

from __future__ import annotations

import numpy as np

from controller.aot import AotModule

# mp (int64 parameters) slots
MP_VERSION = 0  # 2 or 3
MP_INSTANCE = 1
MP_SET_TIME = 2
MP_SET_STATES = 3
MP_GET_DERIVATIVES = 4
MP_COMPLETED_STEP = 5  # 0: completedIntegratorStep is not called (not needed)
MP_ENTER_EVENT = 6  # the address of its enterEventMode output (fmi2Boolean or bool)
MP_TERMINATE = 7  # the address of its terminateSimulation output
MP_N_STATES = 8
MP_STAGE_STATES = 9  # the address of the stage-state buffer (xs) given to SetContinuousStates
MP_DERIVATIVES = 10  # the address of K (7 x n doubles, row i written by stage i)
MP_HAND_BACK = 11  # the address of the hand-back callback
MP_LENGTH = 12
# cells (float64) slots
CELL_TIME = 0  # the integrator's time
CELL_STEP = 1  # the step size carried over (NaN: none yet)
CELL_NEXT_EVENT = 2  # the next time event (NaN: none)
CELL_RTOL = 3

#: Nodes c_i of the 7 stages.
DP_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
#: Coefficients a_ij (row i, j < i; zero elsewhere); row 6 is b (5th order).
DP_A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1 / 5, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3 / 40, 9 / 40, 0.0, 0.0, 0.0, 0.0],
        [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0, 0.0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0, 0.0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0.0],
        [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
    ]
)
#: b (5th order, = the last row of DP_A) minus b_hat (4th order embedded), per stage.
DP_E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])

#: The Dormand-Prince helpers of :mod:`cosim.fmi.dopri5` compiled ahead of time
#: (:mod:`controller.aot`), which the Python integrator calls: the same machine code as
#: the compiled loop's Model Exchange step runs (it compiles the same source).
DOPRI5_KERNELS = AotModule(
    "cartpendulum_dopri5_kernels",
    table="cosim.fmi.dopri5",
    sources=("cosim.fmi.dopri5", "cosim.fmi.kernel_layout"),
    exports={
        "stage_state": ("none", ("i8", "f8[:,:]", "f8", "f8[:]", "f8[:]")),
        "error_norm": ("f8", ("f8[:,:]", "f8", "f8[:]", "f8[:]", "f8[:]", "f8")),
        "step_factor": ("f8", ("f8",)),
        "trial_step": ("(bool, f8)", ("f8", "f8", "f8")),
        "next_step": ("f8", ("f8", "f8", "bool", "f8", "bool")),
        "step_collapsed": ("bool", ("f8", "f8")),
    },
)
