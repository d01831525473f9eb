"""An independent Wong–Reece wheel-testbed simulator for known-answer tests of `diagnose`.

It imports nothing of terrainctl's physics (terramechanics/, diagnose/): the stresses, the
integrals (composite Simpson on a uniform grid per side, not Gauss–Legendre), the entry angle
(bisection of the vertical force balance) and the bulldozing resistance are written here from
the equations (methods.md 2.1, 2.5), so a mistake shared with the estimator cannot pass.
Only the Log container is used, to hand the samples to the tool as a real log would be.

``draw_case`` draws a soil, wheel, load set, slip programme and noise from the family of
issue 11 (n 0.3-1.6, c 0.2-10 kPa, phi 15-40 deg, k 5-40 mm, c1 0.3-0.5, c2 0.1-0.4, white and
AR(1) noise); ``simulate_case`` makes the log, with an optional hidden bulldozing resistance
sized to change the RMS drawbar pull by ``effect_size`` (0.10: the issue's 10 %).
``with_design`` runs a drawn case as another testbed campaign (runs at several carriage
speeds, a load swing within runs): what each campaign makes identifiable is measured by
benchmarks/diagnose_power.py --designs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from terrainctl.log import Log

GRID = 121            # Simpson points per side (odd)
WHEELS = ((0.08, 0.06), (0.1, 0.1), (0.125, 0.08), (0.15, 0.15))   # (r, b) m
NOISE_SD = {"normal_load": 0.4, "wheel_torque": 0.02, "sinkage": 1e-4, "wheel_omega": 0.004,
            "carriage_speed": 3e-4, "drawbar_pull": 0.3}


@dataclass(frozen=True)
class Case:
    n: float
    K: float          # k_c/b + k_phi, N/m^(n+2)
    c: float          # Pa
    phi: float        # rad
    k: float          # m
    c1: float
    c2: float
    radius: float
    width: float
    loads: tuple[float, ...]
    slip_lo: float
    slip_hi: float
    sweep: str        # "triangle" | "steps"
    rho: float        # AR(1) coefficient of the sensor noise (0: white)
    noise: float      # multiplier of NOISE_SD
    gamma: float = 15000.0
    # Testbed design beyond the default (benchmarks/diagnose_power.py --designs):
    # the carriage speed of each run (m/s; empty: one speed for all), and a load swing
    # within each run (share of the run's load; 0: constant load, as a dead weight gives).
    speeds: tuple[float, ...] = ()
    load_swing: float = 0.0


def _simpson(y: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Composite Simpson over the last axis (odd count), step h per row."""
    return h / 3.0 * (y[:, 0] + y[:, -1] + 4.0 * y[:, 1:-1:2].sum(axis=1) + 2.0 * y[:, 2:-1:2].sum(axis=1))


def forces(case: Case, theta1: np.ndarray, slip: np.ndarray, shear_radius: float | None = None,
           shear_factor: np.ndarray | float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(W, T, DP) of the rigid wheel at entry angle theta1 (rad) and slip, theta2 = 0.

    ``shear_radius``: the radius the soil is sheared at (grousers: r + h/2; default r), which
    sets the shear displacement and the lever and contact length of the shear stress;
    ``shear_factor``: a per-sample factor on the shear strength (rate-dependent shear)."""
    rs = case.radius if shear_radius is None else float(shear_radius)
    fac = np.broadcast_to(np.asarray(shear_factor, float), np.shape(theta1))[:, None]
    th1 = np.asarray(theta1, float)[:, None]
    i = np.asarray(slip, float)[:, None]
    thm = (case.c1 + case.c2 * i) * th1
    s = np.linspace(0.0, 1.0, GRID)[None, :]
    out_w = out_t = out_dp = 0.0
    for lo, hi, front in ((0.0 * th1, thm, False), (thm, th1, True)):
        th = lo + (hi - lo) * s
        if front:
            arg = np.cos(th) - np.cos(th1)
        else:   # rear: the front profile mirrored onto [0, theta_m]
            arg = np.cos(th1 - th / np.maximum(thm, 1e-300) * (th1 - thm)) - np.cos(th1)
        sigma = case.K * case.radius ** case.n * np.maximum(arg, 0.0) ** case.n
        j = rs * (th1 - th) - case.radius * (1.0 - i) * (np.sin(th1) - np.sin(th))
        tau = fac * (case.c + sigma * math.tan(case.phi)) * (1.0 - np.exp(-j / case.k))
        h = (hi - lo)[:, 0] / (GRID - 1)
        rb, sb = case.radius * case.width, rs * case.width
        out_w = out_w + _simpson(sb * tau * np.sin(th) + rb * sigma * np.cos(th), h)
        out_dp = out_dp + _simpson(sb * tau * np.cos(th) - rb * sigma * np.sin(th), h)
        out_t = out_t + rs * sb * _simpson(tau, h)
    return out_w, out_t, out_dp


def entry_angle(case: Case, W: np.ndarray, slip: np.ndarray, iters: int = 44, **kw) -> np.ndarray:
    """theta1 where the vertical force equals W: bisection on [1e-4, 1.0] rad (44 halvings:
    6e-14 rad)."""
    lo = np.full(W.shape, 1e-4)
    hi = np.full(W.shape, 1.0)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        w_mid, _, _ = forces(case, mid, slip, **kw)
        above = w_mid > W
        hi = np.where(above, mid, hi)
        lo = np.where(above, lo, mid)
    return 0.5 * (lo + hi)


def bulldozing(case: Case, z: np.ndarray) -> np.ndarray:
    """Bekker's simplified R_b = b (0.667 z c K_c + 0.5 z^2 gamma K_gamma), with
    N_q = e^(pi tan phi) tan^2(45 deg + phi/2), N_c = (N_q - 1)/tan phi, N_gamma = 2 (N_q + 1) tan phi,
    K_c = (N_c - tan phi) cos^2 phi, K_gamma = (2 N_gamma / tan phi + 1) cos^2 phi."""
    tp = math.tan(case.phi)
    nq = math.exp(math.pi * tp) * math.tan(math.pi / 4 + case.phi / 2) ** 2
    nc, ng = (nq - 1.0) / tp, 2.0 * (nq + 1.0) * tp
    kc = (nc - tp) * math.cos(case.phi) ** 2
    kg = (2.0 * ng / tp + 1.0) * math.cos(case.phi) ** 2
    return case.width * (0.667 * z * case.c * kc + 0.5 * z ** 2 * case.gamma * kg)


def draw_case(rng: np.random.Generator) -> Case:
    r, b = WHEELS[int(rng.integers(len(WHEELS)))]
    n = float(rng.uniform(0.3, 1.6))
    # K through the pressure at 1 cm of sinkage (8-60 kPa): K itself spans decades with n.
    p_1cm = float(np.exp(rng.uniform(np.log(8e3), np.log(6e4))))
    base = dict(n=n, K=p_1cm / 0.01 ** n,
                c=float(np.exp(rng.uniform(np.log(200.0), np.log(10e3)))),
                phi=math.radians(float(rng.uniform(15.0, 40.0))), k=float(rng.uniform(0.005, 0.040)),
                c1=float(rng.uniform(0.3, 0.5)), c2=float(rng.uniform(0.1, 0.4)), radius=r, width=b)
    probe = Case(**base, loads=(1.0,), slip_lo=0.1, slip_hi=0.6, sweep="triangle", rho=0.0, noise=1.0)
    # The largest load (60-150 N, a lab testbed's range) sinks the wheel to an entry angle of
    # 0.3-0.45 rad at 30 % slip: K is scaled to make it so; loads step down to a fifth of it.
    w_max = float(rng.uniform(60.0, 150.0))
    w_at = float(forces(probe, np.array([rng.uniform(0.3, 0.45)]), np.array([0.3]))[0][0])
    base["K"] *= w_max / w_at
    loads = tuple(float(x) for x in np.linspace(w_max / 5.0, w_max, 8))
    white = rng.random() < 0.3
    return Case(**base, loads=loads, slip_lo=float(rng.uniform(0.03, 0.1)),
                slip_hi=float(rng.uniform(0.5, 0.7)), sweep="steps" if rng.random() < 0.3 else "triangle",
                rho=0.0 if white else float(np.exp(-0.1 / rng.uniform(0.2, 1.0))),
                noise=float(rng.uniform(0.5, 2.0)))


# Testbed campaigns beyond the default (one carriage speed, dead-weight loads):
# "speeds": the eight runs at carriage speeds 0.015-0.15 m/s (a decade, so ln v_s spans 2.3
# beyond what the slip alone gives; slower, the omega and speed noise blur the slip), in an
# order that does not follow the load;
# "load-swing": the load swings +-30 % within each run (z and slip then vary apart).
SPEED_ORDER = (0, 4, 7, 2, 5, 1, 6, 3)
DESIGNS = ("issue", "speeds", "load-swing", "speeds+swing")


def with_design(case: Case, design: str) -> Case:
    """``case`` run as the testbed campaign ``design`` (one of DESIGNS)."""
    if design not in DESIGNS:
        raise ValueError(f"unknown design {design!r}")
    m = len(case.loads)
    speeds = tuple(0.015 * 10.0 ** (SPEED_ORDER[k % 8] / 7.0) for k in range(m)) \
        if "speeds" in design else ()
    return replace(case, speeds=speeds, load_swing=0.3 if "swing" in design else 0.0)


def _slip_programme(case: Case, n: int) -> np.ndarray:
    u = np.linspace(0.0, 1.0, n)
    if case.sweep == "steps":
        u = np.floor(u * 6.0).clip(0, 5) / 5.0
    else:
        u = 1.0 - np.abs(2.0 * u - 1.0)
    return case.slip_lo + (case.slip_hi - case.slip_lo) * u


def _ar1(rng: np.random.Generator, n: int, sd: float, rho: float) -> np.ndarray:
    e = np.empty(n)
    e[0] = rng.standard_normal() * sd
    innov = rng.standard_normal(n) * sd * math.sqrt(1.0 - rho * rho)
    for t in range(1, n):
        e[t] = rho * e[t - 1] + innov[t]
    return e


EFFECTS = ("bulldozing", "slip-sinkage", "grouser", "rate-shear", "temperature-torque", "dynamics")
# The output each planted effect is sized on: DP where the effect changes it, else the output
# it acts on (slip-sinkage moves only the logged sinkage, temperature only the logged torque).
SIZED_ON = {"bulldozing": "DP", "slip-sinkage": "z", "grouser": "DP", "rate-shear": "DP",
            "temperature-torque": "T", "dynamics": "DP"}
V_REF = 0.01          # m/s, reference slip velocity of the rate-dependent shear strength
THETA_REF = 25.0      # degC, where the torque constant is its nominal value


def _runs(case: Case, rng: np.random.Generator, n: int, rate_hz: float, speed: float,
          duration: float) -> list[dict]:
    """Per load: time, slip, load, carriage speed (with a speed change mid-run: the carriage
    accelerates, which the dynamics effect needs), and a motor temperature warming over runs."""
    runs = []
    for k, load in enumerate(case.loads):
        t = np.arange(n) / rate_hz
        i = _slip_programme(case, n)
        W = load * (1.0 + 0.01 * rng.standard_normal(n))
        if case.load_swing:
            W = W * (1.0 + case.load_swing * np.sin(2.0 * math.pi * 1.5 * t / duration))
        v_run = case.speeds[k] if case.speeds else speed
        V = v_run * (1.0 + 0.5 * np.sin(2.0 * math.pi * t / duration) ** 2)
        temp = 25.0 + 30.0 * (k + t / duration) / len(case.loads)
        runs.append({"t": k * (duration + 5.0) + t, "slip": i, "W": W, "V": V, "temp": temp,
                     "omega": V / (case.radius * (1.0 - i)), "label": f"run{k + 1:02d}",
                     "dt": 1.0 / rate_hz})
    return runs


def _outputs(case: Case, runs: list[dict], effect: str, size: float) -> dict[str, np.ndarray]:
    """Logged z, T, DP over all runs with ``effect`` at magnitude ``size`` (its own parameter:
    bulldozing scale, S, grouser height m, beta, -alpha 1/K, inertia kg m^2)."""
    z_all, t_all, dp_all = [], [], []
    for run in runs:
        i, W = run["slip"], run["W"]
        kw: dict = {}
        if effect == "grouser" and size > 0:
            kw["shear_radius"] = case.radius + 0.5 * size
        if effect == "rate-shear" and size != 0:
            v_s = case.radius * run["omega"] * i
            kw["shear_factor"] = 1.0 + size * np.log(np.maximum(v_s, 1e-6) / V_REF)
        if kw or "contact" not in run:
            th1 = entry_angle(case, W, i, **kw)
            _, T, DP = forces(case, th1, i, **kw)
            if not kw:   # the plain contact: effects that leave it alone reuse it
                run["contact"] = (th1, T, DP)
        else:
            th1, T, DP = run["contact"]
        z = case.radius * (1.0 - np.cos(th1))
        if effect == "bulldozing":
            DP = DP - size * bulldozing(case, z)
        elif effect == "slip-sinkage":
            z = z * (1.0 + size * i)
        elif effect == "temperature-torque":
            # torque reported through a nominal K_t while K_t = K_t0 (1 + alpha (Theta - 25))
            # with alpha = -size < 0: the magnet weakens when hot
            T = T / (1.0 - size * (run["temp"] - THETA_REF))
        elif effect == "dynamics":
            # wheel inertia J (and a carriage of mass m = J / r^2 * 50, a testbed's ratio)
            T = T + size * np.gradient(run["omega"], run["dt"])
            DP = DP - size * 50.0 / case.radius ** 2 * np.gradient(run["V"], run["dt"])
        z_all.append(z)
        t_all.append(T)
        dp_all.append(DP)
    return {"z": np.concatenate(z_all), "T": np.concatenate(t_all), "DP": np.concatenate(dp_all)}


def _size_effect(case: Case, runs: list[dict], effect: str, effect_size: float,
                 plain: dict[str, np.ndarray]) -> float:
    """The effect's magnitude at which the RMS change of its sizing output is effect_size of
    that output's RMS (secant iterations: the response is nonlinear for grousers and rates)."""
    out = SIZED_ON[effect]
    target = effect_size * float(np.sqrt(np.mean(plain[out] ** 2)))

    def change(a: float) -> float:
        return float(np.sqrt(np.mean((_outputs(case, runs, effect, a)[out] - plain[out]) ** 2)))

    a0, trial = 0.0, {"bulldozing": 0.1, "slip-sinkage": 0.1, "grouser": 0.005,
                      "rate-shear": 0.05, "temperature-torque": 0.002, "dynamics": 0.01}[effect]
    f0, f1 = -target, change(trial) - target
    a1 = trial
    for _ in range(8):
        if abs(f1) < 1e-3 * target or f1 == f0:
            break
        a0, a1, f0 = a1, a1 - f1 * (a1 - a0) / (f1 - f0), f1
        a1 = max(a1, 1e-9)
        f1 = change(a1) - target
    return float(a1)


def simulate_case(case: Case, seed: int, effect_size: float = 0.0, duration: float = 10.0,
                  rate_hz: float = 10.0, speed: float = 0.05,
                  effect: str = "bulldozing") -> tuple[Log, dict]:
    """A testbed log (one run per load) of ``case``; ``effect`` (one of EFFECTS) hidden at the
    magnitude that changes its sizing output (SIZED_ON) by ``effect_size`` in RMS."""
    if effect not in EFFECTS:
        raise ValueError(f"unknown effect {effect!r}")
    rng = np.random.default_rng(seed)
    n = int(duration * rate_hz)
    runs = _runs(case, rng, n, rate_hz, speed, duration)
    plain = _outputs(case, runs, effect, 0.0)
    size = _size_effect(case, runs, effect, effect_size, plain) if effect_size > 0 else 0.0
    outs = _outputs(case, runs, effect, size) if size > 0 else plain
    cat = lambda key: np.concatenate([r[key] for r in runs])  # noqa: E731
    t = cat("t")
    clean = {"normal_load": cat("W"), "wheel_torque": outs["T"], "sinkage": outs["z"],
             "wheel_omega": cat("omega"), "carriage_speed": cat("V"), "drawbar_pull": outs["DP"]}
    log = Log(channels={}, format="simulated", paths=[], meta={})
    for name, v in clean.items():
        log.add(name, t, v + _ar1(rng, v.size, NOISE_SD[name] * case.noise, case.rho))
    log.add("motor_temperature", t, cat("temp") + 0.2 * rng.standard_normal(t.size))
    log.add("run", t, np.concatenate([np.full(n, r["label"], dtype=object) for r in runs]))
    log.meta["geometry"] = {"wheel_radius": case.radius, "wheel_width": case.width}
    log.run = f"independent-{seed}"
    return log, {"case": case, "effect": effect if size > 0 else None, "magnitude": size,
                 "bulldozing_scale": size if effect == "bulldozing" else 0.0}
