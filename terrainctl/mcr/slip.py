"""Slip feature: w_diff = w_gyro - w_odo at the rate peaks vs command frequency (Eq 8).

Reported ``omega_diff`` is signed by the turn direction, sign(w) (w_gyro - w_odo), so that for
left and right turns alike > 0 means the encoders registered less rotation than the gyro (skid)
and < 0 means they registered more (slip), the reading of the paper's Fig 16.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..log import Channel, Log, resample
from ..segment import SegmentResult


@dataclass(frozen=True)
class SlipPoint:
    t: float
    frequency_hz: float
    omega_diff: float    # rad/s, signed by turn direction (> 0 skid, < 0 slip)
    direction: str
    peak_rate: float
    segment: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def track_width(log: Log) -> float | None:
    # Profile geometry or the log's metadata file; never the simulator's truth sidecar.
    tw = (log.meta.get("geometry") or {}).get("track_width")
    return float(tw) if tw else None


def odometry_rate(log: Log) -> Channel | None:
    """w_odo: odom_yaw_rate, else (v_r - v_l) / track_width from the wheel speeds."""
    if log.has("odom_yaw_rate"):
        return log.channels["odom_yaw_rate"]
    b = track_width(log)
    if b and log.has("wheel_speed_l", "wheel_speed_r"):
        lc = log.channels["wheel_speed_l"]
        vr = resample(log.channels["wheel_speed_r"], lc.t)
        return Channel("odom_yaw_rate", "rad/s", lc.t, (vr - lc.v) / b, "wheel speeds / track_width")
    return None


def _window_means(t: np.ndarray, v: np.ndarray, lo: np.ndarray,
                  hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cs = np.concatenate(([0.0], np.cumsum(v)))
    i0 = np.searchsorted(t, lo, side="left")
    i1 = np.searchsorted(t, hi, side="right")
    cnt = i1 - i0
    return np.where(cnt > 0, (cs[i1] - cs[i0]) / np.maximum(cnt, 1), np.nan), cnt


def slip_at_peaks(log: Log, seg: SegmentResult, window_s: float = 0.05) -> list[SlipPoint]:
    """One point per kept rise segment, comparing the two rates over the same time span.

    An encoder rate is a tick count over its sample period, stamped at the period's end, so an
    odometry sample stands for (t - T_odo, t]. The odometry samples stamped within
    (t_peak - window_s, t_peak + window_s + T_odo] are averaged, and the gyro is averaged over
    the span they cover. At 100 Hz that is about +-50 ms around the peak. At 6.5 Hz (Husky) it is
    the one or two periods holding the peak; comparing a 6.5 Hz encoder rate with the gyro at
    the instant of the peak would read the encoders' half-period lag as skid."""
    odo = odometry_rate(log)
    if odo is None or seg.kind != "rise":
        return []
    ok = np.isfinite(odo.v)
    ot, ov = odo.t[ok], odo.v[ok]
    kept = seg.kept()
    if ot.size < 2 or not kept or seg.t.size < 2:
        return []
    period = float(np.median(np.diff(ot)))
    tp = np.array([s.end_s for s in kept])
    i0 = np.searchsorted(ot, tp - window_s, side="right")
    i1 = np.searchsorted(ot, tp + window_s + period, side="right")
    n = i1 - i0
    cs = np.concatenate(([0.0], np.cumsum(ov)))
    wo = np.where(n > 0, (cs[i1] - cs[i0]) / np.maximum(n, 1), np.nan)
    first = ot[np.clip(i0, 0, ot.size - 1)]
    last = ot[np.clip(i1 - 1, 0, ot.size - 1)]
    # the odometry samples must be contiguous (no gap) for the span to mean anything
    contiguous = (last - first) <= (n - 1) * 1.5 * period + 1e-9
    wg, ng = _window_means(seg.t, seg.rate, first - period, last)
    good = (n > 0) & contiguous & (ng > 0)
    out: list[SlipPoint] = []
    for s, g, o, ok_ in zip(kept, wg, wo, good):
        if not ok_:
            continue
        sign = 1.0 if s.peak_rate >= 0 else -1.0
        out.append(SlipPoint(float(s.end_s), s.frequency_hz, float(sign * (g - o)), s.direction,
                             s.peak_rate, s.index))
    return out


def slip_summary(points: list[SlipPoint]) -> dict[str, float]:
    """Mean omega_diff in the lowest and highest third of the command-frequency range.

    The sand signature (Fig 16) is slip (< 0) in both; other terrains skid (> 0) at low
    frequency. Bands are relative to the log's own range so VFR logs with other period
    schedules stay comparable. Without frequencies (field logs) only the overall mean is set.
    """
    nan = float("nan")
    out = {"slip_mean": nan, "slip_low_freq": nan, "slip_high_freq": nan,
           "slip_sign_low": nan, "slip_sign_high": nan, "sand_signature": nan,
           "slip_f_low_max": nan, "slip_f_high_min": nan}
    if not points:
        return out
    d = np.array([p.omega_diff for p in points])
    f = np.array([p.frequency_hz for p in points])
    out["slip_mean"] = float(np.mean(d))
    fin = np.isfinite(f)
    if fin.sum() >= 3 and np.ptp(f[fin]) > 0:
        lo_max = float(np.min(f[fin]) + np.ptp(f[fin]) / 3.0)
        hi_min = float(np.max(f[fin]) - np.ptp(f[fin]) / 3.0)
        low, high = d[fin & (f <= lo_max)], d[fin & (f >= hi_min)]
        if low.size and high.size:
            out.update(slip_low_freq=float(np.mean(low)), slip_high_freq=float(np.mean(high)),
                       slip_f_low_max=lo_max, slip_f_high_min=hi_min)
            out["slip_sign_low"] = float(np.sign(out["slip_low_freq"]))
            out["slip_sign_high"] = float(np.sign(out["slip_high_freq"]))
            out["sand_signature"] = float(out["slip_low_freq"] < 0 and out["slip_high_freq"] < 0)
    return out
