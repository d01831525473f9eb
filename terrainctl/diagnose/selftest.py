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


# Planted effects per model and how each replicate is simulated; soil effects are sized to
# the drawn soil (SOIL_SIZING), the values here are only their other parameters.
SOIL_PLANTS: dict[str, dict[str, Any]] = {
    "bulldozing": {"params": {}},
    "slip-sinkage": {"params": {}},
    "grouser": {"params": {}},
    "rate-shear": {"params": {}},
    "dynamics": {"params": {}},
    "temperature-torque": {"params": {"alpha": -0.002}, "duration": 30.0,
                           "adapter": {"torque_constant": 1.2, "current_offset": 0.3}},
}
# MCR plants: the simulator parameter that is scaled to change the RMS current by 10 %, its
# starting value (simulate.robot's default) and, for temperature, the runs' start temperatures.
MCR_PLANTS: dict[str, dict[str, Any]] = {
    "speed-dependence": {"params": {"exponent": 0.3}, "size_param": "exponent"},
    "viscous": {"params": {"c": 0.6}, "size_param": "c"},
    "temperature-torque": {"params": {"alpha": -0.004}, "size_param": "alpha",
                           "starts": [30, 40, 50, 60, 70, 80]},
}
MCR_TERRAINS = ("pavement", "wet_pavement", "grass", "dirt", "gravel", "sand")


WHEELS = ((0.08, 0.06), (0.1, 0.1), (0.125, 0.08), (0.15, 0.15))   # (r, b) m
# The campaign design of the independent replicates (independent_wheel.with_design "speeds"):
# the eight runs at carriage speeds over a decade, 0.015-0.15 m/s, in an order apart from the
# load, so that the slip velocity varies apart from the slip (rate-dependent shear is not
# identifiable from one carriage speed: benchmarks/diagnose_power.py --designs).
RUN_SPEEDS = tuple(0.015 * 10.0 ** (k / 7.0) for k in (0, 4, 7, 2, 5, 1, 6, 3))


def family_testbed(rng: np.random.Generator) -> dict[str, Any]:
    """simulate_testbed arguments drawn from the family of soils, wheels, loads, slip
    programmes and noise that tests/diagnose/independent_wheel.py draws from (issue 11):
    n 0.3-1.6, c 0.2-10 kPa (log-uniform), phi 15-40 deg, k 5-40 mm, c1 0.3-0.5, c2 0.1-0.4,
    the largest load 60-150 N sinking the wheel to 0.3-0.45 rad, loads down to a fifth of it,
    slip from 0.03-0.1 to 0.5-0.7 (triangle or steps), noise 0.5-2x nominal, white in 30 %,
    the runs at the carriage speeds RUN_SPEEDS."""
    from ..terramechanics.soils import Soil, Wheel
    from ..terramechanics.wong_reece import wheel_forces
    r, b = WHEELS[int(rng.integers(len(WHEELS)))]
    n = float(rng.uniform(0.3, 1.6))
    k_phi = float(np.exp(rng.uniform(np.log(8e3), np.log(6e4)))) / 0.01 ** n
    soil = Soil(n=n, k_c=0.0, k_phi=k_phi, c=float(np.exp(rng.uniform(np.log(200.0), np.log(10e3)))),
                phi=float(np.radians(rng.uniform(15.0, 40.0))), k=float(rng.uniform(0.005, 0.040)),
                name="family")
    c1, c2 = float(rng.uniform(0.3, 0.5)), float(rng.uniform(0.1, 0.4))
    w_max = float(rng.uniform(60.0, 150.0))
    w_at = float(wheel_forces(np.array([rng.uniform(0.3, 0.45)]), np.array([0.3]), soil,
                              Wheel(r, b), c1, c2)[0][0])
    soil = soil.with_(k_phi=k_phi * w_max / w_at)
    return {"soil": soil, "wheel_radius": r, "wheel_width": b, "c1": c1, "c2": c2,
            "loads": tuple(float(x) for x in np.linspace(w_max / 5.0, w_max, 8)),
            "slip_range": (float(rng.uniform(0.03, 0.1)), float(rng.uniform(0.5, 0.7))),
            "sweep": "steps" if rng.random() < 0.3 else "triangle",
            "noise_scale": float(rng.uniform(0.5, 2.0)),
            "noise_correlation_s": 0.0 if rng.random() < 0.3 else float(rng.uniform(0.2, 1.0)),
            "run_speeds": RUN_SPEEDS}


# Each planted soil effect is sized on the drawn soil's own forces: the magnitude of its
# parameter at which the RMS change of the output it acts on is 10 % of that output's RMS
# (DP where the effect changes DP; slip-sinkage only moves the sinkage, dynamics only the
# shaft torque on a testbed whose carriage runs at constant speed). benchmarks/diagnose_rates.py
# sizes its independent replicates the same way, so the two sets of rates mean the same.
# temperature-torque is not sized so: the testbed motor warms by 2-3 K in a 30 s run, and a
# 10 % change of the current would take alpha = -0.04/K, 20x a ferrite magnet's -0.2 %/K and
# outside the registry's range; it is planted at that physical -0.002/K.
SOIL_SIZING: dict[str, tuple[str, str]] = {
    "bulldozing": ("drawbar_pull", "scale"), "slip-sinkage": ("sinkage", "S"),
    "grouser": ("drawbar_pull", "height"), "rate-shear": ("drawbar_pull", "beta"),
    "dynamics": ("wheel_torque", "inertia"),
}
SIZE_SHARE = 0.10


def _sized_params(plant: str, kw: dict[str, Any], seed: int, duration: float,
                  params: dict[str, float], share: float = SIZE_SHARE) -> dict[str, float]:
    """``params`` with the plant's sizing parameter set so that the RMS change of its sizing
    channel is ``share`` of that channel's RMS. The
    same seed draws the same noise, so two simulations differ by the effect alone; secant
    steps on the magnitude (grousers and rate-dependent shear act nonlinearly through the
    load balance)."""
    from ..simulate.testbed import EFFECT_DEFAULTS, simulate_testbed
    channel, name = SOIL_SIZING[plant]
    plain, _ = simulate_testbed(seed=seed, duration=duration, **kw)
    y0 = plain[channel].v
    target = share * float(np.sqrt(np.mean(y0 ** 2)))

    def change(a: float) -> float:
        # a > 0 throughout; for slip-sinkage S > 0 is the linear law (S < 0 is Lyasko's)
        full, _ = simulate_testbed(seed=seed, duration=duration,
                                   effects=[(plant, {**params, name: a})], **kw)
        return float(np.sqrt(np.mean((full[channel].v - y0) ** 2)))

    a1 = abs(float(params.get(name, EFFECT_DEFAULTS[plant][name]))) or 0.01
    a0, f0 = 0.0, -target
    f1 = change(a1) - target
    for _ in range(6):
        if abs(f1) < 1e-3 * target or f1 == f0:
            break
        a0, a1, f0 = a1, max(a1 - f1 * (a1 - a0) / (f1 - f0), 1e-9), f1
        f1 = change(a1) - target
    return {**params, name: a1}


def _soil_case(seed: int, plant: str | None, model: str) -> tuple[list[Log], dict]:
    from ..simulate.testbed import simulate_testbed
    spec = SOIL_PLANTS.get(plant, {}) if plant else {}
    duration = spec.get("duration", 10.0)
    kw = family_testbed(np.random.default_rng([seed, 11]))
    params = dict(spec.get("params", {}))
    if plant in SOIL_SIZING and (model == "soil" or plant == "bulldozing"):
        params = _sized_params(plant, kw, seed, duration, params)
    eff = [(plant, params)] if plant else []
    log, _ = simulate_testbed(seed=seed, effects=eff, duration=duration, **kw)
    return [log], dict(spec.get("adapter", {}))


def family_robot(rng: np.random.Generator) -> dict[str, Any]:
    """simulate_robot arguments drawn from the family the independent MCR simulator
    (tests/diagnose/independent_mcr.py) draws from, as far as the project's simulator spans it:
    either robot, any terrain, VFR amplitude 0.6-1.4 rad/s (six runs at 0.1-0.4 m/s)."""
    return {"robot": ("p2at", "husky")[int(rng.integers(2))],
            "terrain": MCR_TERRAINS[int(rng.integers(len(MCR_TERRAINS)))],
            "amplitude": float(rng.uniform(0.6, 1.4))}


def _current_change(logs: Sequence[Log], plain: Sequence[Log]) -> float:
    """RMS change of the motor currents between same-seed logs, relative to their RMS."""
    num = den = 0.0
    for a, b in zip(logs, plain):
        for side in ("motor_current_l", "motor_current_r"):
            num += float(np.sum((a[side].v - b[side].v) ** 2))
            den += float(np.sum(b[side].v ** 2))
    return float(np.sqrt(num / max(den, 1e-300)))


def _mcr_case(seed: int, plant: str | None, share: float = 0.10) -> tuple[list[Log], dict]:
    sim = family_robot(np.random.default_rng([seed, 12]))
    if not plant:
        return robot_logs(seed, **sim), {}
    spec = MCR_PLANTS[plant]
    starts = spec.get("starts")
    params = dict(spec["params"])
    # the reference: the effect at zero (the start temperatures ride on the effect's entry)
    plain = robot_logs(seed, effects=[(plant, {**params, spec["size_param"]: 0.0})],
                       temperature_starts=starts, **sim)
    # two secant steps on the parameter to the size that changes the RMS current by ``share``
    # (the same seed draws the same noise, so the logs differ by the effect alone)
    for _ in range(2):
        logs = robot_logs(seed, effects=[(plant, dict(params))], temperature_starts=starts, **sim)
        params[spec["size_param"]] *= share / max(_current_change(logs, plain), 1e-12)
    return robot_logs(seed, effects=[(plant, params)], temperature_starts=starts, **sim), {}


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score 95 % interval of a proportion k/n."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / d
    half = z * float(np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))) / d
    return (max(0.0, mid - half), min(1.0, mid + half))


def _check(name: str, k: int, n: int, target: float, op: str) -> dict[str, Any]:
    rate = k / n if n else float("nan")
    ok = bool(n) and (rate <= target if op == "<=" else rate >= target)
    return {"name": name, "count": k, "n": n, "rate": rate, "ci": list(wilson(k, n)),
            "target": target, "op": op, "passed": ok}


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
        return {"model": self.model, "replicates": self.replicates, "passed": self.passed,
                "checks": self.checks(),
                "false_alarm_rate": self.false_alarm_rate, "null_verdicts": self.null_verdicts,
                "recovery": {k: {"rate": self.recovery_rate(k), "named": v}
                             for k, v in self.recovery.items()},
                "seconds": self.seconds, "notes": self.notes}

    def checks(self) -> list[dict[str, Any]]:
        """Each rate against its target (issue 11): false alarms <= 5 %, recovery >= 90 % per
        effect. ``passed`` judges the measured rate; the Wilson 95 % interval says how much a
        few replicates can tell."""
        fa = sum(v != "no-missing-effect" for v in self.null_verdicts)
        out = [_check("false alarms (no hidden effect)", fa, len(self.null_verdicts), 0.05, "<=")]
        for k, got in self.recovery.items():
            out.append(_check(f"recovery of {k}", sum(g == k for g in got), len(got), 0.90, ">="))
        return out

    @property
    def passed(self) -> bool:
        return all(c["passed"] for c in self.checks())

    def text(self) -> str:
        lines = [f"selftest of `diagnose --model {self.model}` on fresh simulated replicates "
                 f"({self.replicates} per case, {self.seconds:.0f} s)"]
        for c in self.checks():
            lines.append(f"  {c['name']:<36} {c['count']:>3}/{c['n']:<3} {100 * c['rate']:5.1f} % "
                         f"[95 % {100 * c['ci'][0]:.0f}-{100 * c['ci'][1]:.0f} %]  target "
                         f"{c['op']} {100 * c['target']:.0f} %  {'pass' if c['passed'] else 'FAIL'}")
        for k, got in self.recovery.items():
            wrong = sorted({"no effect" if g is None else str(g) for g in got if g != k})
            if wrong:
                lines.append(f"  {k}: otherwise named {', '.join(wrong)}")
        lines.extend(f"  note: {n}" for n in self.notes)
        lines.append("selftest " + ("passed" if self.passed else "FAILED: a rate misses its target"))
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
        notes.append("drawbar form: the calibrated K1..K3 absorb bulldozing (and slip-sinkage), "
                     "so the form cannot recover it; use --model soil for that physics")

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
