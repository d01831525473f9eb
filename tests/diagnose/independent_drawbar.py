"""An independent single-wheel testbed for known-answer tests of `diagnose --model drawbar`.

The drawbar form DP/W = K1 T/(rW) - K2 theta1/2 + K3 (methods.md 2.3) is derived from the
triangular stress distributions of Iagnemma's chapter (methods.md 2.2): sigma and tau zero at
0 and theta1, peaks sigma_m, tau_m at theta_m = theta1/2, with
sigma_m = K r^n (cos theta_m - cos theta1)^n and tau_m = (c + sigma_m tan phi)(1 - exp(-j_m/k)),
j_m = r [(theta1 - theta_m) - (1 - i)(sin theta1 - sin theta_m)]. This file simulates that
wheel, the physics the form claims: its own Simpson quadrature of the triangles (not the
closed forms), its own bisection of the load balance. It imports nothing of terrainctl's
physics; only the Log container, the test helpers' AR(1) noise and the soil family's slip
programme (independent_wheel.py) are used. The null is this wheel with nothing added; the full
Wong–Reece wheel (independent_wheel.py) is the second null family, on which the form's own
approximation error is what diagnose may pick up.

Effects (``simulate_case(effect=...)``), each from its own mechanism, sized so that the part
of DP the form with its theoretical constants (K1 = K2 = 1, K3 = 0) does not predict changes
by ``effect_size`` of the RMS drawbar pull (0.10: the issue's 10 %):
- bulldozing: Bekker's simplified R_b = b (0.667 z c K_c + 0.5 z^2 gamma K_gamma) of the
  true soil, taken off DP;
- slip-sinkage: the wheel sinks further with slip, z = z0 (1 + S i); the logged sinkage is
  the deeper one and the extra compaction resistance b K (z^(n+1) - z0^(n+1))/(n+1) is taken
  off DP;
- grouser: grouser thrust at low slip, DP + a W exp(-i/i_g) with i_g 0.05-0.15 per case;
- rate-shear: shear strength (1 + beta ln(v_s/v0)), v0 0.005-0.02 m/s per case, in tau_m;
- temperature-torque: the torque is logged from motor current through the nominal K_t0
  while K_t = K_t0 (1 + alpha (Theta - 25 degC)): T_logged = T/(1 + alpha (Theta - 25));
- dynamics: wheel inertia J (shaft torque T + J dw/dt) and carriage mass m (DP - m dV/dt),
  m/J drawn per case; the carriage speed oscillates so that both accelerations occur.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from terrainctl.log import Log

from .helpers import ar1

# the slip programme (triangle or steps between slip_lo and slip_hi) of the soil family
from .independent_wheel import _slip_programme as slip_programme

GRID = 101            # Simpson points per side of the triangle (odd)
WHEELS = ((0.08, 0.06), (0.1, 0.1), (0.125, 0.08), (0.15, 0.15))   # (r, b) m
NOISE_SD = {"normal_load": 0.4, "wheel_torque": 0.02, "sinkage": 1e-4, "wheel_omega": 0.004,
            "carriage_speed": 3e-4, "drawbar_pull": 0.3}
# rate-shear is simulated but not planted for rates: it scales tau, so T and DP change together
# and the form, fed the logged T, predicts the change (beta = 3 moves the form's unpredicted
# DP by less than 10 % of the RMS DP): nothing is missing from the form.
EFFECTS = ("bulldozing", "slip-sinkage", "grouser", "temperature-torque", "dynamics")
UPPER = {"bulldozing": 20.0, "slip-sinkage": 10.0, "grouser": 2.0, "rate-shear": 3.0,
         "temperature-torque": 0.02, "dynamics": 5.0}


@dataclass(frozen=True)
class DrawbarCase:
    n: float
    K: float          # N/m^(n+2)
    c: float          # Pa
    phi: float        # rad
    k: float          # m
    radius: float
    width: float
    loads: tuple[float, ...]
    slip_lo: float
    slip_hi: float
    sweep: str        # "triangle" | "steps"
    rho: float        # AR(1) coefficient of the sensor noise (0: white)
    noise: float      # multiplier of NOISE_SD
    speed: float      # m/s, mean carriage speed
    speed_period: float   # s, period of the carriage speed oscillation (+-20 %)
    i_g: float        # grouser decay slip
    v0_shear: float   # m/s, reference slip velocity of the planted rate law
    mass_per_inertia: float   # kg / (kg m^2) of the planted dynamics
    temp_starts: tuple[float, ...]
    gamma: float = 15000.0


def _simpson(y: np.ndarray, h: np.ndarray) -> np.ndarray:
    return h / 3.0 * (y[:, 0] + y[:, -1] + 4.0 * y[:, 1:-1:2].sum(axis=1) + 2.0 * y[:, 2:-1:2].sum(axis=1))


def forces(case: DrawbarCase, theta1: np.ndarray, slip: np.ndarray,
           shear_factor: np.ndarray | float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(W, T, DP) of the triangular-stress wheel at entry angle theta1 and slip."""
    th1 = np.asarray(theta1, float)
    i = np.asarray(slip, float)
    thm = 0.5 * th1
    sig_m = case.K * case.radius ** case.n * np.maximum(np.cos(thm) - np.cos(th1), 0.0) ** case.n
    jm = case.radius * ((th1 - thm) - (1.0 - i) * (np.sin(th1) - np.sin(thm)))
    tau_m = (case.c + sig_m * math.tan(case.phi)) * (1.0 - np.exp(-jm / case.k)) * shear_factor
    s = np.linspace(0.0, 1.0, GRID)[None, :]
    w = t = dp = 0.0
    for lo, hi, rising in ((0.0 * th1, thm, True), (thm, th1, False)):
        th = lo[:, None] + (hi - lo)[:, None] * s
        shape = s if rising else 1.0 - s
        sig, tau = sig_m[:, None] * shape, tau_m[:, None] * shape
        h = (hi - lo) / (GRID - 1)
        rb = case.radius * case.width
        w = w + rb * _simpson(tau * np.sin(th) + sig * np.cos(th), h)
        dp = dp + rb * _simpson(tau * np.cos(th) - sig * np.sin(th), h)
        t = t + case.radius * rb * _simpson(tau, h)
    return w, t, dp


def entry_angle(case: DrawbarCase, W: np.ndarray, slip: np.ndarray,
                shear_factor: np.ndarray | float = 1.0, iters: int = 40) -> np.ndarray:
    """theta1 where the vertical force equals W: bisection on [1e-4, 1.2] rad."""
    lo, hi = np.full(W.shape, 1e-4), np.full(W.shape, 1.2)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        above = forces(case, mid, slip, shear_factor)[0] > W
        hi, lo = np.where(above, mid, hi), np.where(above, lo, mid)
    return 0.5 * (lo + hi)


def bulldozing(case: DrawbarCase, z: np.ndarray) -> np.ndarray:
    """Bekker's simplified bulldozing resistance (N) of the true soil at sinkage z."""
    tp = math.tan(case.phi)
    nq = math.exp(math.pi * tp) * math.tan(math.pi / 4 + case.phi / 2) ** 2
    kc = ((nq - 1.0) / tp - tp) * math.cos(case.phi) ** 2
    kg = (4.0 * (nq + 1.0) + 1.0) * math.cos(case.phi) ** 2
    return case.width * (0.667 * z * case.c * kc + 0.5 * z ** 2 * case.gamma * kg)


def draw_case(rng: np.random.Generator) -> DrawbarCase:
    """A soil, wheel, load set, slip programme and noise from the issue-11 family (n 0.3-1.6,
    c 0.2-10 kPa, phi 15-40 deg, k 5-40 mm; the largest load 60-150 N sinking the wheel to
    0.3-0.45 rad at 30 % slip, eight loads down to a fifth of it; white noise in 30 %)."""
    r, b = WHEELS[int(rng.integers(len(WHEELS)))]
    n = float(rng.uniform(0.3, 1.6))
    p_1cm = float(np.exp(rng.uniform(np.log(8e3), np.log(6e4))))
    base = {"n": n, "K": p_1cm / 0.01 ** n, "c": float(np.exp(rng.uniform(np.log(200.0), np.log(10e3)))),
                "phi": math.radians(float(rng.uniform(15.0, 40.0))), "k": float(rng.uniform(0.005, 0.040)),
                "radius": r, "width": b}
    w_max = float(rng.uniform(60.0, 150.0))
    case = DrawbarCase(**base, loads=(1.0,), slip_lo=0.1, slip_hi=0.6, sweep="triangle", rho=0.0,
                       noise=1.0, speed=float(rng.uniform(0.02, 0.08)),
                       speed_period=float(rng.uniform(3.0, 6.0)), i_g=float(rng.uniform(0.05, 0.15)),
                       v0_shear=float(np.exp(rng.uniform(np.log(0.005), np.log(0.02)))),
                       mass_per_inertia=float(np.exp(rng.uniform(np.log(50.0), np.log(2000.0)))),
                       temp_starts=tuple(float(x) for x in rng.uniform(25.0, 80.0, 8)))
    w_at = float(forces(case, np.array([rng.uniform(0.3, 0.45)]), np.array([0.3]))[0][0])
    white = rng.random() < 0.3
    return replace(case, K=case.K * w_max / w_at,
                   loads=tuple(float(x) for x in np.linspace(w_max / 5.0, w_max, 8)),
                   slip_lo=float(rng.uniform(0.03, 0.1)), slip_hi=float(rng.uniform(0.5, 0.7)),
                   sweep="steps" if rng.random() < 0.3 else "triangle",
                   rho=0.0 if white else float(np.exp(-0.1 / rng.uniform(0.2, 1.0))),
                   noise=float(rng.uniform(0.5, 2.0)))


def _channels(case: DrawbarCase, prog: dict, effect: str | None, value: float) -> dict[str, np.ndarray]:
    """Noise-free logged channels of all runs with ``effect`` at parameter ``value``."""
    W, i, V, t, temp = prog["W"], prog["slip"], prog["V"], prog["t"], prog["temp"]
    omega = V / (case.radius * (1.0 - i))
    if effect == "rate-shear":
        vs = np.maximum(case.radius * omega * i, 1e-6)
        shear = 1.0 + value * np.log(vs / case.v0_shear)
        th1 = entry_angle(case, W, i, shear)
        _, T, DP = forces(case, th1, i, shear)
    else:   # only the rate law changes the contact; the null wheel is solved once per programme
        th1, T, DP = prog["null"]
    z = case.radius * (1.0 - np.cos(th1))
    if effect == "bulldozing":
        DP = DP - value * bulldozing(case, z)
    elif effect == "slip-sinkage":
        z0, z = z, z * (1.0 + value * i)
        DP = DP - case.width * case.K * (z ** (case.n + 1) - z0 ** (case.n + 1)) / (case.n + 1)
    elif effect == "grouser":
        DP = DP + value * W * np.exp(-i / case.i_g)
    elif effect == "temperature-torque":
        T = T / (1.0 + value * (temp - 25.0))
    elif effect == "dynamics":
        runs = prog["run"]
        dw = np.concatenate([np.gradient(omega[runs == r], t[runs == r]) for r in pd_unique(runs)])
        dv = np.concatenate([np.gradient(V[runs == r], t[runs == r]) for r in pd_unique(runs)])
        T = T + value * dw
        DP = DP - value * case.mass_per_inertia * dv
    return {"normal_load": W, "wheel_torque": T, "sinkage": z, "wheel_omega": omega,
            "carriage_speed": V, "drawbar_pull": DP, "motor_temperature": temp}


def pd_unique(a: np.ndarray) -> list:
    """Labels in order of first appearance."""
    _, idx = np.unique(a, return_index=True)
    return [a[j] for j in sorted(idx)]


def form_residual(case: DrawbarCase, ch: dict[str, np.ndarray]) -> np.ndarray:
    """DP minus the form with its theoretical constants (K1 = K2 = 1, K3 = 0)."""
    th1 = np.arccos(np.clip(1.0 - ch["sinkage"] / case.radius, -1.0, 1.0))
    return ch["drawbar_pull"] - ch["wheel_torque"] / case.radius + ch["normal_load"] * th1 / 2.0


def effect_value(case: DrawbarCase, prog: dict, effect: str, size: float) -> float:
    """The parameter at which the form's unpredicted part of DP changes by ``size`` of the RMS
    DP (bisection; positive = the physical sign, negative for temperature, where K_t falls)."""
    null = _channels(case, prog, None, 0.0)
    base_res, rms_dp = form_residual(case, null), math.sqrt(float(np.mean(null["drawbar_pull"] ** 2)))
    sign = -1.0 if effect == "temperature-torque" else 1.0
    lo, hi = 0.0, UPPER[effect]
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        res = form_residual(case, _channels(case, prog, effect, sign * mid))
        if math.sqrt(float(np.mean((res - base_res) ** 2))) > size * rms_dp:
            hi = mid
        else:
            lo = mid
    return sign * 0.5 * (lo + hi)


def programme(case: DrawbarCase, seed: int, duration: float = 10.0, rate_hz: float = 10.0) -> dict:
    """Time, run label, load, slip, carriage speed and motor temperature of all runs."""
    rng = np.random.default_rng([seed, 0])
    n = int(duration * rate_hz)
    parts: dict[str, list] = {k: [] for k in ("t", "run", "W", "slip", "V", "temp")}
    for k, load in enumerate(case.loads):
        tk = np.arange(n) / rate_hz
        parts["t"].append(k * (duration + 5.0) + tk)
        parts["run"].append(np.full(n, f"run{k + 1:02d}", dtype=object))
        parts["W"].append(load * (1.0 + 0.01 * rng.standard_normal(n)))
        parts["slip"].append(slip_programme(case, n))
        parts["V"].append(case.speed * (1.0 + 0.2 * np.sin(2 * math.pi * tk / case.speed_period)))
        # the motor warms towards 25 + 0.3 W degC with a 60 s time constant from its start
        start, hot = case.temp_starts[k], 25.0 + 0.3 * load
        parts["temp"].append(hot + (start - hot) * np.exp(-tk / 60.0))
    out = {k: np.concatenate(v) for k, v in parts.items()}
    th1 = entry_angle(case, out["W"], out["slip"])
    out["null"] = (th1, *forces(case, th1, out["slip"])[1:])
    return out


def declare_noise(log: Log, case: DrawbarCase) -> Log:
    """The testbed owner's datasheet figures in the log's metadata: the case's NOMINAL
    (population) sensor noise sds as ``sensors.noise_sd``, never the ones a log realised."""
    log.meta.setdefault("metadata", {}).setdefault("sensors", {})["noise_sd"] = {
        n: NOISE_SD[n] * case.noise for n in ("drawbar_pull", "wheel_torque", "sinkage", "normal_load")}
    return log


def simulate_case(case: DrawbarCase, seed: int, effect: str | None = None, effect_size: float = 0.0,
                  duration: float = 10.0) -> tuple[Log, dict]:
    """A testbed log (one run per load); ``effect`` hidden at ``effect_size``."""
    prog = programme(case, seed, duration)
    value = effect_value(case, prog, effect, effect_size) if effect and effect_size > 0 else 0.0
    ch = _channels(case, prog, effect, value)
    rng = np.random.default_rng([seed, 1])
    log = Log(channels={}, format="simulated", paths=[], meta={})
    t = prog["t"]
    for name, v in ch.items():
        sd = 0.05 if name == "motor_temperature" else NOISE_SD[name] * case.noise
        log.add(name, t, v + ar1(rng, v.size, sd, case.rho))
    log.add("run", t, prog["run"])
    log.meta["geometry"] = {"wheel_radius": case.radius, "wheel_width": case.width}
    log.run = f"drawbar-{seed}"
    return log, {"case": case, "effect": effect, "value": value}
