"""Small fake jobs for the runner's tests, run in its child as ``tests.runner_jobs:NAME``."""

import ctypes
import os
import sys
import time


def echo(payload, context):
    context.note(seen=payload)
    return {"pid": os.getpid(), "payload": payload}


def steps(payload, context):
    """Report ``n`` steps of ``h`` s of simulated time, then return; prints a line per step to stdout."""
    for k in range(payload["n"]):
        context.progress(k, k * payload["h"])
        print(f"step {k}", flush=True)
    return {"pid": os.getpid()}


def prints_unflushed(payload, context):
    """Print ``n`` lines through Python, then one through C's stdio, with no explicit flush."""
    for k in range(payload["n"]):
        print(f"line {k}")
    ctypes.CDLL(None).printf(b"from C, unflushed\n")
    return None


def segfault(payload, context):
    context.stage("simulation")
    for k in range(payload.get("steps", 5)):
        context.progress(k, 0.5 * k)
    print("about to read address 0", file=sys.stderr, flush=True)
    ctypes.string_at(0)


def abort(payload, context):
    context.stage("setup")
    print("fatal: the FMU called abort()", file=sys.stderr, flush=True)
    os.abort()


def exit_code(payload, context):
    os._exit(payload)


def busy_hang(payload, context):
    context.stage("simulation")
    context.progress(7, 0.7)
    while True:  # a doStep that never returns, holding the CPU
        pass


def slow_progress(payload, context):
    """Progress every 0.1 s for ``seconds`` s: alive, but slow."""
    end = time.monotonic() + payload["seconds"]
    k = 0
    while time.monotonic() < end:
        context.progress(k, 0.01 * k)
        k += 1
        time.sleep(0.1)
    return k


def raises(payload, context):
    context.stage("setup")
    raise ZeroDivisionError("the controller divided by zero")


def spawn_grandchild_and_hang(payload, context):
    """Starts a sleeping grandchild (same process group), writes its pid to a file, hangs."""
    import subprocess

    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    with open(payload, "w") as handle:
        handle.write(str(proc.pid))
    while True:
        time.sleep(1)


class _CrashingPlant:
    """Our FMU plant whose do_step reads address 0 (SIGSEGV) at t >= crash_at."""

    def __init__(self, plant, crash_at):
        self._plant, self._crash_at = plant, crash_at

    def __getattr__(self, name):
        return getattr(self._plant, name)

    def native_step_interface(self):
        # do_step is wrapped here: a compiled loop calling the FMU directly would skip it
        return None

    def do_step(self, t, h):
        if t >= self._crash_at:
            print(f"plant: crashing in do_step at t = {t}", file=sys.stderr, flush=True)
            ctypes.string_at(0)
        return self._plant.do_step(t, h)


# fmi2Status fmi2DoStep(fmi2Component, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
_FMI2_DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


class _CrashingCompiledPlant(_CrashingPlant):
    """Our FMI 2 FMU plant run by the compiled loop, whose fmi2DoStep (the address the
    kernel calls) is a C callback that reads address 0 (SIGSEGV) at t >= crash_at and
    otherwise calls the FMU's own fmi2DoStep. With $COSIM_TEST_CELL_LOG set, each call first
    appends ``t beat k t_cell stage`` (the runner's progress cell as the kernel left it) to
    that file."""

    def __init__(self, plant, crash_at, cell=None):
        super().__init__(plant, crash_at)
        self._cell = cell

    def native_step_interface(self):
        native = self._plant.native_step_interface()
        if native is None or native.fmi_version != 2 or native.interface != "cs":
            raise RuntimeError("expected the compiled loop's interface of an FMI 2 Co-Simulation FMU")
        fmu_do_step = _FMI2_DO_STEP(native.handles["do_step"])
        crash_at, cell = self._crash_at, self._cell
        cell_log = (
            open(os.environ["COSIM_TEST_CELL_LOG"], "a", buffering=1) if "COSIM_TEST_CELL_LOG" in os.environ else None
        )

        def do_step(instance, t, h, no_set_prior):
            if t >= crash_at:
                print(f"plant: crashing in the compiled loop's doStep at t = {t}", file=sys.stderr, flush=True)
                ctypes.string_at(0)
            if cell_log is not None:
                beat, k, t_cell, stage = cell.read()
                print(repr(t), beat, k, repr(t_cell), stage, file=cell_log)
            return fmu_do_step(instance, t, h, no_set_prior)

        self._callback = _FMI2_DO_STEP(do_step)  # kept alive while the kernel holds its address
        native.handles["do_step"] = ctypes.cast(self._callback, ctypes.c_void_p).value
        return native


def run_with_crashing_plant(payload, context, *, plant_class=_CrashingPlant, **plant_options):
    """The isolated run handler, with the real FMU wrapped to crash at t = $COSIM_TEST_CRASH_AT (default 1 s)."""
    from cosim.fmi import FmuPlant
    from cosim.run.assemble import fmu_path, plant_mapping
    from cosim.run.scenario_run import RunOptions, run_scenario

    context.stage("setup")
    crash_at = float(os.environ.get("COSIM_TEST_CRASH_AT", "1.0"))

    def plant_factory(scenario):
        plant = FmuPlant(fmu_path(scenario), plant_mapping(scenario), interface=scenario.plant.interface)
        return plant_class(plant, crash_at, **plant_options)

    run_scenario(
        payload["scenario"],
        payload["out_dir"],
        progress=False,
        observers=[context.observer()],
        options=RunOptions(plant_factory=plant_factory),
    )
    return {}


def run_with_crashing_compiled_plant(payload, context):
    """As :func:`run_with_crashing_plant`, with the crash inside the compiled loop's kernel."""
    return run_with_crashing_plant(payload, context, plant_class=_CrashingCompiledPlant, cell=context._cell)


def run_crashing_one_method(payload, context):
    """The isolated run handler; the controller method named by $COSIM_TEST_CRASH_METHOD crashes at t = 1 s."""
    if payload["scenario"]["controller"]["method"] == os.environ.get("COSIM_TEST_CRASH_METHOD"):
        return run_with_crashing_plant(payload, context)
    from cosim.run.isolated import run_scenario_job

    return run_scenario_job(payload, context)


def modules_loaded(payload, context):
    """Which of the modules ``payload`` names the child has imported, and its environment's preload list."""
    return {"loaded": {name: name in sys.modules for name in payload}, "env": os.environ.get("COSIM_RUNNER_PRELOAD")}


def environment(payload, context):
    """The child's values of the environment variables named in ``payload``."""
    return {name: os.environ.get(name) for name in payload}
