"""The robot simulator's switchable effects (docs/simulate-robot.md, "Effects"): one small function
per effect, and the registry that says at which stage of the signal chain in ``robot.py`` each one
acts.

A stage passes one value through the hooks of the effects that are switched on, in registry
order (fixed, whatever order the user gave them in, so that the floating-point sums and the
bytes of a log do not depend on it). Each effect that draws random numbers draws from its own
stream, so switching it on leaves every other signal's noise unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import UsageError

# What each stage's hook takes and returns (``p`` is the effect's parameters, defaults filled in).
STAGES: dict[str, str] = {
    "i_max": "(p, i_max, speed, default_speed) -> MCR saturation current at that speed (A)",
    "current": "(p, current, motion) -> motor current with the effect's term added (A)",
    "torque": "(p, current, temperature) -> current for the same torque at that temperature (A)",
    "sensor": "(p, side_current, temperature) -> the side current the sensor logs (A)",
    "noise": "(p, scale) -> factor on every sensor noise std",
    "gyro_bias": "(p, bias, rng, dt) -> gyro z bias per IMU sample (rad/s)",
    "clock": "(p, offset) -> IMU clock offset (s)",
    "dropouts": "(p, rng_imu, rng_wheels, t_imu_grid, t_wheel_grid) -> Dropouts",
}


@dataclass(frozen=True)
class Motion:
    """What the additive current terms depend on: the true rate of turn and the current scale."""
    w: np.ndarray        # rad/s
    dt: float            # s
    current_scale: float


@dataclass(frozen=True)
class Dropouts:
    keep_imu: np.ndarray     # bool per IMU sample
    keep_wheels: np.ndarray  # bool per wheel-topic sample
    intervals: dict[str, list[list[float]]]


@dataclass(frozen=True)
class RobotEffect:
    stage: str                                 # a key of STAGES
    apply: Callable[..., Any]                  # the stage's hook, signature in STAGES
    defaults: Mapping[str, float | None]


def _speed_dependence(p, i_max, speed, default_speed):
    return i_max * (reference_speed(p, default_speed) / speed) ** p["exponent"]


def _viscous(p, current, m: Motion):
    return current + p["c"] * m.current_scale * np.abs(m.w)


def _dynamics(p, current, m: Motion):
    return current + p["inertia"] * m.current_scale * np.sign(m.w) * np.gradient(m.w, m.dt)


def _temperature_torque(p, current, temp):
    # same torque needs more current when K_t falls; K_t never below a fifth of nominal
    kt_ratio = np.clip(1.0 + p["alpha"] * (temp - p["t_ref"]), 0.2, None)
    return current / kt_ratio


def _temperature_offset(p, side_current, temp):
    return side_current + p["b"] * (temp - p["t_ref"])


def _gyro_bias(p, bias, rng, dt):
    return bias + (p["bias"] + np.cumsum(rng.normal(0.0, p["drift"] * np.sqrt(dt), bias.size)))


def _noise(p, scale):
    return scale * p["scale"]


def _clock_offset(p, offset):
    return offset + float(p["offset"])


def dropout_mask(rng: np.random.Generator, t: np.ndarray, rate_per_min: float,
                 mean_s: float) -> tuple[np.ndarray, list[list[float]]]:
    """Poisson gaps over ``t`` (exponential lengths + 0.05 s): keep mask and [start, end] list."""
    span = t[-1] - t[0] if t.size else 0.0
    n = rng.poisson(rate_per_min * span / 60.0) if span > 0 else 0
    starts = np.sort(rng.uniform(t[0], t[-1], n)) if n else np.zeros(0)
    lens = rng.exponential(mean_s, n) + 0.05 if n else np.zeros(0)
    keep = np.ones(t.size, dtype=bool)
    for s, d in zip(starts, lens):
        keep[(t >= s) & (t < s + d)] = False
    return keep, [[float(s), float(s + d)] for s, d in zip(starts, lens)]


def _dropouts(p, rng_imu, rng_wheels, t, tw) -> Dropouts:
    keep_imu, imu = dropout_mask(rng_imu, t, p["rate"], p["duration"])
    keep_w, wheels = dropout_mask(rng_wheels, tw, p["rate"], p["duration"])
    return Dropouts(keep_imu, keep_w, {"imu": imu, "wheels": wheels})


# Registry order is the order of application within a stage (viscous before dynamics) and the
# order in which the motor's start temperature is looked up (the first effect with a "start").
REGISTRY: dict[str, RobotEffect] = {
    "speed-dependence": RobotEffect("i_max", _speed_dependence, {"exponent": 0.3, "v_ref": None}),
    "viscous": RobotEffect("current", _viscous, {"c": 0.6}),
    # K_t = K_t0 (1 + alpha (T - t_ref)), alpha < 0: K_t falls when hot (one sign convention
    # with the testbed simulator, the diagnose registry and methods.md 2.5)
    "temperature-torque": RobotEffect("torque", _temperature_torque,
                                      {"alpha": -0.004, "start": 60.0, "t_ref": 25.0}),
    # Off-registry (term-proposal tests): the current sensor's offset drifts with temperature,
    # I_logged = I + b (Theta - t_ref), b in A/K; start is the motor temperature at t = 0.
    "temperature-offset": RobotEffect("sensor", _temperature_offset,
                                      {"b": 0.01, "start": 60.0, "t_ref": 25.0}),
    "dynamics": RobotEffect("current", _dynamics, {"inertia": 0.08}),
    "gyro-bias": RobotEffect("gyro_bias", _gyro_bias, {"bias": 0.01, "drift": 2e-4}),
    "noise": RobotEffect("noise", _noise, {"scale": 2.0}),
    "dropouts": RobotEffect("dropouts", _dropouts, {"rate": 6.0, "duration": 0.3}),
    "clock-offset": RobotEffect("clock", _clock_offset, {"offset": 0.05}),
}
# Default parameters of each effect; "speed-dependence" v_ref = None means the robot's default.
EFFECTS: dict[str, dict[str, float | None]] = {k: dict(e.defaults) for k, e in REGISTRY.items()}
EFFECT_ALIASES = {"inertia": "dynamics", "wheel-dynamics": "dynamics",
                  "vehicle-dynamics": "dynamics", "speed": "speed-dependence",
                  "temperature": "temperature-torque", "bias": "gyro-bias",
                  "dropout": "dropouts", "clock": "clock-offset", "viscous-friction": "viscous"}


def resolve_effects(effects: Sequence[tuple[str, dict[str, float]]] | None) -> dict[str, dict[str, float]]:
    """Canonical name -> parameters with defaults filled in, in the order given."""
    out: dict[str, dict[str, float]] = {}
    for name, params in effects or []:
        key = EFFECT_ALIASES.get(name, name)
        if key not in EFFECTS:
            raise UsageError(f"unknown robot effect {name!r}; known: {', '.join(EFFECTS)}")
        unknown = set(params) - set(EFFECTS[key])
        if unknown:
            raise UsageError(f"effect {key}: unknown parameter(s) {', '.join(sorted(unknown))}; "
                             f"known: {', '.join(EFFECTS[key])}")
        merged = dict(EFFECTS[key])
        merged.update(params)
        out[key] = merged
    return out


def reference_speed(p: Mapping[str, Any] | None, default_speed: float) -> float:
    """The speed at which I_max is the terrain's (m/s): ``v_ref``, or the robot's default."""
    return p["v_ref"] if p is not None and p["v_ref"] is not None else default_speed


def at_stage(eff: Mapping[str, Mapping[str, Any]], stage: str, value: Any, *args: Any) -> Any:
    """Pass ``value`` through the ``stage`` hook of every switched-on effect, in registry order."""
    for name, spec in REGISTRY.items():
        if spec.stage == stage and name in eff:
            value = spec.apply(eff[name], value, *args)
    return value


def start_temperature(eff: Mapping[str, Mapping[str, Any]], ambient: float) -> float:
    """The motor temperature at t = 0 (degC): the first switched-on effect's ``start``."""
    return next((eff[k]["start"] for k in REGISTRY if k in eff and "start" in eff[k]), ambient)


def dropouts(eff: Mapping[str, Mapping[str, Any]], rng_imu: np.random.Generator,
             rng_wheels: np.random.Generator, t: np.ndarray, tw: np.ndarray) -> Dropouts:
    """Which IMU and wheel samples survive; none are lost unless an effect drops some (one
    effect acts at this stage: its gaps replace the empty default)."""
    out = Dropouts(np.ones(t.size, dtype=bool), np.ones(tw.size, dtype=bool), {})
    for name, spec in REGISTRY.items():
        if spec.stage == "dropouts" and name in eff:
            out = spec.apply(eff[name], rng_imu, rng_wheels, t, tw)
    return out
