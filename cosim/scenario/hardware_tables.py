"""``[hardware]`` of a scenario file: actuator limits and delays, sensor noise, quantisation, delay.

Keys (defaults in brackets; every one optional, an absent table is ideal hardware)::

    [hardware.actuator]
    u_max = 30.0              # N, > 0: |u_tilde| <= u_max          [no limit]
    rate_max = 3000.0         # N/s, > 0: |du_tilde/dt| <= rate_max [no limit]
    computation_delay = 1     # steps, integer >= 0: u_k applied from t_(k+c)  [0]

    [hardware.sensors]
    noise_sd = { theta = 1e-4, d_dot = 2e-4 }   # SI, >= 0, per output [none]
    resolution = { d = 1e-5, theta = 0.0015 }   # SI, > 0, per output: round to a multiple [exact]
    delay_steps = 0           # steps, integer >= 0: the controller sees y(t_(k-n))  [0]
    seed = 0                  # integer >= 0: numpy SeedSequence of the noise     [0]

Output names are ``d``, ``theta``, ``d_dot``, ``theta_dot``. What each block does,
and in which order, is in :mod:`cosim.loop.hardware`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from cosim.loop.hardware import ActuatorHardware, Hardware, SensorHardware
from cosim.plant import MASTER_OUTPUTS
from cosim.scenario.checks import Checker
from cosim.scenario.frozen import FrozenMap
from cosim.scenario.spec import keys_of


def validate_hardware(ck: Checker, top: Mapping[str, Any]) -> Hardware:
    """The ``[hardware]`` table as a :class:`cosim.loop.hardware.Hardware` (messages name file, key, value)."""
    hw = ck.table(("hardware",), top.get("hardware", {}), keys_of("hardware"))
    ac = ck.table(("hardware", "actuator"), hw.get("actuator", {}), keys_of("hardware.actuator"))

    def optional_positive(path: tuple, value: Any) -> float | None:
        return None if value is None else float(ck.number(path, value, gt=0))

    actuator = ActuatorHardware(
        u_max=optional_positive(("hardware", "actuator", "u_max"), ac.get("u_max")),
        rate_max=optional_positive(("hardware", "actuator", "rate_max"), ac.get("rate_max")),
        computation_delay=int(
            ck.number(("hardware", "actuator", "computation_delay"), ac.get("computation_delay", 0), integer=True, ge=0)
        ),
    )
    se = ck.table(("hardware", "sensors"), hw.get("sensors", {}), keys_of("hardware.sensors"))

    def per_output(key: str, *, ge: float | None = None, gt: float | None = None) -> FrozenMap:
        path = ("hardware", "sensors", key)
        table = ck.table(path, se.get(key, {}), MASTER_OUTPUTS)
        return FrozenMap(
            {n: float(ck.number((*path, n), table[n], ge=ge, gt=gt)) for n in MASTER_OUTPUTS if n in table}
        )

    sensors = SensorHardware(
        noise_sd=per_output("noise_sd", ge=0),
        resolution=per_output("resolution", gt=0),
        delay_steps=int(
            ck.number(("hardware", "sensors", "delay_steps"), se.get("delay_steps", 0), integer=True, ge=0)
        ),
        seed=int(ck.number(("hardware", "sensors", "seed"), se.get("seed", 0), integer=True, ge=0)),
    )
    return Hardware(actuator=actuator, sensors=sensors)


def hardware_to_dict(hardware: Hardware) -> dict[str, Any]:
    """The ``[hardware]`` tables (JSON-able; None = no limit)."""
    a, s = hardware.actuator, hardware.sensors
    return {
        "actuator": {"u_max": a.u_max, "rate_max": a.rate_max, "computation_delay": a.computation_delay},
        "sensors": {
            "noise_sd": dict(s.noise_sd),
            "resolution": dict(s.resolution),
            "delay_steps": s.delay_steps,
            "seed": s.seed,
        },
    }
