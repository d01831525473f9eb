"""Segments of vibration signals and their spectral features.

Two feature kinds:
- ``logpsd_features``: Welch PSD of each channel of a fixed-duration segment, log10-scaled,
  restricted to a frequency band and averaged into bins of a chosen spacing (Brooks–Iagnemma
  and the SVM baseline).
- ``virtual_input_features``: the left and right virtual inputs of Eq 17 from vertical velocity
  and roll rate, their PSD mapped to spatial frequency with the speed (S_n(n) = v S_t(n v)) and
  interpolated in log-log onto a fixed spatial-frequency grid (Terrain Input Classification), so
  that a model trained at one speed serves others.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..errors import NotEnoughDataError, UsageError
from ..log import Log
from .model import VehicleModel


@dataclass
class SegmentSet:
    """Fixed windows of one run on a uniform time base: data[i, c, k] is channel c of segment i."""

    run: str
    channels: list[str]
    rate_hz: float
    start_s: np.ndarray
    end_s: np.ndarray
    data: np.ndarray
    speed: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def n(self) -> int:
        return int(self.start_s.size)


def cut_segments(log: Log, channels: Sequence[str], segment_s: float, rate_hz: float | None = None,
                 step_s: float | None = None, speed_channels: Sequence[str] = ("odom_speed", "cmd_speed")
                 ) -> SegmentSet:
    """Windows of ``segment_s`` every ``step_s`` (default: back to back) over the span all
    ``channels`` cover; windows touching a gap (NaN after alignment) are dropped."""
    if segment_s <= 0:
        raise UsageError("segment duration must be positive")
    channels = list(channels)
    log.require(*channels)
    if rate_hz is None:
        rates = [log[c].rate_hz for c in channels]
        rate_hz = float(np.nanmax(rates))
        # Round to a clean rate (IMUs stamp with jitter: 99.7 Hz is a 100 Hz sensor).
        rate_hz = float(np.round(rate_hz)) if rate_hz > 20 else rate_hz
    optional = [c for c in speed_channels if log.has(c)]
    df = log.aligned(channels, rate_hz=rate_hz, optional=optional[:1])
    n_win = int(round(segment_s * rate_hz))
    n_step = int(round((step_s or segment_s) * rate_hz))
    if n_win < 8:
        raise UsageError(f"segment of {segment_s} s holds fewer than 8 samples at {rate_hz:g} Hz")
    vals = df[channels].to_numpy(dtype=np.float64).T  # (n_ch, n_t)
    t = df["t"].to_numpy()
    spd = df[optional[0]].to_numpy() if optional else np.full(t.size, np.nan)
    starts = np.arange(0, t.size - n_win + 1, n_step)
    if starts.size == 0:
        raise NotEnoughDataError(f"{log.label}: shorter than one {segment_s:g}-s segment")
    idx = starts[:, None] + np.arange(n_win)[None, :]
    data = vals[:, idx].transpose(1, 0, 2)  # (n_seg, n_ch, n_win)
    ok = np.all(np.isfinite(data), axis=(1, 2))
    seg_speed = np.nanmean(np.abs(spd[idx]), axis=1) if optional else np.full(starts.size, np.nan)
    return SegmentSet(log.label, channels, float(rate_hz), t[starts][ok], t[starts + n_win - 1][ok] + 1.0 / rate_hz,
                      data[ok], seg_speed[ok])


@dataclass(frozen=True)
class PSDSpec:
    """Definition of the log-PSD feature (stored in model files)."""

    channels: tuple[str, ...] = ("accel_z",)
    segment_s: float = 1.0
    band_hz: tuple[float, float] = (1.0, 50.0)
    spacing_hz: float = 1.0
    nperseg: int | None = None  # samples per Welch window; default a quarter segment
    rate_hz: float | None = None
    # Channels summarised per segment by mean and standard deviation, appended to the log-PSDs
    # (slow proprioceptive signals such as motor current, whose spectrum a short segment cannot
    # resolve but whose level tells terrains apart).
    stats_channels: tuple[str, ...] = ()
    # "time": log-PSD bins in Hz; "spatial": the PSD mapped to spatial frequency (cycles/m) with
    # each segment's track speed, S_n(n) = u S_t(n u), on a log grid of ``spatial_points`` points
    # over ``spatial_band`` (values beyond the measured range are held at the edge).
    frequency: str = "time"
    spatial_band: tuple[float, float] = (3.0, 60.0)
    spatial_points: int = 24
    # Append forward speed, turn speed and track speed (from wheel_speed_l/r) as features.
    motion_features: bool = False
    # Append log10 of the track speed as a covariate column (last), which the svm uses to remove
    # each feature's within-terrain dependence on speed (SVMClassifier ``covariates``).
    speed_correction: bool = False

    def needs_wheels(self) -> bool:
        return self.motion_features or self.frequency == "spatial" or self.speed_correction

    def columns(self) -> list[str]:
        """Channels in the order the features read them from a segment."""
        wheels = ["wheel_speed_l", "wheel_speed_r"] if self.needs_wheels() else []
        return list(self.channels) + list(self.stats_channels) + wheels

    def to_dict(self) -> dict[str, Any]:
        d = {"kind": "logpsd", "channels": list(self.channels), "segment_s": self.segment_s,
             "band_hz": list(self.band_hz), "spacing_hz": self.spacing_hz,
             "nperseg": self.nperseg, "rate_hz": self.rate_hz,
             "stats_channels": list(self.stats_channels)}
        # Written only when used, so a model file of the original features is unchanged.
        if self.frequency != "time":
            d.update(frequency=self.frequency, spatial_band=list(self.spatial_band),
                     spatial_points=self.spatial_points)
        if self.motion_features:
            d["motion_features"] = True
        if self.speed_correction:
            d["speed_correction"] = True
        return d

    @staticmethod
    def from_dict(d: dict) -> "PSDSpec":
        freq = str(d.get("frequency", "time"))
        if freq not in ("time", "spatial"):
            raise ValueError(f"frequency {freq!r} is not time or spatial")
        return PSDSpec(tuple(d["channels"]), float(d["segment_s"]), tuple(map(float, d["band_hz"])),
                       float(d["spacing_hz"]), None if d.get("nperseg") is None else int(d["nperseg"]),
                       None if d.get("rate_hz") is None else float(d["rate_hz"]),
                       tuple(d.get("stats_channels", ())), freq,
                       tuple(map(float, d.get("spatial_band", (3.0, 60.0)))), int(d.get("spatial_points", 24)),
                       bool(d.get("motion_features", False)), bool(d.get("speed_correction", False)))


MIN_TRACK_SPEED = 0.05  # m/s: below it a segment is mapped as if the wheels rolled this fast


def spatial_logpsd(f: np.ndarray, p: np.ndarray, track: np.ndarray, spec: PSDSpec) -> np.ndarray:
    """(n_seg, n_ch, n_f) temporal PSD and per-segment track speed u -> (n_seg, n_ch * points)
    log10 spatial PSD, S_n(n) = u S_t(n u), interpolated in log-log on the spatial grid. The
    wheels' track speed is used (not the forward speed) so that turning in place, where the
    wheels still roll and scrub at u, maps like driving; a standing robot is mapped at
    MIN_TRACK_SPEED."""
    grid = np.log(_grid(float(spec.spatial_band[0]), float(spec.spatial_band[1]), int(spec.spatial_points)))
    keep = f > 0
    logf = np.log(f[keep])
    u = np.maximum(np.nan_to_num(np.asarray(track, dtype=np.float64), nan=MIN_TRACK_SPEED), MIN_TRACK_SPEED)
    out = np.empty((p.shape[0], p.shape[1], grid.size))
    for i in range(p.shape[0]):
        lp = np.log10(np.maximum(p[i][:, keep] * u[i], 1e-30))
        for c in range(p.shape[1]):
            out[i, c] = np.interp(grid, logf - np.log(u[i]), lp[c])
    return out.reshape(p.shape[0], -1)


@functools.lru_cache(maxsize=64)
def _hann(n: int) -> tuple[np.ndarray, float]:
    """Periodic Hann window of n samples (read-only) and its sum of squares."""
    from scipy import signal  # lazy: keeps `terrainctl --help` fast
    w = signal.get_window("hann", n)
    w.flags.writeable = False
    return w, float(np.sum(w * w))


def welch_psd(data: np.ndarray, rate_hz: float, nperseg: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD along the last axis: periodic Hann window, 50 % overlap, each frame's mean
    removed, one-sided density (the same numbers as scipy.signal.welch with those settings,
    computed without its per-call overhead so one segment classifies in well under 1 ms)."""
    data = np.asarray(data, dtype=np.float64)
    n = data.shape[-1]
    nps = min(n, nperseg or max(16, n // 4 * 2))
    step = nps - nps // 2
    n_fr = (n - nps) // step + 1
    win, wss = _hann(nps)
    idx = np.arange(n_fr)[:, None] * step + np.arange(nps)[None, :]
    frames = data[..., idx]  # (..., n_fr, nps)
    frames = frames - frames.mean(axis=-1, keepdims=True)
    spec = np.fft.rfft(frames * win, axis=-1)
    p = (spec.real ** 2 + spec.imag ** 2).mean(axis=-2) / (rate_hz * wss)
    if nps % 2 == 0:
        p[..., 1:-1] *= 2.0
    else:
        p[..., 1:] *= 2.0
    return np.fft.rfftfreq(nps, 1.0 / rate_hz), p


def band_bins(f: np.ndarray, band_hz: tuple[float, float], spacing_hz: float) -> list[np.ndarray]:
    """Groups of Welch bins: consecutive bins inside the band, ``spacing_hz`` wide each."""
    lo, hi = band_hz
    inside = np.nonzero((f >= lo) & (f <= hi))[0]
    if inside.size == 0:
        raise UsageError(f"band {lo:g}-{hi:g} Hz holds no frequency bin (resolution {f[1] - f[0]:.3g} Hz)")
    df = f[1] - f[0]
    per = max(1, int(round(spacing_hz / df)))
    return [inside[i:i + per] for i in range(0, inside.size - per + 1, per)] or [inside]


def logpsd_from_psd(f: np.ndarray, p: np.ndarray, band_hz: tuple[float, float], spacing_hz: float) -> np.ndarray:
    """(n_seg, n_ch, n_f) PSD -> (n_seg, n_ch * n_bins) log10 features."""
    groups = band_bins(f, band_hz, spacing_hz)
    lo, per, ng = int(groups[0][0]), len(groups[0]), len(groups)
    if all(len(g) == per for g in groups):
        binned = p[..., lo:lo + per * ng].reshape(*p.shape[:-1], ng, per).mean(axis=-1)
    else:
        binned = np.stack([p[..., g].mean(axis=-1) for g in groups], axis=-1)
    return np.log10(np.maximum(binned, 1e-30)).reshape(p.shape[0], -1)


def logpsd_features(seg: SegmentSet, spec: PSDSpec) -> np.ndarray:
    f, p = welch_psd(seg.data, seg.rate_hz, spec.nperseg)
    return logpsd_from_psd(f, p, spec.band_hz, spec.spacing_hz)


@functools.lru_cache(maxsize=32)
def _grid(lo: float, hi: float, n: int) -> np.ndarray:
    g = np.geomspace(lo, hi, n)
    g.flags.writeable = False
    return g


@dataclass(frozen=True)
class TICSpec:
    """Definition of the virtual-input spatial-spectrum feature (stored in model files)."""

    segment_m: float = 1.0       # travel per segment
    window_m: float = 0.5        # travel per Welch window (sets the spatial resolution)
    n_grid: tuple[float, float] = (3.0, 40.0)  # spatial band, cycles/m
    n_points: int = 24
    vertical: str = "vertical_velocity"
    roll: str = "roll_rate"

    def grid(self) -> np.ndarray:
        return _grid(float(self.n_grid[0]), float(self.n_grid[1]), int(self.n_points))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "tic", "segment_m": self.segment_m, "window_m": self.window_m,
                "n_grid": list(self.n_grid), "n_points": self.n_points,
                "vertical": self.vertical, "roll": self.roll}

    @staticmethod
    def from_dict(d: dict) -> "TICSpec":
        return TICSpec(float(d["segment_m"]), float(d["window_m"]), tuple(map(float, d["n_grid"])),
                       int(d["n_points"]), str(d["vertical"]), str(d["roll"]))


def track_speed(log: Log, t: np.ndarray | None = None) -> np.ndarray | None:
    """Ground speed of the wheels (tracks), 0.5 (|v_l| + |v_r|), at times ``t`` (or at the
    wheel-speed stamps), or None without wheel speeds. Unlike the forward speed it is not zero
    when a skid-steer robot turns in place: the wheels still roll over (and scrub) the ground at
    this speed, which sets the rate at which they meet its texture."""
    if not log.has("wheel_speed_l", "wheel_speed_r"):
        return None
    df = log.aligned(["wheel_speed_l", "wheel_speed_r"])
    u = 0.5 * (np.abs(df["wheel_speed_l"].to_numpy()) + np.abs(df["wheel_speed_r"].to_numpy()))
    if t is None:
        return u
    return np.interp(t, df["t"].to_numpy(), u)


def run_speed(log: Log) -> float:
    """Median speed of the run: odometry or commanded speed, else the wheels' track speed
    (which turning in place keeps above zero), else the simulator's stated speed."""
    for name in ("odom_speed", "cmd_speed"):
        if log.has(name) and log[name].n:
            v = float(np.nanmedian(np.abs(log[name].v.astype(np.float64))))
            if v > 0:
                return v
    u = track_speed(log)
    if u is not None:
        v = float(np.nanmedian(u))
        if v > 0:
            return v
    raise NotEnoughDataError(f"{log.label}: the robot does not move (no odom_speed/cmd_speed, wheel speeds zero): "
                             "no spatial frequency")


def tic_segments(log: Log, spec: TICSpec) -> SegmentSet:
    v = run_speed(log)
    channel = spec.roll if log.has(spec.roll) else "gyro_x"
    vertical = spec.vertical
    if vertical == "vertical_velocity" and not log.has(vertical) and log.has("accel_z"):
        vertical = "accel_z"  # integrated in the frequency domain (divided by j w)
    seg = cut_segments(log, [vertical, channel], spec.segment_m / v)
    if not np.all(np.isfinite(seg.speed) & (seg.speed > 0)):
        u = track_speed(log, 0.5 * (seg.start_s + seg.end_s))
        if u is not None:
            seg.speed = np.where(np.isfinite(seg.speed) & (seg.speed > 0), seg.speed, u)
    # Segments where the wheels stand still carry no spatial information: mapped at the run's speed.
    seg.speed = np.where(np.isfinite(seg.speed) & (seg.speed > 0.02), seg.speed, v)
    return seg


def virtual_input_features(seg: SegmentSet, spec: TICSpec, model: VehicleModel) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) features, each (n_seg, n_points): log10 spatial PSD of the virtual inputs."""
    fs = seg.rate_hz
    n_grid = spec.grid()
    log_grid = np.log(n_grid)
    lefts, rights = [], []
    responses: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # G1, G3 per window length, this call only
    for i in range(seg.n):
        v = float(seg.speed[i])
        if n_grid[-1] * v > 0.5 * fs:
            raise NotEnoughDataError(
                f"{seg.run}: at {v:.2f} m/s and {fs:g} Hz the spatial grid's top {n_grid[-1]:g} cycles/m "
                f"is above the Nyquist frequency ({0.5 * fs / v:.1f} cycles/m); lower the grid or sample faster")
        nps = int(min(seg.data.shape[-1], max(16, round(spec.window_m / v * fs))))
        win, wss = _hann(nps)
        step = max(1, nps // 2)
        x = seg.data[i]
        starts = range(0, x.shape[-1] - nps + 1, step)
        frames = np.stack([x[:, s:s + nps] for s in starts], axis=0)  # (n_fr, 2, nps)
        frames = frames - frames.mean(axis=-1, keepdims=True)
        spec_c = np.fft.rfft(frames * win, axis=-1)
        f = np.fft.rfftfreq(nps, 1.0 / fs)[1:]  # DC carries no profile information (G(0) = 0)
        vz = spec_c[:, 0, 1:]
        if seg.channels[0].startswith("accel"):
            vz = vz / (2j * np.pi * f)  # acceleration -> vertical velocity
        if nps not in responses:
            responses[nps] = (model.g1.response(f), model.g3.response(f))
        g1, g3 = responses[nps]
        # Eq 17 in closed form: X1 = (Ydot/G1 + w_roll/G3)/4, X2 = (Ydot/G1 - w_roll/G3)/4.
        a, b = vz / g1, spec_c[:, 1, 1:] / g3
        xl, xr = (a + b) / 4.0, (a - b) / 4.0
        scale = 2.0 / (fs * wss)
        pl = np.mean(np.abs(xl) ** 2, axis=0) * scale
        pr = np.mean(np.abs(xr) ** 2, axis=0) * scale
        log_n = np.log(f / v)
        # S_n(n) = v S_t(n v): the temporal PSD of a profile traversed at speed v.
        lefts.append(np.interp(log_grid, log_n, np.log10(np.maximum(pl * v, 1e-30))))
        rights.append(np.interp(log_grid, log_n, np.log10(np.maximum(pr * v, 1e-30))))
    return np.array(lefts).reshape(-1, n_grid.size), np.array(rights).reshape(-1, n_grid.size)
