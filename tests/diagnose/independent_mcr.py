"""An independent skid-steer robot simulator for known-answer tests of `diagnose --model mcr`.

It imports nothing of terrainctl's physics (mcr/, simulate/, terramechanics/): the motor
current comes from a skid-steer friction model written here (methods.md 1; Ojeda et al. 2005),
not from the MCR curve the estimator fits. Only the Log container (to hand the samples to the
tool as a real log would be) and the test helpers' AR(1) noise are used.

The model. Four wheels at (+-a, +-B/2) carry N = m g / 4 each. Turning at rate w, each wheel
slides sideways at a|w|; the ground resists with a regularised Coulomb friction
F = mu N (1 - exp(-a|w|/v_c)) (v_c: the terrain's characteristic slip velocity), so the
turning moment is M = 4 a F. The sides' tractive forces are F_out,in = R/2 +- M/B with the
rolling resistance R = c_rr m g, and each side's motor draws |I| = (T_nl + |F_side| r / N_g) / K_t
(no-load torque T_nl, gear N_g). The mean of the sides is then
I = i0 + I_max (1 - exp(-|w|/K_w)) with i0 = T_nl/K_t, I_max = 4 a mu N r/(B N_g K_t),
K_w = v_c/a, as long as M/B >= R/2 (below a few hundredths of a rad/s the inner side still
pulls and the mean sits at i0 + R r/(2 N_g K_t): a real kink the estimator does not model).
The yaw rate follows the command through a second-order lag integrated here; the motor
temperature follows a first-order thermal model from each run's start temperature.

Effects, each from its own mechanism (sized by ``effect_size``: the RMS change of the motor
current it causes, 0.10 = the issue's 10 %):
- speed-dependence: the friction coefficient rises as the robot rolls slower,
  mu(v) = mu (v0/v)^e with v0 = 0.2 m/s;
- viscous: a viscous lateral shear force c_v a|w| N per wheel on top of the friction;
- temperature-torque: K_t(Theta) = K_t0 (1 + alpha (Theta - 25 degC)), alpha < 0 (NdFeB).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from terrainctl.log import Log

from .helpers import ar1

G0 = 9.80665
V0_SPEED = 0.2          # m/s, reference speed of the planted speed law
THETA_REF = 25.0        # degC, reference temperature of the torque constant
EFFECTS = ("speed-dependence", "viscous", "temperature-torque")


@dataclass(frozen=True)
class McrCase:
    mass: float         # kg
    a: float            # m, half wheelbase
    track: float        # m, B
    radius: float       # m
    kt_ng: float        # N*m/A at the wheel: K_t0 N_g
    t_nl: float         # N*m at the wheel, no-load (drivetrain) torque
    mu: float
    k_w: float          # rad/s, v_c / a
    c_rr: float
    speeds: tuple[float, ...]
    manoeuvre: str      # "vfr" | "fsp"
    amplitude: float    # rad/s
    bandwidth_hz: float
    damping: float
    current_sd: float   # A per side
    rho: float          # AR(1) coefficient of the current noise at the wheel rate (0: white)
    gyro_sd: float      # rad/s
    gyro_bias: float    # rad/s
    wheel_hz: float     # current / wheel topic rate
    temp_starts: tuple[float, ...]
    rate_hz: float = 100.0

    @property
    def i_max(self) -> float:
        return 4.0 * self.a * self.mu * self.mass * G0 / 4.0 * self.radius / (self.track * self.kt_ng)

    @property
    def i0(self) -> float:
        return self.t_nl / self.kt_ng


def draw_case(rng: np.random.Generator, n_runs: int = 6) -> McrCase:
    """A robot, terrain, manoeuvre and sensor noise from the family: mass 10-60 kg, half
    wheelbase 0.1-0.3 m, track 1.2-2.4 a + 0.1 m, wheel radius 0.08-0.17 m, mu 0.3-0.9,
    K_w 0.2-0.8 rad/s, c_rr from the kink ratio (below), n_runs speeds 0.08-0.5 m/s (log-spread), VFR or FSP at
    0.6-1.4 rad/s, current noise 1-4 % of I_max, white in 30 % of the cases."""
    a = float(rng.uniform(0.1, 0.3))
    mass = float(rng.uniform(10.0, 60.0))
    speeds = np.exp(np.linspace(np.log(0.08), np.log(0.5), n_runs) + rng.uniform(-0.15, 0.15, n_runs))
    case = McrCase(
        mass=mass, a=a, track=float(a * rng.uniform(1.2, 2.4) + 0.1),
        radius=float(rng.uniform(0.08, 0.17)), kt_ng=float(rng.uniform(1.0, 5.0)),
        t_nl=float(rng.uniform(0.05, 0.4)), mu=float(rng.uniform(0.3, 0.9)),
        k_w=float(rng.uniform(0.2, 0.8)), c_rr=0.0,
        speeds=tuple(float(v) for v in rng.permutation(speeds)),
        manoeuvre="fsp" if rng.random() < 0.35 else "vfr",
        amplitude=float(rng.uniform(0.6, 1.4)), bandwidth_hz=float(rng.uniform(1.2, 2.5)),
        damping=float(rng.uniform(0.6, 0.9)), current_sd=1.0, rho=0.0,
        gyro_sd=float(rng.uniform(0.002, 0.008)), gyro_bias=float(rng.uniform(-0.01, 0.01)),
        wheel_hz=float(rng.choice([10.0, 20.0, 25.0])),
        temp_starts=tuple(float(x) for x in rng.uniform(25.0, 80.0, n_runs)))
    white = rng.random() < 0.3
    # rolling resistance from the kink ratio c_rr B / (2 a mu) = 1 - exp(-w_k/K_w) in 0.005-0.03:
    # the inner side brakes from w_k < 0.03 K_w on, inside the MCR curve's domain (a larger
    # one is a flat start the exponential does not describe: see high_rolling_resistance)
    kink = float(rng.uniform(0.005, 0.03))
    case = replace(case, c_rr=kink * 2.0 * case.a * case.mu / case.track)
    return replace(case, current_sd=float(rng.uniform(0.01, 0.04) * case.i_max),
                   rho=0.0 if white else float(rng.uniform(0.3, 0.85)))


def high_rolling_resistance(case: McrCase, kink: float = 0.2) -> McrCase:
    """The case with rolling resistance so high that the inner side pulls up to
    1 - exp(-w_k/K_w) = ``kink``: the mean current is flat below w_k, outside the MCR model."""
    return replace(case, c_rr=kink * 2.0 * case.a * case.mu / case.track)


def _command(case: McrCase, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(t, commanded rate) on the simulation grid: 2 s straight, then the manoeuvre."""
    dt = 1.0 / case.rate_hz
    lead = 2.0
    if case.manoeuvre == "vfr":
        # sinusoid whose period shrinks by 0.25 s per cycle from 4 s to 1 s (F = 1/T)
        periods = np.arange(4.0, 0.99, -0.25)
        edges = np.concatenate(([0.0], np.cumsum(periods)))
        t = np.arange(0.0, lead + edges[-1] + 1.0, dt)
        u = t - lead
        k = np.clip(np.searchsorted(edges, u, side="right") - 1, 0, periods.size - 1)
        phase = (u - edges[k]) / periods[k]
        w = np.where((u >= 0) & (u < edges[-1]), case.amplitude * np.sin(2 * math.pi * phase), 0.0)
    else:
        # FSP: the rate raised in 12 steps held 0.8-1.5 s, back to zero, then the same turning right
        hold = float(rng.uniform(0.8, 1.5))
        levels = np.linspace(case.amplitude / 12, case.amplitude, 12)
        seq = np.concatenate((levels, [0.0], -levels, [0.0]))
        t = np.arange(0.0, lead + seq.size * hold + 1.0, dt)
        j = np.floor((t - lead) / hold).astype(int)
        w = np.where((j >= 0) & (j < seq.size), seq[np.clip(j, 0, seq.size - 1)], 0.0)
    return t, w


def _track(case: McrCase, w_cmd: np.ndarray) -> np.ndarray:
    """The robot's yaw rate: w'' = wn^2 (w_cmd - w) - 2 zeta wn w', semi-implicit Euler at 10
    sub-steps per sample (wn dt / 10 < 0.02: the integration error is far below the noise)."""
    wn = 2 * math.pi * case.bandwidth_hz
    h = 1.0 / case.rate_hz / 10.0
    w = dw = 0.0
    out = np.empty(w_cmd.size)
    for k, c in enumerate(w_cmd):
        for _ in range(10):
            dw += h * (wn * wn * (c - w) - 2.0 * case.damping * wn * dw)
            w += h * dw
        out[k] = w
    return out


def _temperature(case: McrCase, start: float, t: np.ndarray, current: np.ndarray) -> np.ndarray:
    """First-order motor thermal model: tau dTheta/dt = 25 + R_th R_w I^2 - Theta, tau 600 s,
    R_th R_w 0.02 K/A^2 (the motor is hot from earlier driving and cools a little)."""
    out = np.empty(t.size)
    th = start
    for k in range(t.size):
        out[k] = th
        if k + 1 < t.size:
            th += (t[k + 1] - t[k]) / 600.0 * (25.0 + 0.02 * current[k] ** 2 - th)
    return out


def side_currents(case: McrCase, w: np.ndarray, v: np.ndarray, theta: np.ndarray,
                  effect: str | None = None, value: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free (|I_left|, |I_right|) at yaw rate w, speed v and motor temperature theta."""
    n_wheel = case.mass * G0 / 4.0
    mu = case.mu * (V0_SPEED / np.maximum(v, 0.02)) ** value if effect == "speed-dependence" else case.mu
    slide = case.a * np.abs(w)
    f_lat = mu * n_wheel * (1.0 - np.exp(-slide / (case.k_w * case.a)))
    if effect == "viscous":
        f_lat = f_lat + value * slide * n_wheel
    moment = 4.0 * case.a * f_lat
    roll = case.c_rr * case.mass * G0
    kt = case.kt_ng * (1.0 + value * (theta - THETA_REF)) if effect == "temperature-torque" else case.kt_ng
    outer = (case.t_nl + np.abs(roll / 2 + moment / case.track) * case.radius) / kt
    inner = (case.t_nl + np.abs(roll / 2 - moment / case.track) * case.radius) / kt
    left_turn = w >= 0
    return np.where(left_turn, inner, outer), np.where(left_turn, outer, inner)


def _runs(case: McrCase, seed: int, on_grid: bool = False) -> list[dict]:
    """The noise-free trajectories of every run (one speed each) on the current stamps."""
    out = []
    for k, (speed, start) in enumerate(zip(case.speeds, case.temp_starts)):
        rng = np.random.default_rng([seed, k])
        t, w_cmd = _command(case, rng)
        w = _track(case, w_cmd)
        # the wheel topic runs on its own clock: a phase against the IMU's and 0.5 ms jitter;
        # on_grid: stamps k / wheel_hz on the IMU's grid, as a simulator sharing one clock writes
        phase, jitter = rng.uniform(0.0, 1.0 / case.wheel_hz), rng.normal(0.0, 5e-4, t.size)
        if on_grid:
            tw = np.arange(int((t[-1] - 0.1) * case.wheel_hz)) / case.wheel_hz
        else:
            tw = phase + np.arange(0.0, t[-1] - 0.1, 1.0 / case.wheel_hz)
            tw = tw + jitter[:tw.size]
        w_at = np.interp(tw, t, w)
        v = np.full(tw.size, speed)
        il, ir = side_currents(case, w_at, v, np.full(tw.size, start))
        theta = _temperature(case, start, tw, 0.5 * (il + ir))
        out.append({"t": t, "w": w, "w_cmd": w_cmd, "tw": tw, "w_at": w_at, "v": v, "theta": theta,
                    "speed": speed})
    return out


def _rms_change(case: McrCase, runs: list[dict], effect: str, value: float) -> float:
    num = den = 0.0
    for r in runs:
        base = side_currents(case, r["w_at"], r["v"], r["theta"])
        new = side_currents(case, r["w_at"], r["v"], r["theta"], effect, value)
        for b, m in zip(base, new):
            num += float(np.sum((m - b) ** 2))
            den += float(np.sum(b ** 2))
    return math.sqrt(num / den)


def effect_value(case: McrCase, runs: list[dict], effect: str, size: float) -> float:
    """The effect parameter that changes the RMS motor current by ``size`` (bisection on its
    magnitude; the sign is the physical one: slower needs more, hot motors need more)."""
    sign = -1.0 if effect == "temperature-torque" else 1.0
    lo, hi = 0.0, {"speed-dependence": 3.0, "viscous": 20.0, "temperature-torque": 0.012}[effect]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _rms_change(case, runs, effect, sign * mid) > size:
            hi = mid
        else:
            lo = mid
    return sign * 0.5 * (lo + hi)


def simulate_case(case: McrCase, seed: int, effect: str | None = None,
                  effect_size: float = 0.0, on_grid: bool = False) -> tuple[list[Log], dict]:
    """One log per speed of ``case``; ``effect`` hidden at ``effect_size`` of the RMS current;
    ``on_grid``: current stamps on the gyro's grid instead of the wheel topic's own clock."""
    runs = _runs(case, seed, on_grid)
    value = effect_value(case, runs, effect, effect_size) if effect and effect_size > 0 else 0.0
    logs = []
    for k, r in enumerate(runs):
        rng = np.random.default_rng([seed, k, 1])
        il, ir = side_currents(case, r["w_at"], r["v"], r["theta"], effect, value)
        n = r["tw"].size
        log = Log(channels={}, format="simulated", paths=[], meta={})
        log.add("gyro_z", r["t"], r["w"] + case.gyro_bias + case.gyro_sd * rng.standard_normal(r["t"].size))
        cmd_t = r["t"][::10]   # commands at 10 Hz
        log.add("cmd_yaw_rate", cmd_t, r["w_cmd"][::10])
        log.add("cmd_speed", cmd_t, np.full(cmd_t.size, r["speed"]))
        log.add("motor_current_l", r["tw"], il + ar1(rng, n, case.current_sd, case.rho), unit="A")
        log.add("motor_current_r", r["tw"], ir + ar1(rng, n, case.current_sd, case.rho), unit="A")
        log.add("motor_temperature", r["tw"], r["theta"] + 0.05 * rng.standard_normal(n))
        log.meta["geometry"] = {"wheel_radius": case.radius, "track_width": case.track}
        log.run = f"mcr-{seed}-{k + 1:02d}"
        logs.append(log)
    truth = {"i_max": case.i_max, "k": case.k_w, "i0": case.i0, "effect": effect, "value": value}
    return logs, truth
