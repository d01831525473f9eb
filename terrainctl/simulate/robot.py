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
   docs/simulate-robot.md with its equation.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import UsageError
from ..log import Log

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

# Default parameters of each effect; "speed-dependence" v_ref = None means the robot's default.
EFFECTS: dict[str, dict[str, float | None]] = {
    "speed-dependence": {"exponent": 0.3, "v_ref": None},
    "viscous": {"c": 0.6},
    # K_t = K_t0 (1 + alpha (T - t_ref)), alpha < 0: K_t falls when hot (one sign convention
    # with the testbed simulator, the diagnose registry and methods.md 2.5)
    "temperature-torque": {"alpha": -0.004, "start": 60.0, "t_ref": 25.0},
    # Off-registry (term-proposal tests): the current sensor's offset drifts with temperature,
    # I_logged = I + b (Theta - t_ref), b in A/K; start is the motor temperature at t = 0.
    "temperature-offset": {"b": 0.01, "start": 60.0, "t_ref": 25.0},
    "dynamics": {"inertia": 0.08},
    "gyro-bias": {"bias": 0.01, "drift": 2e-4},
    "noise": {"scale": 2.0},
    "dropouts": {"rate": 6.0, "duration": 0.3},
    "clock-offset": {"offset": 0.05},
}
EFFECT_ALIASES = {"inertia": "dynamics", "wheel-dynamics": "dynamics",
                  "vehicle-dynamics": "dynamics", "speed": "speed-dependence",
                  "temperature": "temperature-torque", "bias": "gyro-bias",
                  "dropout": "dropouts", "clock": "clock-offset", "viscous-friction": "viscous"}

VFR_DEFAULTS = {"t0": 2.0, "dt": 0.1, "t_min": 0.4}
HYSTERESIS_TAU_S = 0.1
LEAD_IN_S = 1.5   # straight driving before a manoeuvre (also lets the gyro bias be seen)
TAIL_S = 1.0


def resolve_effects(effects: Sequence[tuple[str, dict[str, float]]] | None) -> dict[str, dict[str, float]]:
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


def resolve_terrain(name: str) -> TerrainParams:
    key = TERRAIN_ALIASES.get(name.lower(), name.lower())
    if key not in TERRAINS:
        raise UsageError(f"unknown terrain {name!r}; known: {', '.join(TERRAINS)}")
    return TERRAINS[key]


# ---------------------------------------------------------------------------------------------
# manoeuvre commands (continuous-time programmes, sampled later at the command rate)


@dataclass
class _Programme:
    """Piecewise programme: each block has a speed and a rate function of time."""
    blocks: list[dict[str, Any]]
    end_s: float


def _vfr_block(t0: float, speed: float, amp: float, period0: float, dperiod: float,
               period_min: float) -> dict[str, Any]:
    periods = []
    p = period0
    while p >= period_min - 1e-12:
        periods.append(p)
        p = period0 - len(periods) * dperiod  # T = T0 - k dt (Eq 4)
        if dperiod <= 0:
            break
    starts = t0 + LEAD_IN_S + np.concatenate(([0.0], np.cumsum(periods)[:-1]))
    return {"kind": "vfr", "start": t0, "turn_start": t0 + LEAD_IN_S,
            "turn_end": float(starts[-1] + periods[-1]), "end": float(starts[-1] + periods[-1] + TAIL_S),
            "speed": speed, "amp": amp, "cycle_starts": starts, "periods": np.array(periods)}


def _steps_block(t0: float, speed: float, rates: list[float], hold: float, kind: str) -> dict[str, Any]:
    starts = t0 + LEAD_IN_S + hold * np.arange(len(rates))
    return {"kind": kind, "start": t0, "turn_start": t0 + LEAD_IN_S,
            "turn_end": float(starts[-1] + hold), "end": float(starts[-1] + hold + TAIL_S),
            "speed": speed, "rates": np.array(rates), "hold": hold, "hold_starts": starts}


def _programme(manoeuvre: str, speeds: list[float], amp: float, duration: float | None,
               vfr: dict[str, float], hold_s: float | None, steps: int | None) -> _Programme:
    def one(t0: float, v: float) -> list[dict[str, Any]]:
        if manoeuvre == "vfr":
            return [_vfr_block(t0, v, amp, vfr["t0"], vfr["dt"], vfr["t_min"])]
        if manoeuvre == "fsp":
            n = steps or 15
            hold = hold_s or 0.5
            rates = [amp * (i + 1) / n for i in range(n)]
            b1 = _steps_block(t0, v, rates, hold, "fsp")
            b2 = _steps_block(b1["end"], v, [-r for r in rates], hold, "fsp")
            return [b1, b2]
        n = steps or 15
        hold = hold_s or 5.0
        return [_steps_block(t0, v, [amp * (i + 1) / n for i in range(n)], hold, "spiral")]

    blocks: list[dict[str, Any]] = []
    t = 0.0
    per_speed = None if duration is None else duration / len(speeds)
    for v in speeds:
        t_group = t
        while True:
            new = one(t, v)
            if per_speed is not None and blocks and new[-1]["end"] > t_group + per_speed + 1e-9 \
                    and t > t_group:
                break
            blocks.extend(new)
            t = new[-1]["end"]
            if per_speed is None or t >= t_group + per_speed - 1e-9:
                break
    end = t if duration is None else min(t, duration) if duration >= t else duration
    return _Programme(blocks, float(end if duration is None else duration))


def _command(prog: _Programme, tq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous rate command, speed command and command frequency (Hz, 0 for holds) at tq."""
    rate = np.zeros_like(tq)
    speed = np.zeros_like(tq)
    freq = np.zeros_like(tq)
    for b in prog.blocks:
        inb = (tq >= b["start"]) & (tq < b["end"])
        speed[inb] = b["speed"]
        turn = (tq >= b["turn_start"]) & (tq < b["turn_end"])
        if not turn.any():
            continue
        tt = tq[turn]
        if b["kind"] == "vfr":
            k = np.searchsorted(b["cycle_starts"], tt, side="right") - 1
            ph = 2 * np.pi * (tt - b["cycle_starts"][k]) / b["periods"][k]
            rate[turn] = b["amp"] * np.sin(ph)
            freq[turn] = 1.0 / b["periods"][k]
        else:
            k = np.clip(((tt - b["turn_start"]) / b["hold"]).astype(int), 0, len(b["rates"]) - 1)
            rate[turn] = b["rates"][k]
    if prog.blocks:
        tail = tq >= prog.blocks[-1]["end"]
        speed[tail] = prog.blocks[-1]["speed"]
    return rate, speed, freq


# ---------------------------------------------------------------------------------------------
# truth: true increasing-rate intervals


def _true_rises(t: np.ndarray, w: np.ndarray, prog: _Programme, amp_cmd: float,
                cmd_t: np.ndarray, cmd_q: np.ndarray) -> list[dict[str, Any]]:
    """Zero crossing -> peak of each lobe of the noise-free rate during the VFR sweeps."""
    out: list[dict[str, Any]] = []
    dt = t[1] - t[0]
    for b in prog.blocks:
        if b["kind"] != "vfr":
            continue
        i0 = int(np.searchsorted(t, b["turn_start"]))
        i1 = min(int(np.searchsorted(t, b["end"])), t.size)
        ww = w[i0 - 1:i1] if i0 > 0 else w[i0:i1]
        tt = t[i0 - 1:i1] if i0 > 0 else t[i0:i1]
        s = np.sign(ww)
        # crossings: sign changes between consecutive samples (the start from rest counts too)
        nz = np.flatnonzero(s != 0)
        if nz.size < 2:
            continue
        flips = nz[np.flatnonzero(np.diff(s[nz]) != 0) + 1]  # first sample of each new lobe
        first = nz[0]
        lobe_starts = np.concatenate(([first], flips))
        lobe_ends = np.concatenate((flips, [ww.size]))
        half_starts = []
        for ls in lobe_starts:
            a = ls - 1
            if a >= 0 and ww[a] != 0 and ww[ls] != ww[a]:
                tz = tt[a] + (0 - ww[a]) / (ww[ls] - ww[a]) * dt
            else:
                # from rest: the rate leaves zero at the command step, the first non-zero sample
                tz = tt[ls]
            half_starts.append(tz)
        cz = b["turn_start"] + np.concatenate(
            [[cs, cs + p / 2] for cs, p in zip(b["cycle_starts"] - b["turn_start"], b["periods"])])
        cf = np.repeat(1.0 / b["periods"], 2)
        for li, (ls, le) in enumerate(zip(lobe_starts, lobe_ends)):
            seg = np.abs(ww[ls:le])
            p = ls + int(np.argmax(seg))
            if 0 < p < ww.size - 1:
                y0, y1, y2 = abs(ww[p - 1]), abs(ww[p]), abs(ww[p + 1])
                den = y0 - 2 * y1 + y2
                off = 0.5 * (y0 - y2) / den if den < 0 else 0.0
                peak_abs = y1 - 0.25 * (y0 - y2) * off
            else:
                off, peak_abs = 0.0, abs(ww[p])
            if p >= ww.size - 2:
                continue  # the block ended mid-lobe
            tz = half_starts[li]
            sign = int(np.sign(ww[ls]))
            k = int(np.searchsorted(cz, tz + 1e-9, side="right")) - 1
            # lag > quarter period: the half cycle whose sign matches
            if k >= 0 and (k % 2 == 0) != (sign > 0):
                k -= 1
            f = float(cf[k]) if 0 <= k < cf.size else float("nan")
            out.append({"start_s": float(tz), "end_s": float(tt[p] + off * dt),
                        "direction": "left" if sign > 0 else "right",
                        "peak_rate": float(sign * peak_abs), "frequency_hz": f,
                        "speed": float(b["speed"]), "followed": bool(peak_abs >= 0.5 * amp_cmd),
                        "from_yaw_rest": li == 0})
    return out


def _true_holds(prog: _Programme, t: np.ndarray, w: np.ndarray, settle: float) -> list[dict[str, Any]]:
    out = []
    for b in prog.blocks:
        if b["kind"] not in ("fsp", "spiral"):
            continue
        for s0, r in zip(b["hold_starts"], b["rates"]):
            lo, hi = s0 + settle, s0 + b["hold"]
            m = (t >= lo) & (t < hi)
            out.append({"start_s": float(lo), "end_s": float(hi), "command_rate": float(r),
                        "mean_rate": float(w[m].mean()) if m.any() else float("nan"),
                        "direction": "left" if r > 0 else "right", "speed": float(b["speed"])})
    return out


# ---------------------------------------------------------------------------------------------
# the simulation


def _dropout_mask(rng: np.random.Generator, t: np.ndarray, rate_per_min: float,
                  mean_s: float) -> tuple[np.ndarray, list[list[float]]]:
    span = t[-1] - t[0] if t.size else 0.0
    n = rng.poisson(rate_per_min * span / 60.0) if span > 0 else 0
    starts = np.sort(rng.uniform(t[0], t[-1], n)) if n else np.zeros(0)
    lens = rng.exponential(mean_s, n) + 0.05 if n else np.zeros(0)
    keep = np.ones(t.size, dtype=bool)
    for s, d in zip(starts, lens):
        keep[(t >= s) & (t < s + d)] = False
    return keep, [[float(s), float(s + d)] for s, d in zip(starts, lens)]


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
    if speed is None:
        speeds = [rp.default_speed if manoeuvre != "spiral" else 2 * rp.default_speed]
    elif isinstance(speed, (int, float)):
        speeds = [float(speed)]
    else:
        speeds = [float(s) for s in speed]
    if not speeds or any(not (s > 0) for s in speeds):
        raise UsageError("speeds must be > 0 m/s")
    if not rate_hz > 0 or rate_hz < 2 * rp.cmd_rate_hz:
        raise UsageError(f"rate_hz must be >= {2 * rp.cmd_rate_hz:g} Hz")
    if not amplitude > 0:
        raise UsageError("amplitude must be > 0")
    if duration is not None and not duration > 0:
        raise UsageError("duration must be > 0 s")
    if vfr_t0 <= 0 or vfr_t_min <= 0 or vfr_dt < 0:
        raise UsageError("VFR periods must be > 0 and the period step >= 0")
    eff = resolve_effects(effects)
    # one independent stream per noise source: switching an effect on leaves every other
    # signal's noise unchanged, so same-seed runs with and without it differ only by the effect
    streams = ("ticks", "current", "bias", "gyro", "vibration", "battery", "temperature",
               "dropouts_imu", "dropouts_wheels")
    rngs = {name: np.random.default_rng(child) for name, child in
            zip(streams, np.random.SeedSequence(seed).spawn(len(streams)))}

    prog = _programme(manoeuvre, speeds, amplitude, duration,
                      {"t0": vfr_t0, "dt": vfr_dt, "t_min": vfr_t_min}, hold_s, steps)
    n = int(round(prog.end_s * rate_hz))
    t = np.arange(n) / rate_hz
    dt = 1.0 / rate_hz

    # 1. command at the command rate and resolution, held between commands
    cmd_t = np.arange(int(np.ceil(prog.end_s * rp.cmd_rate_hz))) / rp.cmd_rate_hz
    cmd_raw, cmd_v, cmd_f = _command(prog, cmd_t)
    cmd_q = np.round(cmd_raw / rp.rate_resolution) * rp.rate_resolution
    hold_idx = np.clip(np.floor(t * rp.cmd_rate_hz + 1e-9).astype(int), 0, cmd_t.size - 1)
    w_cmd = cmd_q[hold_idx]
    v_cmd = cmd_v[hold_idx]
    f_cmd = cmd_f[hold_idx]

    # 2. rate tracking: second-order low-pass at the robot's bandwidth
    wn = 2 * np.pi * rp.bandwidth_hz
    from scipy import signal  # lazy: keeps `terrainctl --help` fast
    bz, az = signal.bilinear([wn * wn], [1.0, 2 * rp.damping * wn, wn * wn], fs=rate_hz)
    w = signal.lfilter(bz, az, w_cmd)
    a_v = np.exp(-dt / rp.speed_tau_s)
    v = signal.lfilter([1 - a_v], [1, -a_v], v_cmd, zi=[0.0])[0]  # starts from standstill
    v = np.maximum(v, 0.0)

    # 3. MCR current per side
    scale = rp.current_scale
    i0, i_max_ref, k_w = tp.i0 * scale, tp.i_max * scale, tp.k
    v_ref = rp.default_speed
    i_max_v = np.full(n, i_max_ref)
    if "speed-dependence" in eff:
        p = eff["speed-dependence"]
        v_ref = p["v_ref"] if p["v_ref"] is not None else rp.default_speed
        i_max_v = i_max_ref * (v_ref / np.maximum(v, 0.02)) ** p["exponent"]
    aw = np.abs(w)
    curve = i0 + i_max_v * (1.0 - np.exp(-aw / k_w))
    daw = np.gradient(aw, dt)
    # hysteresis: on decreasing |w| the shear path differs and the current drops by a fraction;
    # the drop builds up as the contact shear reverses (time constant HYSTERESIS_TAU_S after
    # the peak) and vanishes as soon as |w| grows again, so constant-rate holds and rises sit
    # on the increasing-rate curve
    falling = daw < -0.05  # rad/s^2: a settling tail that creeps down is not a reversal
    idx_all = np.arange(n)
    run_start = np.maximum.accumulate(np.where(falling & ~np.concatenate(([False], falling[:-1])),
                                               idx_all, 0))
    dec = np.where(falling, -np.expm1(-(idx_all - run_start + 1) * dt / HYSTERESIS_TAU_S), 0.0)
    current = i0 + (curve - i0) * (1.0 - rp.hysteresis * dec)
    # breakaway from standstill (|w| < 0.02 rad/s and v < 0.01 m/s for >= 0.5 s): decays over
    # 0.3 s of motion; a robot already rolling straight has no static friction left to break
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
    breakaway = np.where(moving & (still_len >= 0.5),
                         rp.breakaway_current * np.exp(-since / 0.3), 0.0)
    current = current + breakaway
    if "viscous" in eff:
        current = current + eff["viscous"]["c"] * scale * aw
    if "dynamics" in eff:
        current = current + eff["dynamics"]["inertia"] * scale * np.sign(w) * np.gradient(w, dt)

    # motor temperature (first-order thermal model) and the temperature-torque effect
    t_amb = 25.0
    t_start = next((eff[k]["start"] for k in ("temperature-torque", "temperature-offset")
                    if k in eff), t_amb)
    power = 2.0 * rp.motor_r * current ** 2
    a_th = np.exp(-dt / rp.thermal_tau_s)
    temp = signal.lfilter([1 - a_th], [1, -a_th], t_amb + rp.thermal_r * power,
                          zi=[a_th * t_start])[0]
    kt_ratio = np.ones(n)
    if "temperature-torque" in eff:
        p = eff["temperature-torque"]
        kt_ratio = np.clip(1.0 + p["alpha"] * (temp - p["t_ref"]), 0.2, None)
        current = current / kt_ratio  # same torque needs more current when Kt falls
    # outer side (right on a left turn) draws a little more
    asym = rp.side_asymmetry * np.tanh(w / 0.05)
    cur_l_true = current * (1.0 - asym)
    cur_r_true = current * (1.0 + asym)
    if "temperature-offset" in eff:
        p = eff["temperature-offset"]
        cur_l_true = cur_l_true + p["b"] * (temp - p["t_ref"])
        cur_r_true = cur_r_true + p["b"] * (temp - p["t_ref"])

    # 4. encoders: w_odo misses the skid (s > 0) or overshoots on slip (s < 0)
    s_ratio = tp.slip_ratio(f_cmd)
    w_odo_true = w * (1.0 - s_ratio)
    vl = v - 0.5 * rp.track_effective * w_odo_true
    vr = v + 0.5 * rp.track_effective * w_odo_true
    tick = 2 * np.pi * rp.wheel_radius / rp.ticks_per_rev
    wheel_rate = rp.wheel_rate_hz or rate_hz
    tw = np.arange(int(np.floor(prog.end_s * wheel_rate))) / wheel_rate
    dist_l = np.concatenate(([0.0], np.cumsum(vl[:-1]) * dt))
    dist_r = np.concatenate(([0.0], np.cumsum(vr[:-1]) * dt))
    tick_phase_l, tick_phase_r = rngs["ticks"].uniform(0, 1, 2)
    ticks_l = np.floor(np.interp(tw, t, dist_l) / tick + tick_phase_l)
    ticks_r = np.floor(np.interp(tw, t, dist_r) / tick + tick_phase_r)
    dtw = 1.0 / wheel_rate
    ws_l = np.concatenate(([v[0]], np.diff(ticks_l) * tick / dtw))
    ws_r = np.concatenate(([v[0]], np.diff(ticks_r) * tick / dtw))
    # a speed over the last interval belongs to the interval's middle
    odom = (ws_r - ws_l) / rp.track_effective

    noise_scale = eff["noise"]["scale"] if "noise" in eff else 1.0
    cur_noise = tp.noise * scale * noise_scale
    cl = np.interp(tw, t, cur_l_true) + rngs["current"].normal(0.0, cur_noise, tw.size)
    cr = np.interp(tw, t, cur_r_true) + rngs["current"].normal(0.0, cur_noise, tw.size)

    # 5. IMU
    bias = np.zeros(n)
    if "gyro-bias" in eff:
        p = eff["gyro-bias"]
        bias = p["bias"] + np.cumsum(rngs["bias"].normal(0.0, p["drift"] * np.sqrt(dt), n))
    gyro_z = w + bias + rngs["gyro"].normal(0.0, rp.gyro_noise * noise_scale, n)
    vib = tp.vibration * np.sqrt(np.maximum(v, 0.0) / 0.1) * noise_scale
    gyro_x = rngs["vibration"].normal(0.0, 0.1 * vib + 0.002, n)
    gyro_y = rngs["vibration"].normal(0.0, 0.1 * vib + 0.002, n)
    accel_x = np.gradient(v, dt) + rngs["vibration"].normal(0.0, 0.4 * vib + 0.02, n)
    accel_y = v * w + rngs["vibration"].normal(0.0, 0.4 * vib + 0.02, n)
    accel_z = GRAVITY + rngs["vibration"].normal(0.0, vib + 0.02, n)
    battery = rp.battery_v0 - rp.battery_r * (cl + cr) - 1e-4 * tw + rngs["battery"].normal(0.0, 0.01, tw.size)
    temp_w = np.interp(tw, t, temp) + rngs["temperature"].normal(0.0, 0.05, tw.size)

    # 6. sensor effects on the recorded topics
    t_imu = t.copy()
    clock_offset = 0.0
    if "clock-offset" in eff:
        clock_offset = float(eff["clock-offset"]["offset"])
        t_imu = t + clock_offset
    keep_imu = np.ones(n, dtype=bool)
    keep_w = np.ones(tw.size, dtype=bool)
    drops: dict[str, list[list[float]]] = {}
    if "dropouts" in eff:
        p = eff["dropouts"]
        keep_imu, drops["imu"] = _dropout_mask(rngs["dropouts_imu"], t, p["rate"], p["duration"])
        keep_w, drops["wheels"] = _dropout_mask(rngs["dropouts_wheels"], tw, p["rate"], p["duration"])

    log = Log({}, format="simulated", paths=[], run=f"sim-{robot}-{manoeuvre}-{tp.name}-s{seed}")
    log.add("cmd_yaw_rate", cmd_t, cmd_q, source="cmd_vel")
    log.add("cmd_speed", cmd_t, cmd_v, source="cmd_vel")
    ti = t_imu[keep_imu]
    for name, arr in (("gyro_x", gyro_x), ("gyro_y", gyro_y), ("gyro_z", gyro_z),
                      ("accel_x", accel_x), ("accel_y", accel_y), ("accel_z", accel_z)):
        log.add(name, ti, arr[keep_imu], source="imu")
    twk = tw[keep_w]
    for name, arr in (("wheel_speed_l", ws_l), ("wheel_speed_r", ws_r), ("odom_yaw_rate", odom),
                      ("motor_current_l", cl), ("motor_current_r", cr),
                      ("motor_temperature", temp_w), ("battery_voltage", battery)):
        log.add(name, twk, arr[keep_w], source="wheels")
    label_t = cmd_t
    log.add("terrain", label_t, np.array([tp.name] * label_t.size, dtype=object), source="truth")
    geometry = {"wheel_radius": rp.wheel_radius, "track_width": rp.track_effective,
                "track_physical": rp.track_physical}
    log.meta["geometry"] = dict(geometry)
    log.meta["metadata"] = {"vehicle": rp.name}

    settle = 3.0 / (2 * np.pi * rp.bandwidth_hz * rp.damping)
    groups = []
    for v_g in speeds:
        bl = [b for b in prog.blocks if b["speed"] == v_g]
        if not bl:
            continue
        imax_g = i_max_ref
        if "speed-dependence" in eff:
            imax_g = i_max_ref * (v_ref / v_g) ** eff["speed-dependence"]["exponent"]
        groups.append({"speed": v_g, "start_s": float(bl[0]["start"]),
                       "end_s": float(min(bl[-1]["end"], prog.end_s)),
                       "i_max": float(imax_g), "k": k_w, "i0": float(i0)})
    truth: dict[str, Any] = {
        "scenario": "robot", "manoeuvre": manoeuvre, "robot": rp.to_dict(),
        "terrain": tp.name, "seed": int(seed), "rate_hz": float(rate_hz),
        "wheel_rate_hz": float(wheel_rate), "duration_s": float(prog.end_s),
        "speeds": speeds, "amplitude": float(amplitude),
        "mcr": {"i0": float(i0), "i_max": float(i_max_ref), "k": float(k_w),
                "noise_std_side": float(cur_noise),
                # the fit averages left and right: independent noise shrinks by sqrt(2)
                "noise_std_mean": float(cur_noise / np.sqrt(2.0)),
                "v_ref": float(v_ref)},
        "by_speed": groups,
        "terrains": {name: tpar.to_dict() for name, tpar in TERRAINS.items()},
        "slip": {"skid0": tp.skid0, "slip_slope": tp.slip_slope,
                 "definition": "w_gyro - w_odo = w * (skid0 - slip_slope * f_cmd)"},
        "effects": [{"name": k, "params": dict(p)} for k, p in eff.items()],
        "geometry": geometry,
        "clock_offset_s": clock_offset,
        "dropouts": drops,
        "terrain_intervals": [{"start_s": 0.0, "end_s": float(prog.end_s), "terrain": tp.name,
                               "side": s} for s in ("l", "r")],
        "blocks": [{"kind": b["kind"], "start_s": float(b["start"]),
                    "turn_start_s": float(b["turn_start"]), "turn_end_s": float(b["turn_end"]),
                    "end_s": float(b["end"]), "speed": float(b["speed"])} for b in prog.blocks],
    }
    if manoeuvre == "vfr":
        truth["vfr"] = {"t0": vfr_t0, "dt": vfr_dt, "t_min": vfr_t_min,
                        "periods": [float(x) for x in prog.blocks[0]["periods"]]}
        truth["segments"] = _true_rises(t, w, prog, amplitude, cmd_t, cmd_q)
    else:
        truth["holds"] = _true_holds(prog, t, w, settle)
        truth["segments"] = truth["holds"]
    return log, truth
