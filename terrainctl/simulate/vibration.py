"""Vibration scenario: a four-wheel vehicle driving over synthetic spatial terrain profiles.

Each terrain is a one-sided spatial PSD S(n) (m^2 per cycle/m, n in cycles/m): a power law
S0 (n/n0)^-w (ISO 8608 style) plus a log-normal bump for the terrain's characteristic grain
(stones, tufts, ripples). A profile is white noise shaped by sqrt(S(n)/(2 dx)) in the spatial
Fourier domain, modulated by a slowly varying "patchiness" envelope (real terrain is not
stationary: roughness changes from metre to metre). Each side of the vehicle has its own track;
the rear wheels see the front profile of their side delayed by wheelbase/speed. The wheel
inputs drive the 3-DOF transfer-function model (methods.md section 4) through bilinear-
discretised filters. Because the profile is spatial, traversing it at v1 and v2 gives
temporal spectra related by U1(j w) = U2(j r w)-type frequency scaling with r = v1/v2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import UsageError
from ..log import Log
from ..vibration.model import VehicleModel, load_vehicle_model

GRAVITY = 9.80665


@dataclass(frozen=True)
class TerrainSpectrum:
    name: str
    s0: float          # PSD at n0, m^2/(cycle/m)
    waviness: float    # power-law exponent w
    bump_gain: float   # PSD added at the bump centre, m^2/(cycle/m)
    bump_n: float      # bump centre, cycles/m
    bump_width: float  # bump width in natural-log units of n
    patchiness: float  # std of the log-amplitude envelope
    n0: float = 10.0
    n_low: float = 0.5  # below this the PSD is flat: no metre-scale hills in a test run

    def psd(self, n: np.ndarray) -> np.ndarray:
        n = np.asarray(n, dtype=np.float64)
        with np.errstate(divide="ignore"):
            base = self.s0 * (np.maximum(n, self.n_low) / self.n0) ** (-self.waviness)
            bump = self.bump_gain * np.exp(-0.5 * (np.log(np.maximum(n, 1e-9) / self.bump_n) / self.bump_width) ** 2)
        return base + bump

    def to_dict(self) -> dict[str, Any]:
        return {"s0": self.s0, "waviness": self.waviness, "bump_gain": self.bump_gain,
                "bump_n": self.bump_n, "bump_width": self.bump_width,
                "patchiness": self.patchiness, "n0": self.n0, "n_low": self.n_low}


# Amplitudes are chosen for a small (Pioneer-size) robot: RMS heights of a few mm on gravel,
# sub-mm on asphalt. "mars1" (a Mars soil simulant) sits between sand and gravel on purpose:
# it is the hard, alike class of the chapter's Table 3.
TERRAINS: dict[str, TerrainSpectrum] = {
    "asphalt": TerrainSpectrum("asphalt", 3e-10, 2.0, 2e-11, 150.0, 0.5, 0.25),
    "sand": TerrainSpectrum("sand", 2e-8, 2.6, 1e-7, 4.0, 0.35, 0.35),
    "grass": TerrainSpectrum("grass", 6e-8, 2.0, 3e-8, 12.0, 0.4, 0.35),
    "gravel": TerrainSpectrum("gravel", 4e-8, 1.0, 4e-8, 40.0, 0.45, 0.35),
    "mars1": TerrainSpectrum("mars1", 3e-8, 2.0, 6e-8, 5.0, 0.4, 0.35),
}
ALIASES = {"pavement": "asphalt", "mars-1": "mars1"}


def terrain_spectrum(name: str) -> TerrainSpectrum:
    key = ALIASES.get(name.lower(), name.lower())
    if key not in TERRAINS:
        raise UsageError(f"unknown vibration terrain {name!r}; choose from {', '.join(TERRAINS)}")
    return TERRAINS[key]


def terrain_profile(terrain: str | TerrainSpectrum, length_m: float, dx: float,
                    rng: np.random.Generator, n_max: float | None = None,
                    patch_length_m: float = 1.0) -> np.ndarray:
    """Heights (m) on the grid 0, dx, 2dx, ... covering ``length_m``; spectrum cut at n_max."""
    spec = terrain if isinstance(terrain, TerrainSpectrum) else terrain_spectrum(terrain)
    n_pts = int(np.ceil(length_m / dx)) + 1
    n_fft = int(2 ** np.ceil(np.log2(max(n_pts, 16))))
    white = rng.standard_normal(n_fft)
    n = np.fft.rfftfreq(n_fft, dx)
    shape = np.sqrt(spec.psd(n) / (2.0 * dx))
    shape[0] = 0.0
    if n_max is not None:
        shape[n > n_max] = 0.0
    prof = np.fft.irfft(np.fft.rfft(white) * shape, n_fft)[:n_pts]
    if spec.patchiness > 0:
        env_white = rng.standard_normal(n_fft)
        env_shape = np.exp(-0.5 * (n * patch_length_m) ** 2)
        env = np.fft.irfft(np.fft.rfft(env_white) * env_shape, n_fft)[:n_pts]
        sd = env.std()
        if sd > 0:
            env = env / sd
        prof = prof * np.exp(spec.patchiness * env - 0.5 * spec.patchiness ** 2)
    return prof


def _as_list(x: str | Sequence[str] | None) -> list[str] | None:
    if x is None:
        return None
    if isinstance(x, str):
        return [s for s in x.split(",") if s]
    return list(x)


def _sections(seq: list[str], duration: float) -> list[tuple[float, float, str]]:
    k = len(seq)
    return [(duration * i / k, duration * (i + 1) / k, terrain_spectrum(name).name)
            for i, name in enumerate(seq)]


def _label_at(sections: list[tuple[float, float, str]], t: np.ndarray) -> np.ndarray:
    ends = np.array([s[1] for s in sections])
    idx = np.clip(np.searchsorted(ends, t, side="right"), 0, len(sections) - 1)
    names = np.array([s[2] for s in sections], dtype=object)
    return names[idx]


def _side_profile(sections: list[tuple[float, float, str]], speed: float, s_offset: float,
                  length_m: float, dx: float, rng: np.random.Generator, n_max: float,
                  blend_m: float = 0.05) -> np.ndarray:
    """One side's track: each terrain's own profile, switched at the section boundaries
    (given in time under the front wheel) with a short linear cross-fade."""
    grid = np.arange(int(np.ceil(length_m / dx)) + 1) * dx
    profiles: dict[str, np.ndarray] = {}
    for _, _, name in sections:
        if name not in profiles:
            profiles[name] = terrain_profile(name, length_m, dx, rng, n_max)
    out = np.zeros_like(grid)
    weight_sum = np.zeros_like(grid)
    for i, (t0, t1, name) in enumerate(sections):
        a = s_offset + speed * t0 if i > 0 else -np.inf
        b = s_offset + speed * t1 if i < len(sections) - 1 else np.inf
        w = np.clip((grid - a) / blend_m + 0.5, 0, 1) * np.clip((b - grid) / blend_m + 0.5, 0, 1)
        out += w * profiles[name][: grid.size]
        weight_sum += w
    return out / np.maximum(weight_sum, 1e-12)


def _wheel_inputs(lsec: list[tuple[float, float, str]], rsec: list[tuple[float, float, str]],
                  speed: float, wb: float, t_all: np.ndarray, duration: float, rate_hz: float,
                  dx: float, run_up_s: float,
                  rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Profile height under each wheel at ``t_all`` in the Eq 12 wheel order: X1 front-left,
    X2 front-right, X3 rear-right, X4 rear-left (left side drawn from ``rng`` first)."""
    # Sample the profiles at the output rate; cut the spatial spectrum below the temporal
    # Nyquist so the wheel inputs are not aliased.
    n_max = 0.45 * rate_hz / speed
    s_offset = wb + speed * run_up_s          # front wheel position at t = 0
    length = s_offset + speed * duration + 4 * dx
    s_front = s_offset + speed * t_all
    grid = np.arange(int(np.ceil(length / dx)) + 1) * dx
    x = {}
    for side, sec in (("l", lsec), ("r", rsec)):
        prof = _side_profile(sec, speed, s_offset, length, dx, rng, n_max)
        x[side + "f"] = np.interp(s_front, grid, prof)
        x[side + "r"] = np.interp(s_front - wb, grid, prof)
    return x["lf"], x["rf"], x["rr"], x["lr"]


def _intervals(lsec: list[tuple[float, float, str]], rsec: list[tuple[float, float, str]],
               duration: float) -> list[dict[str, Any]]:
    """The truth's terrain intervals: every stretch where neither side changes terrain."""
    intervals = []
    bounds = sorted({0.0, duration, *[s[0] for s in lsec], *[s[0] for s in rsec]})
    for a, b in zip(bounds[:-1], bounds[1:]):
        mid = np.array([(a + b) / 2])
        tl, tr = str(_label_at(lsec, mid)[0]), str(_label_at(rsec, mid)[0])
        intervals.append({"start_s": a, "end_s": b, "left": tl, "right": tr,
                          "terrain": tl if tl == tr else "mixed"})
    return intervals


NOISE_STD = {"vertical_velocity": 5e-4, "pitch_rate": 2e-3, "roll_rate": 2e-3,
             "accel_z": 2e-2, "odom_speed": 2e-3}


def simulate_vibration(terrains: str | Sequence[str] | None = None, speed: float = 0.3,
                       duration: float = 60.0, seed: int = 0,
                       left: str | Sequence[str] | None = None,
                       right: str | Sequence[str] | None = None, rate_hz: float = 100.0,
                       model: str | VehicleModel | None = None, noise_level: float = 1.0,
                       model_error: float = 0.0, dx: float = 1e-3,
                       run_up_s: float = 2.0) -> tuple[Log, dict]:
    """Simulate a straight traverse; returns the Log and the truth dict for the sidecar.

    ``terrains`` (or ``left``/``right`` per side) is a sequence of terrain names that split the
    run into equal time intervals; left/right default to ``terrains``. Each side of each terrain
    is an independent realisation of its spectrum. ``noise_level`` scales the sensor noise
    (NOISE_STD); ``model_error`` drives the simulation with a randomly perturbed model while the
    truth records the nominal one (to test classifiers against model error)."""
    if speed <= 0 or duration <= 0 or rate_hz <= 0:
        raise UsageError("speed, duration and rate must be positive")
    seq = _as_list(terrains)
    lseq = _as_list(left) or seq
    rseq = _as_list(right) or seq
    if not lseq or not rseq:
        raise UsageError("give --terrain, or both --left and --right")
    rng = np.random.default_rng(seed)
    nominal = load_vehicle_model(model)
    vehicle = nominal.perturbed(model_error, rng) if model_error > 0 else nominal
    lsec, rsec = _sections(lseq, duration), _sections(rseq, duration)

    wb = vehicle.wheelbase_m
    n_pre = int(round(run_up_s * rate_hz))
    t_all = (np.arange(-n_pre, int(round(duration * rate_hz)))) / rate_hz
    x1, x2, x3, x4 = _wheel_inputs(lsec, rsec, speed, wb, t_all, duration, rate_hz, dx,
                                   run_up_s, rng)

    def run(tf, u):
        b, a = tf.discrete(rate_hz)
        from scipy import signal  # lazy: keeps `terrainctl --help` fast
        return signal.lfilter(b, a, u)

    vz = run(vehicle.g1, x1 + x2 + x3 + x4)
    pitch = run(vehicle.g2, x1 + x2 - x3 - x4)
    roll = run(vehicle.g3, x1 - x2 - x3 + x4)
    az = np.gradient(vz, 1.0 / rate_hz)
    keep = slice(n_pre, None)
    t = t_all[keep] - t_all[n_pre]
    vz, pitch, roll, az = vz[keep], pitch[keep], roll[keep], az[keep]

    def noisy(name: str, v: np.ndarray) -> np.ndarray:
        return v + noise_level * NOISE_STD[name] * rng.standard_normal(v.size)

    log = Log(channels={}, format="simulated", paths=[], run=f"vibration-seed{seed}")
    vz_n = noisy("vertical_velocity", vz)
    pitch_n = noisy("pitch_rate", pitch)
    roll_n = noisy("roll_rate", roll)
    log.add("vertical_velocity", t, vz_n)
    log.add("pitch_rate", t, pitch_n)
    log.add("roll_rate", t, roll_n)
    log.add("gyro_x", t, roll_n)
    log.add("gyro_y", t, pitch_n)
    log.add("accel_z", t, GRAVITY + noisy("accel_z", az))
    log.add("cmd_speed", t, np.full(t.size, speed))
    log.add("odom_speed", t, noisy("odom_speed", np.full(t.size, speed)))
    lab_l = _label_at(lsec, t)
    lab_r = _label_at(rsec, t)
    both = np.where(lab_l == lab_r, lab_l, "mixed").astype(object)
    log.add("terrain_l", t, lab_l)
    log.add("terrain_r", t, lab_r)
    log.add("terrain", t, both)
    log.meta["geometry"] = {"wheelbase": wb, "track_width": vehicle.track_m}

    truth = {
        "scenario": "vibration", "seed": seed, "speed_m_s": speed, "duration_s": duration,
        "rate_hz": rate_hz, "terrain_intervals": _intervals(lsec, rsec, duration),
        "terrains": {name: TERRAINS[name].to_dict() for name in
                     sorted({s[2] for s in lsec + rsec})},
        "model": nominal.to_dict(), "model_error": model_error, "noise_level": noise_level,
        "noise_std": {k: v * noise_level for k, v in NOISE_STD.items()},
        "wheel_order": "X1 front-left, X2 front-right, X3 rear-right, X4 rear-left",
    }
    log.meta["truth"] = truth
    return log, truth
