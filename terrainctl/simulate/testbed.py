"""Single-wheel testbed scenario: a driven rigid wheel on a carriage with imposed slip and load.

Physics comes from terrainctl.terramechanics (Wong–Reece forward model and the effect
equations); nothing is re-derived here. Each run holds one load W and sweeps the slip with the
wheel speed w = V / (r (1 - i)) at constant carriage speed V; runs follow each other (load
steps) in one log, labelled by the ``run`` channel. Sensor noise is AR(1) (coloured), with the
correlation time and sizes in DEFAULT_NOISE.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import UsageError
from ..log import Log
from ..terramechanics import effects as fx
from ..terramechanics.soils import Soil, Wheel, get_soil
from ..terramechanics.wong_reece import forward

# Stationary sd of each sensor's AR(1) noise (SI), about what a force/torque sensor, a laser
# sinkage sensor, encoders and a current shunt give on a lab testbed.
DEFAULT_NOISE: dict[str, float] = {
    "normal_load": 0.4,         # N
    "wheel_torque": 0.02,       # N*m
    "sinkage": 1.0e-4,          # m
    "wheel_omega": 0.004,       # rad/s
    "carriage_speed": 3.0e-4,   # m/s
    "drawbar_pull": 0.3,        # N
    "motor_current": 0.02,      # A
    "motor_temperature": 0.2,   # K
}
NOISE_CORRELATION_S = 0.5   # AR(1) correlation time: rho = exp(-dt / 0.5 s)

# Truth theta_m coefficients: deliberately not the textbook 0.43/0.32, so estimators that
# assume those are visibly wrong.
DEFAULT_C1 = 0.30
DEFAULT_C2 = 0.20
DEFAULT_LOADS = (20.0, 35.0, 50.0, 65.0, 80.0, 95.0, 110.0, 125.0)

# Drive: wheel-level current-to-torque map T = kt (I - I0) and a lumped thermal model.
DEFAULT_DRIVE = {"kt": 1.2, "i0": 0.3, "r_winding": 1.5, "r_thermal": 3.0, "c_thermal": 60.0,
                 "ambient": 25.0}

EFFECT_DEFAULTS: dict[str, dict[str, float]] = {
    # scale 1 is Bekker's estimate, which is several times the whole DP for a 0.1 m wheel.
    "bulldozing": {"scale": 0.1, "full": 0.0},
    "slip-sinkage": {"S": -1.0},           # S < 0: Lyasko (1 + i)/(1 - 0.5 i); else 1 + S i
    "grouser": {"height": 0.01, "lam": 0.5, "count": 15.0, "ripple": 0.03},
    "temperature-torque": {"alpha": -0.0011, "theta0": 25.0},
    "rate-shear": {"beta": 0.05, "v_ref": 0.01},
    "dynamics": {"inertia": 0.05, "viscous": 0.0},
    # Off-registry effects (no diagnose effect models them; term proposal must find them).
    # battery-sag logs battery_voltage and adds a (V_batt - v_ref) W to DP (a = 0: channel only).
    "battery-sag": {"a": 0.01, "v_ref": 24.0},
    "slip-drag": {"c": 150.0},              # DP -= c v_s^2, v_s = r w i (N s^2/m^2)
}


@dataclass(frozen=True)
class RunPlan:
    run: str
    load: float
    t0: float
    n: int


def ar1_noise(rng: np.random.Generator, n: int, sd: float, rho: float) -> np.ndarray:
    """Stationary AR(1) with marginal sd ``sd``: e_k = rho e_{k-1} + sqrt(1 - rho^2) sd w_k."""
    w = rng.standard_normal(n) * sd
    out = np.empty(n)
    if n == 0:
        return out
    out[0] = w[0]
    s = math.sqrt(1.0 - rho * rho)
    for k in range(1, n):
        out[k] = rho * out[k - 1] + s * w[k]
    return out


def slip_profile(n: int, slip_min: float, slip_max: float, sweep: str, steps: int = 8) -> np.ndarray:
    """Imposed slip over one run: a triangle min -> max -> min, or ``steps`` held levels."""
    u = np.linspace(0.0, 1.0, n)
    if sweep == "triangle":
        return slip_min + (slip_max - slip_min) * (1.0 - np.abs(2.0 * u - 1.0))
    if sweep == "steps":
        lv = np.minimum((u * steps).astype(int), steps - 1)
        return slip_min + (slip_max - slip_min) * lv / max(steps - 1, 1)
    raise UsageError(f"sweep must be triangle or steps, not {sweep!r}")


def _effect_params(effects: Sequence[tuple[str, dict[str, float]]]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for name, params in effects or ():
        if name == "noise":
            continue
        if name not in EFFECT_DEFAULTS:
            raise UsageError(f"unknown testbed effect {name!r}; choose from {', '.join(EFFECT_DEFAULTS)}")
        unknown = set(params) - set(EFFECT_DEFAULTS[name])
        if unknown:
            raise UsageError(f"effect {name}: unknown parameter(s) {', '.join(sorted(unknown))} "
                             f"(has {', '.join(EFFECT_DEFAULTS[name])})")
        merged = dict(EFFECT_DEFAULTS[name])
        merged.update({k: float(v) for k, v in params.items()})
        out[name] = merged
    return out


def _lag(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """First-order lag (the wheel speed controller's response to a slip set-point step)."""
    if tau <= 0:
        return x.copy()
    a = math.exp(-dt / tau)
    y = np.empty_like(x)
    y[0] = x[0]
    for k in range(1, x.size):
        y[k] = a * y[k - 1] + (1 - a) * x[k]
    return y


def _battery_voltage(rng: np.random.Generator, plans: Sequence[RunPlan], t: np.ndarray,
                     current: np.ndarray) -> np.ndarray:
    """A 24 V pack: each run starts at its own charge (order unrelated to load), discharges
    0.6 V over the run and sags 0.15 ohm x the drive current."""
    levels = rng.permutation(np.linspace(25.6, 23.2, len(plans)))
    out = np.empty(t.size)
    pos = 0
    for p, v0 in zip(plans, levels):
        u = np.linspace(0.0, 1.0, p.n)
        out[pos:pos + p.n] = v0 - 0.6 * u - 0.15 * current[pos:pos + p.n]
        pos += p.n
    return out


@dataclass(frozen=True)
class _Carriage:
    """The imposed motion, one row per sample of every run: time, run label, wheel speed,
    carriage speed, the slip they make and the (slightly varying) normal load."""
    t: np.ndarray
    run: np.ndarray
    omega: np.ndarray
    V: np.ndarray
    slip: np.ndarray
    W: np.ndarray


@dataclass(frozen=True)
class _Truth:
    """The true signals before the sensors: sinkage, shaft torque, drawbar pull, drive current
    and motor temperature, battery voltage (None without battery-sag)."""
    z: np.ndarray
    T_shaft: np.ndarray
    DP: np.ndarray
    current: np.ndarray
    temp: np.ndarray
    battery: np.ndarray | None


def _check(rate_hz: float, lo: float, hi: float, loads: Sequence[float], duration: float,
           wheel_radius: float, wheel_width: float, carriage_speed: float) -> None:
    if not (5.0 <= rate_hz <= 20.0):
        raise UsageError(f"testbed rate must be 5-20 Hz, not {rate_hz:g}")
    if not (0.0 <= lo < hi < 1.0):
        raise UsageError(f"slip range must satisfy 0 <= min < max < 1 (got {lo:g}, {hi:g})")
    if not loads or any(not (w > 0) for w in loads):
        raise UsageError("loads must be positive (N)")
    if duration * rate_hz < 10:
        raise UsageError("each run needs at least 10 samples (raise --duration or --rate)")
    if not (wheel_radius > 0 and wheel_width > 0 and carriage_speed > 0):
        raise UsageError("wheel radius, width and carriage speed must be positive")


def _noise_sd(effects: Sequence[tuple[str, dict[str, float]]], noise: dict[str, float] | None,
              noise_scale: float) -> tuple[dict[str, float], float]:
    """Each sensor's noise sd and the overall scale (the sensor effect ``noise`` multiplies it;
    level 0 gives noise-free signals)."""
    for name, params in effects or ():
        if name == "noise":
            if set(params) - {"level"} or params.get("level", 1.0) < 0:
                raise UsageError("effect noise takes level=K (K >= 0)")
            noise_scale = noise_scale * float(params.get("level", 1.0))
    sd = dict(DEFAULT_NOISE)
    sd.update(noise or {})
    return {k: v * noise_scale for k, v in sd.items()}, noise_scale


def _carriage(plans: Sequence[RunPlan], lo: float, hi: float, sweep: str,
              speeds: Sequence[float], r: float, dt: float, rng: np.random.Generator,
              load_variation: float, rho: float) -> _Carriage:
    """``speeds``: the carriage speed of each run (m/s)."""
    t = np.concatenate([p.t0 + np.arange(p.n) * dt for p in plans])
    run = np.concatenate([np.full(p.n, p.run, dtype=object) for p in plans])
    # The wheel-speed loop tracks the slip set-point with a 0.2 s lag, run by run.
    omega = np.concatenate([
        _lag(v / (r * (1.0 - slip_profile(p.n, lo, hi, sweep))), dt, 0.2)
        for p, v in zip(plans, speeds)])
    V = np.concatenate([np.full(p.n, float(v)) for p, v in zip(plans, speeds)])
    W = np.concatenate([p.load * (1.0 + ar1_noise(rng, p.n, load_variation, rho)) for p in plans])
    return _Carriage(t, run, omega, V, 1.0 - V / (r * omega), W)


def _forces(car: _Carriage, soil: Soil, wheel: Wheel, c1: float, c2: float,
            eff: dict[str, dict[str, float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wong-Reece forces with the effects on the contact (rate-dependent shear, grouser shear
    radius) and on its outputs (slip sinkage, bulldozing, grouser ripple): (sinkage, terrain
    torque, drawbar pull)."""
    r = wheel.radius
    force_kw: dict[str, Any] = {}
    if "rate-shear" in eff:
        e = eff["rate-shear"]
        force_kw["shear_scale"] = fx.rate_shear_factor(fx.slip_velocity(r, car.omega, car.slip),
                                                       e["beta"], e["v_ref"])
    if "grouser" in eff:
        e = eff["grouser"]
        force_kw["shear_radius"] = fx.grouser_shear_radius(r, e["height"], e["lam"])
    st = forward(car.W, car.slip, soil, wheel, c1, c2, **force_kw)
    if not np.all(np.isfinite(st.theta1)):
        worst = float(np.max(car.W[~np.isfinite(st.theta1)]))
        raise UsageError(f"soil {soil.name} cannot carry {worst:.0f} N on a wheel r={r} m, "
                         f"b={wheel.width} m (sinkage beyond the model's range); lower the load")
    z, T, DP = st.sinkage.copy(), st.torque.copy(), st.drawbar_pull.copy()
    if "slip-sinkage" in eff:
        S = eff["slip-sinkage"]["S"]
        z = fx.slip_sinkage_lyasko(z, car.slip) if S < 0 else fx.slip_sinkage_linear(z, car.slip, S)
    if "bulldozing" in eff:
        e = eff["bulldozing"]
        if e["full"] > 0:
            rb = fx.bulldozing_resistance(st.sinkage, soil.c, soil.phi, soil.gamma, r, wheel.width)
        else:
            rb = fx.bulldozing_resistance_simple(st.sinkage, soil.c, soil.phi, soil.gamma, wheel.width)
        DP = DP - e["scale"] * rb
    if "grouser" in eff:
        e = eff["grouser"]
        wheel_angle = np.concatenate([[0.0], np.cumsum(0.5 * (car.omega[1:] + car.omega[:-1])
                                                       * np.diff(car.t))])
        T = T * fx.grouser_ripple(wheel_angle, int(e["count"]), e["ripple"])
    return z, T, DP


def _drive(car: _Carriage, plans: Sequence[RunPlan], T_true: np.ndarray,
           eff: dict[str, dict[str, float]], drive: dict[str, float],
           alpha: float, theta0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shaft torque (wheel dynamics per run), then drive current and motor temperature, which
    depend on each other (winding losses heat, K_t falls): iterated three times.
    Returns (shaft torque, current, temperature)."""
    T_shaft = T_true
    if "dynamics" in eff:
        e = eff["dynamics"]
        T_shaft = np.concatenate([
            fx.wheel_dynamics_torque(T_true[car.run == p.run], car.t[car.run == p.run],
                                     car.omega[car.run == p.run], e["inertia"], e["viscous"])
            for p in plans])
    current = T_shaft / drive["kt"] + drive["i0"]
    temp = np.full(car.t.size, drive["ambient"])
    for _ in range(3):
        temp = fx.motor_temperature(car.t, current, drive["r_winding"], drive["r_thermal"],
                                    drive["c_thermal"], drive["ambient"])
        current = fx.motor_current(T_shaft, temp, drive["kt"], drive["i0"], alpha, theta0)
    return T_shaft, current, temp


def _log(car: _Carriage, tr: _Truth, sd: dict[str, float], rng: np.random.Generator,
         rho: float, seed: int) -> Log:
    """The sensors: AR(1) noise on every channel, drawn from ``rng`` in channel order."""
    def noisy(name: str, x: np.ndarray) -> np.ndarray:
        return x + ar1_noise(rng, x.size, sd[name], rho)

    t = car.t
    log = Log(channels={}, format="simulated", paths=[], meta={})
    log.add("normal_load", t, noisy("normal_load", car.W))
    log.add("wheel_torque", t, noisy("wheel_torque", tr.T_shaft))
    log.add("sinkage", t, noisy("sinkage", tr.z))
    log.add("wheel_omega", t, noisy("wheel_omega", car.omega))
    log.add("carriage_speed", t, noisy("carriage_speed", car.V))
    log.add("drawbar_pull", t, noisy("drawbar_pull", tr.DP))
    log.add("motor_current", t, noisy("motor_current", tr.current))
    log.add("motor_temperature", t, noisy("motor_temperature", tr.temp))
    log.add("run", t, car.run)
    if tr.battery is not None:
        # Own noise stream: the other channels stay as they are without the effect.
        log.add("battery_voltage", t, tr.battery + np.random.default_rng([int(seed), 16]).normal(
            0.0, 0.01, t.size), unit="V")
    return log


def simulate_testbed(soil: str | Soil = "dry_sand", loads: Sequence[float] = DEFAULT_LOADS,
                     slip_range: tuple[float, float] = (0.05, 0.7), seed: int = 0,
                     effects: Sequence[tuple[str, dict[str, float]]] = (), rate_hz: float = 10.0,
                     duration: float = 30.0, wheel_radius: float = 0.1, wheel_width: float = 0.1,
                     carriage_speed: float = 0.05, c1: float = DEFAULT_C1, c2: float = DEFAULT_C2,
                     sweep: str = "triangle", noise: dict[str, float] | None = None,
                     noise_scale: float = 1.0, run_gap: float = 5.0,
                     load_variation: float = 0.01,
                     noise_correlation_s: float = NOISE_CORRELATION_S,
                     run_speeds: Sequence[float] | None = None) -> tuple[Log, dict[str, Any]]:
    """Simulated testbed log (one run per load, ``duration`` s each) and its truth dict.

    ``run_speeds``: a carriage speed per run (m/s) instead of ``carriage_speed`` for all, as a
    campaign that varies the slip velocity apart from the slip does (rate-dependent shear)."""
    soil_obj = get_soil(soil)
    lo, hi = float(slip_range[0]), float(slip_range[1])
    _check(rate_hz, lo, hi, loads, duration, wheel_radius, wheel_width, carriage_speed)
    eff = _effect_params(effects)
    sd, noise_scale = _noise_sd(effects, noise, noise_scale)
    wheel = Wheel(float(wheel_radius), float(wheel_width))
    dt = 1.0 / rate_hz
    # AR(1) sensor noise with this correlation time; 0 gives white noise.
    rho = math.exp(-dt / noise_correlation_s) if noise_correlation_s > 0 else 0.0
    rng = np.random.default_rng(seed)

    n_run = int(round(duration * rate_hz))
    plans = [RunPlan(f"run{k + 1:02d}", float(w), k * (duration + run_gap), n_run)
             for k, w in enumerate(loads)]
    speeds = [float(carriage_speed)] * len(plans) if run_speeds is None else [float(v) for v in run_speeds]
    if len(speeds) != len(plans) or any(not (v > 0) for v in speeds):
        raise UsageError(f"run speeds must be {len(plans)} positive values (one per load)")
    car = _carriage(plans, lo, hi, sweep, speeds, wheel.radius, dt, rng, load_variation, rho)
    z_true, T_true, DP_true = _forces(car, soil_obj, wheel, c1, c2, eff)
    drive = dict(DEFAULT_DRIVE)
    alpha = eff["temperature-torque"]["alpha"] if "temperature-torque" in eff else 0.0
    theta0 = eff.get("temperature-torque", {}).get("theta0", 25.0)
    T_shaft, current, temp = _drive(car, plans, T_true, eff, drive, alpha, theta0)
    battery = None
    if "battery-sag" in eff:
        battery = _battery_voltage(np.random.default_rng([int(seed), 15]), plans, car.t, current)
        DP_true = DP_true + eff["battery-sag"]["a"] * (battery - eff["battery-sag"]["v_ref"]) * car.W
    if "slip-drag" in eff:
        DP_true = DP_true - eff["slip-drag"]["c"] * fx.slip_velocity(wheel.radius, car.omega, car.slip) ** 2
    log = _log(car, _Truth(z_true, T_shaft, DP_true, current, temp, battery), sd, rng, rho, seed)

    truth: dict[str, Any] = {
        "scenario": "testbed",
        "seed": int(seed),
        "soil_name": soil_obj.name,
        "soil": soil_obj.to_dict(),
        "wheel": wheel.to_dict(),
        "geometry": {"wheel_radius": wheel.radius, "wheel_width": wheel.width},
        "c1": float(c1), "c2": float(c2), "theta2": 0.0,
        "carriage_speed": float(carriage_speed) if run_speeds is None else speeds,
        "rate_hz": float(rate_hz),
        "slip_range": [lo, hi], "sweep": sweep,
        "effects": [{"name": k, "params": v} for k, v in eff.items()],
        "noise_scale": float(noise_scale),
        "noise": {"sd": sd, "model": "AR(1)" if rho > 0 else "white",
                  "correlation_time_s": noise_correlation_s, "rho": rho,
                  "load_variation": load_variation},
        "current_to_torque": {"kt": drive["kt"], "i0": drive["i0"],
                              "alpha_per_K": alpha, "theta0_degC": theta0},
        "thermal": {k: drive[k] for k in ("r_winding", "r_thermal", "c_thermal", "ambient")},
        "runs": [{"run": p.run, "load_n": p.load, "t_start": p.t0, "t_end": p.t0 + (p.n - 1) * dt,
                  "samples": p.n} for p in plans],
    }
    log.meta["truth"] = truth
    # What the testbed's owner knows (goes to the <log>.meta.json file analyses read); the soil,
    # the effects and every other answer stay in the truth sidecar, for scoring only.
    log.meta["geometry"] = dict(truth["geometry"])
    log.meta["metadata"] = {"vehicle": "single-wheel testbed",
                            "drive": {"torque_constant": drive["kt"], "current_offset": drive["i0"]}}
    log.run = f"testbed-{soil_obj.name}"
    return log, truth


__all__ = ["simulate_testbed", "DEFAULT_NOISE", "EFFECT_DEFAULTS", "DEFAULT_LOADS", "ar1_noise",
           "slip_profile"]
