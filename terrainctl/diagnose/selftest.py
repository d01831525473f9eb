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


# Planted effects per model at realistic sizes, and how each replicate is simulated.
SOIL_PLANTS: dict[str, dict[str, Any]] = {
    "bulldozing": {"params": {}},
    "slip-sinkage": {"params": {}},
    "grouser": {"params": {}},
    "rate-shear": {"params": {"beta": 0.08}},
    "dynamics": {"params": {"inertia": 0.1}},
    "temperature-torque": {"params": {"alpha": -0.002}, "duration": 30.0,
                           "adapter": {"torque_constant": 1.2, "current_offset": 0.3}},
}
MCR_PLANTS: dict[str, dict[str, Any]] = {
    "speed-dependence": {"params": {}},
    "viscous": {"params": {}, "sim": {"amplitude": 1.4}},
    "temperature-torque": {"params": {}, "starts": [30, 40, 50, 60, 70, 80]},
}


def _soil_case(seed: int, plant: str | None, model: str) -> tuple[list[Log], dict]:
    from ..simulate.testbed import simulate_testbed
    spec = SOIL_PLANTS.get(plant, {}) if plant else {}
    eff = [(plant, dict(spec.get("params", {})))] if plant else []
    log, _ = simulate_testbed(seed=seed, effects=eff, duration=spec.get("duration", 15.0))
    return [log], dict(spec.get("adapter", {}))


def _mcr_case(seed: int, plant: str | None) -> tuple[list[Log], dict]:
    if not plant:
        return robot_logs(seed), {}
    spec = MCR_PLANTS[plant]
    logs = robot_logs(seed, effects=[(plant, dict(spec["params"]))],
                      temperature_starts=spec.get("starts"), **spec.get("sim", {}))
    return logs, {}


@dataclass
class SelftestReport:
    model: str
    replicates: int
    null_verdicts: list[str]
    recovery: dict[str, list[str | None]]     # planted effect -> effect named per replicate
    seconds: float
    notes: list[str] = field(default_factory=list)

    @property
    def false_alarm_rate(self) -> float:
        n = len(self.null_verdicts)
        return sum(v != "no-missing-effect" for v in self.null_verdicts) / n if n else float("nan")

    def recovery_rate(self, name: str) -> float:
        got = self.recovery[name]
        return sum(g == name for g in got) / len(got) if got else float("nan")

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "replicates": self.replicates,
                "false_alarm_rate": self.false_alarm_rate, "null_verdicts": self.null_verdicts,
                "recovery": {k: {"rate": self.recovery_rate(k), "named": v}
                             for k, v in self.recovery.items()},
                "seconds": self.seconds, "notes": self.notes}

    def text(self) -> str:
        lines = [f"selftest of `diagnose --model {self.model}` on fresh simulated replicates "
                 f"({self.replicates} per case, {self.seconds:.0f} s)",
                 f"  false alarms (no hidden effect): {self.false_alarm_rate:.0%} "
                 f"({sum(v != 'no-missing-effect' for v in self.null_verdicts)}/{len(self.null_verdicts)}; "
                 "target <= 5 %)"]
        for k, got in self.recovery.items():
            wrong = sorted({"no effect" if g is None else str(g) for g in got if g != k})
            lines.append(f"  recovery of {k:<20} {self.recovery_rate(k):.0%}"
                         + (f"  (otherwise: {', '.join(wrong)})" if wrong else ""))
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)


def run_selftest(model: str, replicates: int = 5, seed: int = 0,
                 effects_files: Sequence[str] = (),
                 progress: Callable[[str], None] | None = None) -> SelftestReport:
    """False-alarm rate on null replicates and recovery rate of each planted registry effect."""
    import time

    from .api import diagnose
    t0 = time.time()
    say = progress or (lambda _m: None)
    plants = list(MCR_PLANTS) if model == "mcr" else (["bulldozing"] if model == "drawbar"
                                                      else list(SOIL_PLANTS))
    notes = []
    if model == "drawbar":
        notes.append("drawbar form: K1..K3 absorb bulldozing and the form's approximation error "
                     "shows up as proxies; a high false-alarm rate here is the finding")

    def case(s: int, plant: str | None) -> tuple[list[Log], dict]:
        return _mcr_case(s, plant) if model == "mcr" else _soil_case(s, plant, model)

    null: list[str] = []
    for r in range(replicates):
        logs, akw = case(10_000 + 97 * seed + r, None)
        res = diagnose(logs, model, effects_files=effects_files, max_steps=1, seed=seed, **akw)
        null.append(res.verdict)
        say(f"null {r + 1}/{replicates}: {res.verdict}")
    recovery: dict[str, list[str | None]] = {}
    for k, plant in enumerate(plants):
        got: list[str | None] = []
        for r in range(replicates):
            logs, akw = case(20_000 + 1000 * k + 97 * seed + r, plant)
            res = diagnose(logs, model, effects_files=effects_files, max_steps=1, seed=seed, **akw)
            got.append(res.effect)
            say(f"{plant} {r + 1}/{replicates}: named {res.effect or 'no effect'}")
        recovery[plant] = got
    return SelftestReport(model, replicates, null, recovery, time.time() - t0, notes)
