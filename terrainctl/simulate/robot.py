"""Skid-steer robot manoeuvres for MCR analysis (Ojeda, Borenstein, Witus 2005; methods.md 1).

A Pioneer 2-AT-like or Husky-like robot drives a VFR, FSP or slow spiral manoeuvre on one
terrain. The chain, per sample on a uniform grid at ``rate_hz``:

1. command: the manoeuvre's rate of turn, sent at the robot's command rate (10 Hz on the P2AT)
   with its resolution (1 deg/s), held between commands;
2. rate tracking: a second-order low-pass (natural frequency = the robot's tracking bandwidth,
   ~1.5 Hz on the P2AT, damping 0.7): above it the robot hardly reacts;
3. current per side: I = I0 + I_max(v) (1 - exp(-|w|/K)), the terrain's MCR curve, plus a
   breakaway term when starting from standstill, lower current on decreasing |w| (hysteresis), the outer side
   drawing a little more than the inner, and white sensor noise (terrain-dependent: gravel ~2x);
4. encoders: w_odo = w (1 - s(f)) with s(f) = s0 - s1 f, so w_gyro - w_odo = w s(f) > 0 (skid)
   at low command frequency and < 0 (slip) at high, and < 0 at all frequencies on sand; wheel
   speeds are quantized through encoder ticks;
5. IMU: gyro (bias, noise), accelerometer (speed change, centripetal, terrain vibration);
6. optional effects (``effects=[(name, {param: value})]``), each documented in
   docs/simulate-robot.md with its equation and implemented as one small function in
   robot_effects.py, applied at its stage of the chain.

The manoeuvre programmes and the truth intervals they give are in manoeuvres.py.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..errors import UsageError
from ..log import Log
from .manoeuvres import Programme, command, programme, true_holds, true_rises
from .robot_effects import (
    EFFECT_ALIASES,
    EFFECTS,
    Motion,
    at_stage,
    dropouts,
    reference_speed,
    resolve_effects,
    start_temperature,
)

# the effect table and its resolution live in robot_effects; they are re-exported here for the
# CLI and for callers that know the simulator by this module
__all__ = ["DEG", "EFFECTS", "EFFECT_ALIASES", "MANOEUVRES", "ROBOTS", "TERRAINS", "VFR_DEFAULTS",
           "RobotParams", "TerrainParams", "resolve_effects", "resolve_terrain", "simulate_robot"]

GRAVITY = 9.80665
DEG = math.pi / 180.0


@dataclass(frozen=True)
class RobotParams:
    name: str
    wheel_radius: float        # m
    track_physical: float      # m, distance between left and right wheel centre lines
    track_effective: float     # m, B_eff in w_odo = (v_r - v_l) / B_eff (skid-steer calibration)
    ticks_per_rev: int         # encoder ticks per wheel revolution
    bandwidth_hz: float        # rate-tracking natural frequency
    damping: float
    cmd_rate_hz: float         # commands per second
    rate_resolution: float     # rad/s, command resolution
    speed_tau_s: float         # linear-speed first-order lag
    current_scale: float       # multiplies the (P2AT-scale) terrain currents
    breakaway_current: float   # A, extra current to break static friction after a rest
    hysteresis: float          # fraction of the curve lost on decreasing |w|
    side_asymmetry: float      # outer side draws (1 + a), inner (1 - a)
    gyro_noise: float          # rad/s per sample
    default_speed: float       # m/s
    wheel_rate_hz: float | None  # wheel/current topic rate (None: rate_hz)
    battery_v0: float          # V
    battery_r: float           # ohm, internal resistance
    motor_r: float             # ohm, winding resistance (heating)
    thermal_r: float           # degC/W
    thermal_tau_s: float       # s

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


ROBOTS: dict[str, RobotParams] = {
    "p2at": RobotParams("p2at", wheel_radius=0.11, track_physical=0.40, track_effective=0.60,
                        ticks_per_rev=6600, bandwidth_hz=1.5, damping=0.7, cmd_rate_hz=10.0,
                        rate_resolution=1.0 * DEG, speed_tau_s=0.2, current_scale=1.0,
                        breakaway_current=1.2, hysteresis=0.25, side_asymmetry=0.05,
                        gyro_noise=0.005, default_speed=0.1, wheel_rate_hz=None,
                        battery_v0=13.0, battery_r=0.05, motor_r=0.7, thermal_r=3.0,
                        thermal_tau_s=600.0),
    "husky": RobotParams("husky", wheel_radius=0.13, track_physical=0.555, track_effective=1.1,
                         ticks_per_rev=78 * 4 * 250, bandwidth_hz=1.0, damping=0.8,
                         cmd_rate_hz=20.0, rate_resolution=0.01, speed_tau_s=0.4,
                         current_scale=4.0, breakaway_current=5.0, hysteresis=0.2,
                         side_asymmetry=0.08, gyro_noise=0.003, default_speed=0.3,
                         wheel_rate_hz=6.5, battery_v0=26.0, battery_r=0.03, motor_r=0.46,
                         thermal_r=1.5, thermal_tau_s=900.0),
}


@dataclass(frozen=True)
class TerrainParams:
    name: str
    i0: float        # A per side at zero rate of turn (P2AT scale)
    i_max: float     # A per side
    k: float         # rad/s
    noise: float     # A, current noise std per side per sample
    skid0: float     # s(0): w_diff / w at zero command frequency
    slip_slope: float  # 1/Hz: s(f) = skid0 - slip_slope f
    vibration: float   # m/s^2 RMS vertical acceleration at 0.1 m/s

    def slip_ratio(self, f: np.ndarray | float) -> np.ndarray:
        return self.skid0 - self.slip_slope * np.asarray(f, dtype=np.float64)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# Pavement and grass differ clearly; dirt, gravel and sand overlap (paper, Fig 13); gravel's
# current noise is ~2x sand/dirt and dirt is the quietest (Figs 14-15); sand slips at all
# command frequencies, the others skid below ~0.9-1.1 Hz and slip above (Fig 16).
TERRAINS: dict[str, TerrainParams] = {
    "pavement": TerrainParams("pavement", 0.60, 2.60, 0.30, 0.080, 0.160, 0.160, 0.25),
    "wet_pavement": TerrainParams("wet_pavement", 0.55, 2.00, 0.22, 0.080, 0.130, 0.150, 0.25),
    "grass": TerrainParams("grass", 0.90, 1.40, 0.38, 0.100, 0.180, 0.170, 0.80),
    "dirt": TerrainParams("dirt", 0.80, 2.00, 0.28, 0.065, 0.150, 0.150, 0.55),
    "gravel": TerrainParams("gravel", 0.85, 2.10, 0.30, 0.140, 0.170, 0.160, 1.60),
    "sand": TerrainParams("sand", 1.00, 1.90, 0.26, 0.070, -0.050, 0.040, 0.70),
}
TERRAIN_ALIASES = {"wet-pavement": "wet_pavement", "asphalt": "pavement", "loose_sand": "sand",
                   "loose-sand": "sand", "soil": "dirt"}

MANOEUVRES = ("vfr", "fsp", "spiral")
VFR_DEFAULTS = {"t0": 2.0, "dt": 0.1, "t_min": 0.4}
HYSTERESIS_TAU_S = 0.1
T_AMBIENT = 25.0  # degC
# one independent stream per noise source: switching an effect on leaves every other signal's
# noise unchanged, so same-seed runs with and without it differ only by the effect
STREAMS = ("ticks", "current", "bias", "gyro", "vibration", "battery", "temperature",
           "dropouts_imu", "dropouts_wheels")


def resolve_terrain(name: str) -> TerrainParams:
    key = TERRAIN_ALIASES.get(name.lower(), name.lower())
    if key not in TERRAINS:
        raise UsageError(f"unknown terrain {name!r}; known: {', '.join(TERRAINS)}")
    return TERRAINS[key]


# ---------------------------------------------------------------------------------------------
# the simulation, one stage of the chain per function


@dataclass(frozen=True)
class _Kinematics:
    """Commands (at the command rate) and the robot's true motion (on the simulation grid)."""
    t: np.ndarray
    dt: float
    cmd_t: np.ndarray
    cmd_q: np.ndarray      # rate command after the resolution, rad/s
    cmd_v: np.ndarray      # speed command, m/s
    w: np.ndarray          # true rate of turn, rad/s
    v: np.ndarray          # true linear speed, m/s
    f_cmd: np.ndarray      # command frequency held on the grid, Hz


@dataclass(frozen=True)
class _Wheels:
    """The wheel topic: encoder speeds, odometry, logged currents (at the wheel rate)."""
    t: np.ndarray
    rate_hz: float
    speed_l: np.ndarray
    speed_r: np.ndarray
    odom: np.ndarray
    current_l: np.ndarray
    current_r: np.ndarray
    current_noise: float   # A, std per side


def _speeds(manoeuvre: str, rp: RobotParams, speed: float | Sequence[float] | None) -> list[float]:
    if speed is None:
        return [rp.default_speed if manoeuvre != "spiral" else 2 * rp.default_speed]
    if isinstance(speed, (int, float)):
        return [float(speed)]
    return [float(s) for s in speed]


def _check(rp: RobotParams, speeds: list[float], rate_hz: float, amplitude: float,
           duration: float | None, vfr: dict[str, float]) -> None:
    if not speeds or any(not (s > 0) for s in speeds):
        raise UsageError("speeds must be > 0 m/s")
    if not rate_hz > 0 or rate_hz < 2 * rp.cmd_rate_hz:
        raise UsageError(f"rate_hz must be >= {2 * rp.cmd_rate_hz:g} Hz")
    if not amplitude > 0:
        raise UsageError("amplitude must be > 0")
    if duration is not None and not duration > 0:
        raise UsageError("duration must be > 0 s")
    if vfr["t0"] <= 0 or vfr["t_min"] <= 0 or vfr["dt"] < 0:
        raise UsageError("VFR periods must be > 0 and the period step >= 0")


def _kinematics(prog: Programme, rp: RobotParams, rate_hz: float) -> _Kinematics:
    """Steps 1-2: the command at the command rate and resolution, held between commands, and
    the rate tracking (second-order low-pass at the robot's bandwidth)."""
    n = int(round(prog.end_s * rate_hz))
    t = np.arange(n) / rate_hz
    dt = 1.0 / rate_hz
    cmd_t = np.arange(int(np.ceil(prog.end_s * rp.cmd_rate_hz))) / rp.cmd_rate_hz
    cmd_raw, cmd_v, cmd_f = command(prog, cmd_t)
    cmd_q = np.round(cmd_raw / rp.rate_resolution) * rp.rate_resolution
    hold_idx = np.clip(np.floor(t * rp.cmd_rate_hz + 1e-9).astype(int), 0, cmd_t.size - 1)
    wn = 2 * np.pi * rp.bandwidth_hz
    from scipy import signal  # lazy: keeps `terrainctl --help` fast
    bz, az = signal.bilinear([wn * wn], [1.0, 2 * rp.damping * wn, wn * wn], fs=rate_hz)
    w = signal.lfilter(bz, az, cmd_q[hold_idx])
    a_v = np.exp(-dt / rp.speed_tau_s)
    v = signal.lfilter([1 - a_v], [1, -a_v], cmd_v[hold_idx], zi=[0.0])[0]  # starts from standstill
    return _Kinematics(t, dt, cmd_t, cmd_q, cmd_v, w, np.maximum(v, 0.0), cmd_f[hold_idx])


def _hysteresis_drop(aw: np.ndarray, dt: float) -> np.ndarray:
    """D(t) in [0, 1): on decreasing |w| the shear path differs and the current drops by a
    fraction; the drop builds up as the contact shear reverses (time constant HYSTERESIS_TAU_S
    after the peak) and vanishes as soon as |w| grows again, so constant-rate holds and rises
    sit on the increasing-rate curve."""
    falling = np.gradient(aw, dt) < -0.05  # rad/s^2: a settling tail that creeps down is not a reversal
    idx = np.arange(aw.size)
    run_start = np.maximum.accumulate(np.where(falling & ~np.concatenate(([False], falling[:-1])),
                                               idx, 0))
    return np.where(falling, -np.expm1(-(idx - run_start + 1) * dt / HYSTERESIS_TAU_S), 0.0)


def _breakaway(aw: np.ndarray, v: np.ndarray, dt: float, current: float) -> np.ndarray:
    """Breakaway from standstill (|w| < 0.02 rad/s and v < 0.01 m/s for >= 0.5 s): decays over
    0.3 s of motion; a robot already rolling straight has no static friction left to break."""
    n = aw.size
    moving = (aw >= 0.02) | (v >= 0.01)
    idx = np.arange(n)
    last_still = np.maximum.accumulate(np.where(~moving, idx, -1))
    still_len = np.zeros(n)
    # length of the most recent still run (the one ending at last_still)
    starts_still = np.flatnonzero(~moving & np.concatenate(([True], moving[:-1])))
    ends_still = np.flatnonzero(~moving & np.concatenate((moving[1:], [True])))
    if starts_still.size:
        lens = (ends_still - starts_still + 1) * dt
        if starts_still[0] == 0:
            lens[0] = np.inf  # the robot stood still before the log began
        which = np.searchsorted(ends_still, np.maximum(last_still, 0), side="left")
        which = np.clip(which, 0, lens.size - 1)
        still_len = np.where(last_still >= 0, lens[which], 0.0)
    since = (idx - last_still) * dt
    return np.where(moving & (still_len >= 0.5), current * np.exp(-since / 0.3), 0.0)


def _motor_current(m: _Kinematics, rp: RobotParams, tp: TerrainParams,
                   eff: dict[str, dict[str, Any]]) -> np.ndarray:
    """Step 3: the terrain's MCR curve with hysteresis and breakaway, plus the additive terms
    of the effects at the "current" stage (A, the mean of the two sides)."""
    scale = rp.current_scale
    i0, k_w = tp.i0 * scale, tp.k
    i_max_v = at_stage(eff, "i_max", tp.i_max * scale, np.maximum(m.v, 0.02), rp.default_speed)
    aw = np.abs(m.w)
    curve = i0 + i_max_v * (1.0 - np.exp(-aw / k_w))
    current = i0 + (curve - i0) * (1.0 - rp.hysteresis * _hysteresis_drop(aw, m.dt))
    current = current + _breakaway(aw, m.v, m.dt, rp.breakaway_current)
    return at_stage(eff, "current", current, Motion(m.w, m.dt, scale))


def _sides(m: _Kinematics, rp: RobotParams, eff: dict[str, dict[str, Any]],
           current: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Motor temperature (first-order thermal model from the winding losses), the torque stage
    (K_t falls when hot), and the current per side (the outer side, right on a left turn,
    draws a little more) as the sensors log it. Returns (temperature, left, right)."""
    from scipy import signal  # lazy: keeps `terrainctl --help` fast
    t_start = start_temperature(eff, T_AMBIENT)
    power = 2.0 * rp.motor_r * current ** 2
    a_th = np.exp(-m.dt / rp.thermal_tau_s)
    temp = signal.lfilter([1 - a_th], [1, -a_th], T_AMBIENT + rp.thermal_r * power,
                          zi=[a_th * t_start])[0]
    current = at_stage(eff, "torque", current, temp)
    asym = rp.side_asymmetry * np.tanh(m.w / 0.05)
    left = at_stage(eff, "sensor", current * (1.0 - asym), temp)
    right = at_stage(eff, "sensor", current * (1.0 + asym), temp)
    return temp, left, right


def _wheels(m: _Kinematics, rp: RobotParams, tp: TerrainParams, end_s: float, rate_hz: float,
            currents: tuple[np.ndarray, np.ndarray], noise_scale: float,
            rngs: dict[str, np.random.Generator]) -> _Wheels:
    """Step 4: encoders (w_odo misses the skid, s > 0, or overshoots on slip, s < 0; wheel
    distances quantized to ticks with a random phase) and the logged side currents."""
    w_odo_true = m.w * (1.0 - tp.slip_ratio(m.f_cmd))
    vl = m.v - 0.5 * rp.track_effective * w_odo_true
    vr = m.v + 0.5 * rp.track_effective * w_odo_true
    tick = 2 * np.pi * rp.wheel_radius / rp.ticks_per_rev
    wheel_rate = rp.wheel_rate_hz or rate_hz
    tw = np.arange(int(np.floor(end_s * wheel_rate))) / wheel_rate
    dist_l = np.concatenate(([0.0], np.cumsum(vl[:-1]) * m.dt))
    dist_r = np.concatenate(([0.0], np.cumsum(vr[:-1]) * m.dt))
    tick_phase_l, tick_phase_r = rngs["ticks"].uniform(0, 1, 2)
    ticks_l = np.floor(np.interp(tw, m.t, dist_l) / tick + tick_phase_l)
    ticks_r = np.floor(np.interp(tw, m.t, dist_r) / tick + tick_phase_r)
    dtw = 1.0 / wheel_rate
    # a speed over the last interval: the mean over the period before its stamp
    ws_l = np.concatenate(([m.v[0]], np.diff(ticks_l) * tick / dtw))
    ws_r = np.concatenate(([m.v[0]], np.diff(ticks_r) * tick / dtw))
    cur_noise = tp.noise * rp.current_scale * noise_scale
    cl = np.interp(tw, m.t, currents[0]) + rngs["current"].normal(0.0, cur_noise, tw.size)
    cr = np.interp(tw, m.t, currents[1]) + rngs["current"].normal(0.0, cur_noise, tw.size)
    return _Wheels(tw, float(wheel_rate), ws_l, ws_r, (ws_r - ws_l) / rp.track_effective,
                   cl, cr, float(cur_noise))


def _imu(m: _Kinematics, rp: RobotParams, tp: TerrainParams, eff: dict[str, dict[str, Any]],
         noise_scale: float, rngs: dict[str, np.random.Generator]) -> dict[str, np.ndarray]:
    """Step 5: gyro (bias, noise) and accelerometer (speed change, centripetal, terrain
    vibration scaled by sqrt(v / 0.1 m/s)); the draws of each stream keep their order."""
    n = m.t.size
    bias = at_stage(eff, "gyro_bias", np.zeros(n), rngs["bias"], m.dt)
    vib = tp.vibration * np.sqrt(np.maximum(m.v, 0.0) / 0.1) * noise_scale
    vib_rng = rngs["vibration"]
    return {"gyro_x": vib_rng.normal(0.0, 0.1 * vib + 0.002, n),
            "gyro_y": vib_rng.normal(0.0, 0.1 * vib + 0.002, n),
            "gyro_z": m.w + bias + rngs["gyro"].normal(0.0, rp.gyro_noise * noise_scale, n),
            "accel_x": np.gradient(m.v, m.dt) + vib_rng.normal(0.0, 0.4 * vib + 0.02, n),
            "accel_y": m.v * m.w + vib_rng.normal(0.0, 0.4 * vib + 0.02, n),
            "accel_z": GRAVITY + vib_rng.normal(0.0, vib + 0.02, n)}


def _log(run: str, m: _Kinematics, imu: dict[str, np.ndarray], wh: _Wheels, housekeeping:
         dict[str, np.ndarray], t_imu: np.ndarray, drops: Any, rp: RobotParams,
         tp: TerrainParams) -> Log:
    log = Log({}, format="simulated", paths=[], run=run)
    log.add("cmd_yaw_rate", m.cmd_t, m.cmd_q, source="cmd_vel")
    log.add("cmd_speed", m.cmd_t, m.cmd_v, source="cmd_vel")
    ti = t_imu[drops.keep_imu]
    for name in ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"):
        log.add(name, ti, imu[name][drops.keep_imu], source="imu")
    twk = wh.t[drops.keep_wheels]
    for name, arr in (("wheel_speed_l", wh.speed_l), ("wheel_speed_r", wh.speed_r),
                      ("odom_yaw_rate", wh.odom), ("motor_current_l", wh.current_l),
                      ("motor_current_r", wh.current_r),
                      ("motor_temperature", housekeeping["motor_temperature"]),
                      ("battery_voltage", housekeeping["battery_voltage"])):
        log.add(name, twk, arr[drops.keep_wheels], source="wheels")
    log.add("terrain", m.cmd_t, np.array([tp.name] * m.cmd_t.size, dtype=object), source="truth")
    log.meta["geometry"] = dict(_geometry(rp))
    # the currents are the model's value at the stamp (step 3, sampled in _wheels): how its current
    # sensor reports is what an owner knows of the robot, so the log says so (docs/profiles.md)
    log.meta["metadata"] = {"vehicle": rp.name, "sensors": {"current_window": "instant"}}
    return log


def _geometry(rp: RobotParams) -> dict[str, float]:
    return {"wheel_radius": rp.wheel_radius, "track_width": rp.track_effective,
            "track_physical": rp.track_physical}


def _by_speed(prog: Programme, speeds: list[float], rp: RobotParams, tp: TerrainParams,
              eff: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Each speed group's span and MCR curve (I_max at the group's speed)."""
    i_max_ref = tp.i_max * rp.current_scale
    groups = []
    for v_g in speeds:
        bl = [b for b in prog.blocks if b["speed"] == v_g]
        if not bl:
            continue
        imax_g = at_stage(eff, "i_max", i_max_ref, v_g, rp.default_speed)
        groups.append({"speed": v_g, "start_s": float(bl[0]["start"]),
                       "end_s": float(min(bl[-1]["end"], prog.end_s)),
                       "i_max": float(imax_g), "k": tp.k, "i0": float(tp.i0 * rp.current_scale)})
    return groups


def _truth(prog: Programme, m: _Kinematics, wh: _Wheels, rp: RobotParams, tp: TerrainParams,
           eff: dict[str, dict[str, Any]], run: dict[str, Any], clock_offset: float,
           drops: Any) -> dict[str, Any]:
    """The answers (``<log>.truth.json``); ``run`` holds the arguments of simulate_robot."""
    scale = rp.current_scale
    v_ref = reference_speed(eff.get("speed-dependence"), rp.default_speed)
    truth: dict[str, Any] = {
        "scenario": "robot", "manoeuvre": run["manoeuvre"], "robot": rp.to_dict(),
        "terrain": tp.name, "seed": int(run["seed"]), "rate_hz": float(run["rate_hz"]),
        "wheel_rate_hz": wh.rate_hz, "duration_s": float(prog.end_s),
        "speeds": run["speeds"], "amplitude": float(run["amplitude"]),
        "mcr": {"i0": float(tp.i0 * scale), "i_max": float(tp.i_max * scale), "k": float(tp.k),
                "noise_std_side": wh.current_noise,
                # the fit averages left and right: independent noise shrinks by sqrt(2)
                "noise_std_mean": float(wh.current_noise / np.sqrt(2.0)),
                "v_ref": float(v_ref)},
        "by_speed": _by_speed(prog, run["speeds"], rp, tp, eff),
        "terrains": {name: tpar.to_dict() for name, tpar in TERRAINS.items()},
        "slip": {"skid0": tp.skid0, "slip_slope": tp.slip_slope,
                 "definition": "w_gyro - w_odo = w * (skid0 - slip_slope * f_cmd)"},
        "effects": [{"name": k, "params": dict(p)} for k, p in eff.items()],
        "geometry": _geometry(rp),
        "clock_offset_s": clock_offset,
        "dropouts": drops.intervals,
        "terrain_intervals": [{"start_s": 0.0, "end_s": float(prog.end_s), "terrain": tp.name,
                               "side": s} for s in ("l", "r")],
        "blocks": [{"kind": b["kind"], "start_s": float(b["start"]),
                    "turn_start_s": float(b["turn_start"]), "turn_end_s": float(b["turn_end"]),
                    "end_s": float(b["end"]), "speed": float(b["speed"])} for b in prog.blocks],
    }
    if run["manoeuvre"] == "vfr":
        truth["vfr"] = {**run["vfr"], "periods": [float(x) for x in prog.blocks[0]["periods"]]}
        truth["segments"] = true_rises(m.t, m.w, prog, run["amplitude"])
    else:
        settle = 3.0 / (2 * np.pi * rp.bandwidth_hz * rp.damping)
        truth["holds"] = true_holds(prog, m.t, m.w, settle)
        truth["segments"] = truth["holds"]
    return truth


def simulate_robot(manoeuvre: str = "vfr", robot: str = "p2at", terrain: str = "grass",
                   speed: float | Sequence[float] | None = None, duration: float | None = None,
                   seed: int = 0, effects: Sequence[tuple[str, dict[str, float]]] | None = None,
                   rate_hz: float = 100.0, amplitude: float = 45.0 * DEG,
                   vfr_t0: float = VFR_DEFAULTS["t0"], vfr_dt: float = VFR_DEFAULTS["dt"],
                   vfr_t_min: float = VFR_DEFAULTS["t_min"], hold_s: float | None = None,
                   steps: int | None = None) -> tuple[Log, dict[str, Any]]:
    """Simulate one manoeuvre log and its truth.

    ``speed``: one speed or several (one speed group each, driven one after the other).
    ``duration``: None = one manoeuvre per speed; else the manoeuvre repeats until ``duration``
    seconds (split evenly between speed groups), e.g. an hour for benchmarks.
    ``amplitude``: rad/s (VFR amplitude, top rate of FSP/spiral).
    """
    if manoeuvre not in MANOEUVRES:
        raise UsageError(f"manoeuvre must be one of {', '.join(MANOEUVRES)}, not {manoeuvre!r}")
    if robot not in ROBOTS:
        raise UsageError(f"robot must be one of {', '.join(ROBOTS)}, not {robot!r}")
    rp = ROBOTS[robot]
    tp = resolve_terrain(terrain)
    speeds = _speeds(manoeuvre, rp, speed)
    vfr = {"t0": vfr_t0, "dt": vfr_dt, "t_min": vfr_t_min}
    _check(rp, speeds, rate_hz, amplitude, duration, vfr)
    eff = resolve_effects(effects)
    rngs = {name: np.random.default_rng(child) for name, child in
            zip(STREAMS, np.random.SeedSequence(seed).spawn(len(STREAMS)))}

    prog = programme(manoeuvre, speeds, amplitude, duration, vfr, hold_s, steps)
    m = _kinematics(prog, rp, rate_hz)
    temp, cur_l, cur_r = _sides(m, rp, eff, _motor_current(m, rp, tp, eff))
    noise_scale = at_stage(eff, "noise", 1.0)
    wh = _wheels(m, rp, tp, prog.end_s, rate_hz, (cur_l, cur_r), noise_scale, rngs)
    imu = _imu(m, rp, tp, eff, noise_scale, rngs)
    # 6. housekeeping on the wheel topic, and the sensor effects on the recorded topics
    housekeeping = {
        "battery_voltage": rp.battery_v0 - rp.battery_r * (wh.current_l + wh.current_r)
        - 1e-4 * wh.t + rngs["battery"].normal(0.0, 0.01, wh.t.size),
        "motor_temperature": np.interp(wh.t, m.t, temp)
        + rngs["temperature"].normal(0.0, 0.05, wh.t.size)}
    clock_offset = at_stage(eff, "clock", 0.0)
    drops = dropouts(eff, rngs["dropouts_imu"], rngs["dropouts_wheels"], m.t, wh.t)
    log = _log(f"sim-{robot}-{manoeuvre}-{tp.name}-s{seed}", m, imu, wh, housekeeping,
               m.t + clock_offset, drops, rp, tp)
    run = {"manoeuvre": manoeuvre, "seed": seed, "rate_hz": rate_hz, "speeds": speeds,
           "amplitude": amplitude, "vfr": vfr}
    return log, _truth(prog, m, wh, rp, tp, eff, run, clock_offset, drops)
