"""Per-segment feature matrices of one run, for every classifier method: the log-PSD (in
temporal or spatial frequency) with optional per-segment channel statistics and motion
features, and the TIC virtual-input spatial spectra per side. ``psd_matrix`` is the one place
that turns raw segment samples into log-PSD feature rows, used by training, by `classify` and by
the on-line ``classify_window``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ChannelMissingError
from ..log import Log
from ..vibration.features import (MIN_TRACK_SPEED, PSDSpec, TICSpec, cut_segments, logpsd_from_psd, spatial_logpsd,
                                  tic_segments, virtual_input_features, welch_psd)
from ..vibration.model import VehicleModel
from .labels import segment_labels

WHEELS = ("wheel_speed_l", "wheel_speed_r")
MOTION_COLUMNS = ("forward_speed", "turn_speed", "track_speed")


@dataclass
class SegmentFeatures:
    """Features of one run's segments (both sides stacked for TIC)."""

    run: str
    start_s: np.ndarray
    end_s: np.ndarray
    side: list[str]
    X: np.ndarray
    y: list[str | None]
    raw: Any = None  # method-specific cache (e.g. the unbinned PSD for tuning)
    speed: np.ndarray | None = None  # per-segment forward speed |v|, m/s, where known

    @property
    def n(self) -> int:
        return int(self.start_s.size)

    def labelled(self) -> np.ndarray:
        return np.array([v is not None for v in self.y], dtype=bool)


def segment_stats(data: np.ndarray) -> np.ndarray:
    """(n_seg, n_ch, n_samp) -> (n_seg, 2 n_ch): mean and standard deviation of each channel."""
    if data.shape[1] == 0:
        return np.zeros((data.shape[0], 0))
    return np.hstack([data.mean(axis=-1), data.std(axis=-1)])


def motion_from_wheels(wheels: np.ndarray) -> np.ndarray:
    """(n_seg, 2, n_samp) left/right wheel speeds -> (n_seg, 3): forward speed |mean (l + r)/2|,
    turn speed |mean (r - l)/2| (yaw rate times half the effective track, robot-agnostic) and
    track speed mean (|l| + |r|)/2, the rate at which the wheels meet the ground (nonzero when
    turning in place)."""
    left, right = wheels[:, 0], wheels[:, 1]
    return np.column_stack([np.abs(0.5 * (left + right).mean(axis=-1)), np.abs(0.5 * (right - left).mean(axis=-1)),
                            0.5 * (np.abs(left) + np.abs(right)).mean(axis=-1)])


def psd_matrix(data: np.ndarray, rate_hz: float, spec: PSDSpec) -> tuple[np.ndarray, tuple]:
    """Feature rows from raw segments (n_seg, n_ch, n_samp), channels in ``spec.columns()``
    order: PSD channels, then stats channels, then (with motion features, spatial frequency or
    speed correction) the two wheel speeds. Columns: spectra, stats, motion features, then the
    speed covariate (speed correction). Returns X and the cache (f, psd, extra) used to re-bin when tuning."""
    n_psd, n_stats = len(spec.channels), len(spec.stats_channels)
    f, p = welch_psd(data[:, :n_psd], rate_hz, spec.nperseg)
    extra = segment_stats(data[:, n_psd:n_psd + n_stats])
    motion = motion_from_wheels(data[:, n_psd + n_stats:]) if spec.needs_wheels() else np.zeros((data.shape[0], 0))
    if spec.frequency == "spatial":
        spectra = spatial_logpsd(f, p, motion[:, 2], spec)
    else:
        spectra = logpsd_from_psd(f, p, spec.band_hz, spec.spacing_hz)
    extra = np.hstack([extra, motion if spec.motion_features else np.zeros((data.shape[0], 0))])
    if spec.speed_correction:
        extra = np.hstack([extra, speed_covariate(motion[:, 2])[:, None]])
    return np.hstack([spectra, extra]), (f, p, extra)


def speed_covariate(track: np.ndarray) -> np.ndarray:
    """log10 of the track speed, held at MIN_TRACK_SPEED below it (a standing robot's
    vibration does not keep falling with a speed that no longer drives it)."""
    u = np.nan_to_num(np.asarray(track, dtype=np.float64), nan=MIN_TRACK_SPEED)
    return np.log10(np.maximum(u, MIN_TRACK_SPEED))


def psd_features(log: Log, spec: PSDSpec, label_from: str | None) -> SegmentFeatures:
    cols = spec.columns()
    if spec.needs_wheels() and not log.has(*WHEELS):
        raise ChannelMissingError(f"{log.label}: motion features and spatial frequency need wheel_speed_l/r")
    seg = cut_segments(log, cols, spec.segment_s, spec.rate_hz)
    X, raw = psd_matrix(seg.data, seg.rate_hz, spec)
    speed = _forward_speed(log, seg)
    y = segment_labels(log, seg.start_s, seg.end_s, label_from) if label_from else [None] * seg.n
    return SegmentFeatures(log.label, seg.start_s, seg.end_s, ["both"] * seg.n, X, y, raw=raw, speed=speed)


def _forward_speed(log: Log, seg) -> np.ndarray | None:
    """Per-segment forward speed |v| (m/s): from the wheel speeds, else the odometry or
    commanded speed cut_segments averaged, else None (leave-speed-out then has no speeds)."""
    mid = 0.5 * (seg.start_s + seg.end_s)
    if log.has(*WHEELS):
        w = log.aligned(list(WHEELS))
        v = np.abs(0.5 * (w[WHEELS[0]].to_numpy() + w[WHEELS[1]].to_numpy()))
        return np.interp(mid, w["t"].to_numpy(), v)
    sp = np.asarray(seg.speed, dtype=np.float64)
    return sp.copy() if sp.size == seg.n and np.isfinite(sp).any() else None


def tic_features(log: Log, spec: TICSpec, vehicle: VehicleModel, label_from: str | None) -> SegmentFeatures:
    seg = tic_segments(log, spec)
    left, right = virtual_input_features(seg, spec, vehicle)
    if label_from:
        yl = segment_labels(log, seg.start_s, seg.end_s, label_from, side="left")
        yr = segment_labels(log, seg.start_s, seg.end_s, label_from, side="right")
    else:
        yl = yr = [None] * seg.n
    forward = _forward_speed(log, seg)
    speed = None if forward is None else np.concatenate([forward, forward])
    return SegmentFeatures(log.label, np.concatenate([seg.start_s, seg.start_s]),
                           np.concatenate([seg.end_s, seg.end_s]),
                           ["left"] * seg.n + ["right"] * seg.n, np.vstack([left, right]), list(yl) + list(yr),
                           speed=speed)
