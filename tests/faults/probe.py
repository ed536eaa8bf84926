"""Drive one FMI 2.0 or 3.0 Co-Simulation FMU with fmpy's low-level classes, reporting
every event as a JSON line on stdout (flushed, each with its monotonic "wall" time), for the fixture's own tests: run it in a
subprocess, so a crash or a hang ends only the probe.

    python probe.py FMU --stop 2.0 --step 0.01 [--start NAME=VALUE ...] [--integer NAME=VALUE ...]
    python probe.py --cases CASES.json      (several runs in turn, each event tagged "case")

Lines: {"event": "instantiate"}, {"event": "instantiated"}, {"event": "initialised"},
{"event": "step", "t": t} (before each doStep), {"event": "row", "t": t_end, "y": [...]},
{"event": "status", "t": t, "status": code, "terminated": bool, "last_successful_time": t},
{"event": "log", "status": code, "message": text}, {"event": "free"}, {"event": "freed"},
{"event": "done"}. Outputs are read in the order d, theta, d_dot, theta_dot. After a
Discard the probe asks fmi2GetBooleanStatus(fmi2Terminated) and
fmi2GetRealStatus(fmi2LastSuccessfulTime) (FMI 3: the doStep's terminateSimulation and
lastSuccessfulTime); after Error it terminates and frees; after Fatal it calls nothing (unless --call-after-fatal).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

OUTPUTS = ("d", "theta", "d_dot", "theta_dot")


_CASE: dict = {}


def emit(**record) -> None:
    record.update(_CASE)
    record["wall"] = time.monotonic()
    sys.stdout.write(json.dumps(record) + "\n")
    sys.stdout.flush()


def _pairs(items, cast):
    result = {}
    for item in items:
        name, value = item.split("=", 1)
        result[name] = cast(value)
    return result


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("fmu", nargs="?")
    parser.add_argument("--stop", type=float, default=2.0)
    parser.add_argument("--step", type=float, default=0.01)
    parser.add_argument("--start", action="append", default=[], help="Real NAME=VALUE (parameters and inputs)")
    parser.add_argument("--integer", action="append", default=[], help="Integer NAME=VALUE")
    parser.add_argument(
        "--call-after-fatal",
        action="store_true",
        help="terminate and free even after Fatal (what an importer must not do)",
    )
    parser.add_argument(
        "--cases",
        help="a JSON file: a list of {case, fmu, stop, step, reals, integers, "
        "call_after_fatal}, run one after the other in this process",
    )
    args = parser.parse_args()
    if args.cases:
        with open(args.cases, encoding="utf-8") as f:
            cases = json.load(f)
    else:
        cases = [
            {
                "fmu": args.fmu,
                "stop": args.stop,
                "step": args.step,
                "reals": _pairs(args.start, float),
                "integers": _pairs(args.integer, int),
                "call_after_fatal": args.call_after_fatal,
            }
        ]
    for case in cases:
        _CASE.clear()
        if "case" in case:
            _CASE["case"] = case["case"]
        run_case(
            case["fmu"],
            stop=case.get("stop", 2.0),
            step=case.get("step", 0.01),
            reals=case.get("reals") or {},
            integers=case.get("integers") or {},
            call_after_fatal=case.get("call_after_fatal", False),
        )
    return 0


def run_case(fmu_path, *, stop, step, reals, integers, call_after_fatal) -> None:
    from fmpy import extract, read_model_description

    description = read_model_description(fmu_path)
    directory = extract(fmu_path)
    variables = {v.name: v for v in description.modelVariables}
    output_refs = [variables[name].valueReference for name in OUTPUTS]
    args = argparse.Namespace(stop=stop, step=step, call_after_fatal=call_after_fatal)
    if description.fmiVersion.startswith("2"):
        _run2(description, directory, variables, reals, integers, output_refs, args)
    else:
        _run3(description, directory, variables, reals, integers, output_refs, args)


def _run2(description, directory, variables, reals, integers, output_refs, args) -> int:
    import ctypes

    from fmpy import fmi2
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave
    from fmpy.logging import addLoggerProxy

    def on_log(_env, _name, status, _category, message):
        emit(event="log", status=status, message=message.decode("utf-8", "replace"))

    callbacks = fmi2.fmi2CallbackFunctions()
    callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(on_log)
    callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
    callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
    addLoggerProxy(ctypes.byref(callbacks))

    fmu = FMU2Slave(
        guid=description.guid,
        unzipDirectory=directory,
        modelIdentifier=description.coSimulation.modelIdentifier,
        instanceName="probe",
    )
    emit(event="instantiate")
    fmu.instantiate(callbacks=callbacks, loggingOn=False)
    emit(event="instantiated")
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    if reals:
        fmu.setReal([variables[n].valueReference for n in reals], list(reals.values()))
    if integers:
        fmu.setInteger([variables[n].valueReference for n in integers], list(integers.values()))
    fmu.exitInitializationMode()
    emit(event="initialised", y=fmu.getReal(output_refs))
    n_steps = round(args.stop / args.step)
    status = 0
    for k in range(n_steps):
        t = k * args.step
        emit(event="step", t=t)
        # the raw function: fmpy's wrapper hides Warning and raises on the others
        status = fmu._functions["fmi2DoStep"](fmu.component, t, args.step, fmi2.fmi2True)
        if status <= fmi2.fmi2Warning:
            emit(event="row", t=(k + 1) * args.step, y=fmu.getReal(output_refs), status=status)
            continue
        record = {"event": "status", "t": t, "status": status}
        if status == fmi2.fmi2Discard:
            record["terminated"] = fmu.getBooleanStatus(fmi2.fmi2Terminated)
            record["last_successful_time"] = fmu.getRealStatus(fmi2.fmi2LastSuccessfulTime)
        emit(**record)
        break
    if status != fmi2.fmi2Fatal or args.call_after_fatal:
        try:
            fmu.terminate()
        except FMICallException as error:
            emit(event="terminate_failed", status=error.status)
        emit(event="free")
        fmu.freeInstance()
        emit(event="freed")
    emit(event="done")
    return 0


def _run3(description, directory, variables, reals, integers, output_refs, args) -> int:
    import ctypes

    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Slave

    def on_log(_env, status, _category, message):
        emit(event="log", status=status, message=message.decode("utf-8", "replace"))

    fmu = FMU3Slave(
        guid=description.guid,
        unzipDirectory=directory,
        modelIdentifier=description.coSimulation.modelIdentifier,
        instanceName="probe",
    )
    emit(event="instantiate")
    fmu.instantiate(loggingOn=False, logMessage=on_log)
    emit(event="instantiated")
    fmu.enterInitializationMode(startTime=0.0)
    if reals:
        fmu.setFloat64([variables[n].valueReference for n in reals], list(reals.values()))
    if integers:
        fmu.setInt32([variables[n].valueReference for n in integers], list(integers.values()))
    fmu.exitInitializationMode()
    emit(event="initialised", y=fmu.getFloat64(output_refs))
    n_steps = round(args.stop / args.step)
    status = 0
    for k in range(n_steps):
        t = k * args.step
        emit(event="step", t=t)
        flags = [ctypes.c_bool(False) for _ in range(3)]
        last_time = ctypes.c_double(float("nan"))
        status = fmu._functions["fmi3DoStep"](
            fmu.component, t, args.step, True, *(ctypes.byref(f) for f in flags), ctypes.byref(last_time)
        )
        terminate, last_time = flags[1].value, last_time.value
        if status <= 1:
            emit(event="row", t=(k + 1) * args.step, y=fmu.getFloat64(output_refs), status=status)
            continue
        record = {"event": "status", "t": t, "status": status}
        if status == 2:
            record["terminated"] = bool(terminate)
            record["last_successful_time"] = last_time
        emit(**record)
        break
    if status != 4 or args.call_after_fatal:
        try:
            fmu.terminate()
        except FMICallException as error:
            emit(event="terminate_failed", status=error.status)
        emit(event="free")
        fmu.freeInstance()
        emit(event="freed")
    emit(event="done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
