"""Self-test: false-alarm and recovery rates of the diagnosis on fresh simulated replicates.

Null replicates have no hidden effect (the verdict must be "no-missing-effect" in >= 95 %);
each planted registry effect must be named. Scenarios come from the project's simulators.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ..log import Log

SPEEDS = (0.1, 0.15, 0.2, 0.25, 0.3, 0.4)


def robot_logs(seed: int, effects: Sequence[tuple[str, dict]] = (), n_runs: int = 6,
               temperature_starts: Sequence[float] | None = None, **sim_kw: Any) -> list[Log]:
    """n_runs VFR logs of a P2AT on grass at different speeds (one run each)."""
    from ..simulate.robot import simulate_robot
    logs = []
    for k in range(n_runs):
        eff = [(n, dict(p)) for n, p in effects]
        if temperature_starts is not None:
            eff = [(n, {**p, "start": float(temperature_starts[k])}) if n == "temperature-torque"
                   else (n, p) for n, p in eff]
        log, _truth = simulate_robot(seed=seed * 100 + k, speed=SPEEDS[k % len(SPEEDS)], effects=eff,
                                     **sim_kw)
        log.run = f"vfr{k + 1:02d}"
        logs.append(log)
    return logs


def battery_sag_logs(seed: int, n_runs: int = 6, v_nominal: float = 13.0) -> list[Log]:
    """Robot logs whose current rises as the battery sags: I = I_terrain * V0 / V_batt.

    Not a registry effect. The battery starts each run at a different charge (order unrelated
    to speed) and discharges 0.4 V over the run; the logged voltage also sags with the current
    through the internal resistance, as a real pack does."""
    rng = np.random.default_rng(seed)
    logs = robot_logs(seed, n_runs=n_runs)
    levels = rng.permutation(np.linspace(12.9, 11.4, n_runs))
    for log, v_start in zip(logs, levels):
        cl, cr = log.channels["motor_current_l"], log.channels["motor_current_r"]
        t = cl.t
        v_slow = v_start - 0.4 * (t - t[0]) / max(t[-1] - t[0], 1e-9)
        factor = v_nominal / v_slow
        il, ir = cl.v * factor, cr.v * factor
        log.add("motor_current_l", t, il, unit="A")
        log.add("motor_current_r", cr.t, ir, unit="A")
        volts = v_slow - 0.05 * (il + ir) + rng.normal(0.0, 0.01, t.size)
        log.add("battery_voltage", t, volts, unit="V")
    return logs


BATTERY_EFFECT_FILE = '''"""A user effect: motor current rises as the battery sags (constant electrical power)."""
from terrainctl.diagnose import Effect

EFFECTS = [
    Effect(
        name="battery-sag",
        model="mcr",
        description="the drive draws more current at lower battery voltage",
        equation="I = I_MCR (1 + a (13 V - V_batt))",
        parameters={"a": (0.0, -1.0, 1.0, "1/V")},
        term=lambda p, data, base: 1.0 + p["a"] * (13.0 - data["battery_voltage"].to_numpy()),
        mode="multiply",
        variables=("battery_voltage",),
    )
]
'''
