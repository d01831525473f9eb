"""Identify a vehicle's vertical and roll transfer functions from its own driving logs
(output-only system identification), so that Terrain Input Classification uses the robot at
hand instead of the Pioneer 3-AT.

Model (Collins & Coyle's structure, methods.md section 4): every wheel is a spring k and damper
c between the ground profile and a rigid body, so

    G1(s) = (c s^2 + k s) / (m s^2 + 4 c s + 4 k)              (vertical velocity per wheel)
    G3(s) = L (c_r s^2 + k_r s) / (I s^2 + 4 c_r L^2 s + 4 k_r L^2)   (roll rate, L = track / 2)

The shape of |G1| depends only on the natural frequency w = sqrt(4 k / m) and the damping ratio
z = 2 c / sqrt(4 k m) (m only scales k and c), and likewise for roll. The terrain input is not
measured, so it is modelled as a rough surface with a power-law spatial spectrum
S_X(n) = C n^-w_s (ISO 8608's form). Driven at speed v, its temporal spectrum is
S_t(f) = C v^(w_s - 1) f^-w_s: the speed from the wheel encoders sets where each run's input
lies. The vertical acceleration then has the PSD |2 pi f|^2 |4 G1(j 2 pi f)|^2 S_t(f), and the
roll rate |2 G3|^2 (2 S_t) (left and right profiles uncorrelated). Fitting log10 of these to the
Welch PSDs of accel_z and gyro_x of every straight-driving run at once (scipy least squares over
w, z, w_s and one level per run) identifies w and z of both modes; with the mass and track given,
k, c and the roll inertia follow (the roll mode takes the vertical k: the same tyres carry it).
Checked on simulated logs of known models (tests/classify/test_sysid.py): the natural
frequencies come out within about 10-45 % (the simulator's terrains are not one power law, and a
heavily damped mode such as the Pioneer's G1, zeta ~ 1, has no peak to find); the fit's rms
residual is reported so the user can see how well the form holds.
Pitch (G2) is not identified and not used by TIC: it is built from the roll mode with the
wheelbase in place of the track.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import NotEnoughDataError
from ..log import Log
from .features import welch_psd
from .model import TransferFunction, VehicleModel

BAND_HZ = (2.0, 45.0)        # fitted band: above the drive's manoeuvres, below a 100 Hz IMU's Nyquist
MIN_SPEED_M_S = 0.1          # straight driving only: turning in place excites the body otherwise
MAX_TURN_M_S = 0.05          # |v_r - v_l| / 2 below this counts as straight


@dataclass(frozen=True)
class ModeFit:
    natural_hz: float
    damping_ratio: float
    rms_log10: float          # residual of the log10 PSD fit
    n_runs: int

    def to_dict(self) -> dict[str, Any]:
        return {"natural_hz": self.natural_hz, "damping_ratio": self.damping_ratio,
                "rms_log10_residual": self.rms_log10, "n_runs": self.n_runs}


def straight_run_spectra(logs: Sequence[Log], channel: str, rate_hz: float = 100.0,
                         nperseg: int = 256) -> tuple[np.ndarray, list[np.ndarray], list[float], list[str]]:
    """Welch PSD of ``channel`` over the straight-driving stretches of each log, and its speed."""
    freqs, spectra, speeds, names = None, [], [], []
    for log in logs:
        if not log.has(channel, "wheel_speed_l", "wheel_speed_r"):
            continue
        df = log.aligned([channel, "wheel_speed_l", "wheel_speed_r"], rate_hz=rate_hz)
        vl, vr = df["wheel_speed_l"].to_numpy(), df["wheel_speed_r"].to_numpy()
        fwd, turn = np.abs(0.5 * (vl + vr)), np.abs(0.5 * (vr - vl))
        ok = (fwd >= MIN_SPEED_M_S) & (turn <= MAX_TURN_M_S) & np.isfinite(df[channel].to_numpy())
        x = df[channel].to_numpy()
        # longest straight stretch, whole Welch frames only
        edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
        if edges.size == 0:
            continue
        lengths = edges[1::2] - edges[::2]
        k = int(np.argmax(lengths))
        a, b = int(edges[2 * k]), int(edges[2 * k + 1])
        if b - a < 4 * nperseg:
            continue
        f, p = welch_psd(x[a:b][None], rate_hz, nperseg)
        freqs = f
        spectra.append(p[0])
        speeds.append(float(np.median(fwd[a:b])))
        names.append(log.label)
    if not spectra:
        raise NotEnoughDataError(f"no straight drive of at least {4 * nperseg / rate_hz:g} s at >= {MIN_SPEED_M_S} m/s "
                                 f"with {channel} and wheel speeds")
    return freqs, spectra, speeds, names


def _shape(f: np.ndarray, wn: float, zeta: float) -> np.ndarray:
    """|(2 z w s + w^2) / (s^2 + 2 z w s + w^2)|^2 at s = j 2 pi f (the mode's normalised gain)."""
    s = 2j * np.pi * f
    return np.abs((2 * zeta * wn * s + wn ** 2) / (s ** 2 + 2 * zeta * wn * s + wn ** 2)) ** 2


def fit_mode(f: np.ndarray, spectra: Sequence[np.ndarray], speeds: Sequence[float], power_of_f: float) -> tuple[ModeFit, float]:
    """Fit w, z, the input's spectral exponent w_s and one level per run to log10 PSDs of the
    form level_r + (w_s - 1) log10 v_r + log10(f^power_of_f |shape|^2 f^-w_s). Returns the mode
    and w_s."""
    from scipy.optimize import least_squares
    band = (f >= BAND_HZ[0]) & (f <= BAND_HZ[1])
    fb = f[band]
    y = [np.log10(np.maximum(p[band], 1e-30)) for p in spectra]
    logv = np.log10(np.asarray(speeds))

    def resid(th: np.ndarray) -> np.ndarray:
        wn, zeta, ws = np.exp(th[0]), np.exp(th[1]), th[2]
        base = np.log10(_shape(fb, wn, zeta)) + power_of_f * np.log10(fb) - ws * np.log10(fb)
        return np.concatenate([yr - (th[3 + i] + (ws - 1) * logv[i] + base) for i, yr in enumerate(y)])

    best = None
    for f0 in (3.0, 6.0, 10.0, 15.0, 25.0):  # starting natural frequencies over the band
        th0 = np.concatenate([[np.log(2 * np.pi * f0), np.log(0.3), 2.0], [float(np.mean(yr)) for yr in y]])
        r = least_squares(resid, th0, bounds=(np.r_[np.log(2 * np.pi * 0.5), np.log(0.02), 0.0, [-np.inf] * len(y)],
                                              np.r_[np.log(2 * np.pi * 60), np.log(3.0), 5.0, [np.inf] * len(y)]))
        if best is None or r.cost < best.cost:
            best = r
    th = best.x
    rms = float(np.sqrt(np.mean(best.fun ** 2)))
    return ModeFit(float(np.exp(th[0]) / (2 * np.pi)), float(np.exp(th[1])), rms, len(y)), float(th[2])


def identify_vehicle(logs: Sequence[Log], mass_kg: float, track_m: float, wheelbase_m: float,
                     name: str = "identified", rate_hz: float = 100.0) -> tuple[VehicleModel, dict[str, Any]]:
    """Vehicle model from straight-driving logs (accel_z, gyro_x, wheel speeds): see the module
    docstring. Returns the model and a report (both modes' fits, runs used)."""
    f, spec_z, v_z, runs_z = straight_run_spectra(logs, "accel_z", rate_hz)
    vert, ws_z = fit_mode(f, spec_z, v_z, power_of_f=4.0)   # accel = s * s * (Y/X) X: f^2 * f^2 |...|^2
    f, spec_r, v_r, runs_r = straight_run_spectra(logs, "gyro_x", rate_hz)
    roll, ws_r = fit_mode(f, spec_r, v_r, power_of_f=2.0)   # roll rate = s * (phi/X) X
    wn = 2 * np.pi * vert.natural_hz
    k = mass_kg * wn ** 2 / 4.0
    c = 2 * vert.damping_ratio * wn * mass_kg / 4.0
    L = track_m / 2.0
    wr = 2 * np.pi * roll.natural_hz
    inertia = 4 * k * L ** 2 / wr ** 2
    c_r = 2 * roll.damping_ratio * wr * inertia / (4 * L ** 2)
    L2 = wheelbase_m / 2.0
    pitch_inertia = inertia * (L2 / L) ** 2
    model = VehicleModel(
        name,
        TransferFunction((c, k, 0.0), (mass_kg, 4 * c, 4 * k)),
        TransferFunction((L2 * c_r, L2 * k, 0.0), (pitch_inertia, 4 * c_r * L2 ** 2, 4 * k * L2 ** 2)),
        TransferFunction((L * c_r, L * k, 0.0), (inertia, 4 * c_r * L ** 2, 4 * k * L ** 2)),
        wheelbase_m=wheelbase_m, track_m=track_m,
        notes=(f"identified from {vert.n_runs} straight drives (terrainctl.vibration.sysid): vertical "
               f"{vert.natural_hz:.2f} Hz, damping {vert.damping_ratio:.2f}; roll {roll.natural_hz:.2f} Hz, damping "
               f"{roll.damping_ratio:.2f}; m {mass_kg:g} kg, track {track_m:g} m; G2 not identified"))
    report = {"vertical": vert.to_dict(), "roll": roll.to_dict(), "input_exponent": {"vertical": ws_z, "roll": ws_r},
              "k_n_m": k, "c_n_s_m": c, "roll_inertia_kg_m2": inertia, "runs": sorted(set(runs_z) | set(runs_r)),
              "band_hz": list(BAND_HZ)}
    return model, report
