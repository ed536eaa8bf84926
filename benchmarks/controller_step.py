"""Median cost of one step of the proposed controller (estimator on) on the paper's gains.

Run: ``.venv/bin/python benchmarks/controller_step.py [--steps N] [--repeats R] [--core c|python]``.
``--core c`` (default) times ``ctrl.step`` stepping in the C core through ctypes, ``python``
in the numpy reference. (The compiled loop calls the same C step by its address, without
ctypes: its cost is in benchmarks/closed_loop.py.)
The target (issue 3) is <= 5 us per step so the controller does not dominate a 1 kHz
co-simulation whose FMU step costs about 3 us. The error fed in follows a decaying
oscillation so every branch of the law is exercised; the library is loaded before timing. The last line printed is the
median in us/step.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controller import H_PAPER, PAPER_PARAMETERS, linear_model, make_controller


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="steps per timed block")
    parser.add_argument(
        "--repeats", type=int, default=15, help="timed blocks; the median of their per-step means is reported"
    )
    parser.add_argument("--method", default="proposed", help="controller method (default: proposed)")
    parser.add_argument("--core", default="c", choices=("c", "python"), help="implementation to time")
    args = parser.parse_args()
    if args.core != "c" and not args.method.startswith("proposed"):
        parser.error(f"--core {args.core} is for the proposed methods only")

    A, B = linear_model(**PAPER_PARAMETERS)
    h = 1e-3
    options = {"H": H_PAPER.tolist(), "E": "paper"} if args.method.startswith("proposed") else {}
    ctrl = make_controller(args.method, A=A, B=B, h=h, options=options)
    if args.core == "python":
        ctrl = type(ctrl)(ctrl.params, core="python")  # the same parameters, the numpy reference
    t = np.arange(args.steps) * h
    e0 = np.array([0.12, 0.34, 0.23, 0.19])
    errors = np.ascontiguousarray(e0[None, :] * (np.exp(-0.2 * t) * np.cos(3.0 * t))[:, None])
    rows = [errors[k] for k in range(args.steps)]  # the master hands the controller one fresh array per step

    ctrl.reset(e0, 0.0)
    step = ctrl.step
    for k in range(100):  # load the library outside the timing
        step(t[k], rows[k], 0.0)

    per_step = []
    for _ in range(args.repeats):
        ctrl.reset(e0, 0.0)
        start = time.perf_counter()
        for k in range(args.steps):
            step(t[k], rows[k], 0.0)
        per_step.append((time.perf_counter() - start) / args.steps * 1e6)
    signals_cost = []
    for _ in range(5):
        start = time.perf_counter()
        for _k in range(args.steps):
            ctrl.signals()
        signals_cost.append((time.perf_counter() - start) / args.steps * 1e6)
    print(f"method: {args.method}, core: {args.core}, h = {h} s, {args.repeats} blocks of {args.steps} steps")
    print(f"min / max of block means: {min(per_step):.3f} / {max(per_step):.3f} us/step")
    print(f"signals() median: {float(np.median(signals_cost)):.3f} us/call")
    print(f"median step cost (us/step): {float(np.median(per_step)):.3f}")


if __name__ == "__main__":
    main()
