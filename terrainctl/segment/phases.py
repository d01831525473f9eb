"""Increasing-rate phase detection (VFR rises, FSP holds) and fixed analysis windows."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ChannelMissingError, UsageError
from ..log import Log
from .gyro import (  # noqa: F401  (estimate_bias, white_noise_std: also importable from here)
    debiased_rate,
    estimate_bias,
    gap_free_pieces,
    hysteresis_state,
    moving_average,
    white_noise_std,
)

# A rate below this (rad/s, ~2.9 deg/s) is never called a turn, whatever the noise floor says
# (field gyros carry vibration ripple of a degree per second or more).
MIN_TURN_RATE = 0.05
# Robot linear speed below this (m/s) counts as standing still (static friction to break).
STILL_SPEED = 0.02


@dataclass(frozen=True)
class Segment:
    index: int
    start_s: float
    end_s: float
    kind: str            # "rise" (zero -> peak), "hold" (constant commanded rate), "turn" (fallback)
    direction: str       # "left" (rate > 0, counter-clockwise) or "right" (rate < 0)
    peak_rate: float     # rad/s, signed, gyro bias removed
    frequency_hz: float  # command frequency of the half cycle (NaN for holds)
    speed: float         # m/s, mean linear speed over the segment (NaN when unknown)
    kept: bool = True
    after_rest: bool = False  # first turn from standstill: carries the static-friction breakaway
    reason: str = ""          # why a segment was not kept

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["duration_s"] = self.duration_s
        return d


@dataclass
class SegmentResult:
    segments: list[Segment]
    kind: str                 # "rise" or "hold"
    bias: float               # rad/s, median gyro bias removed
    noise: float              # rad/s, white-noise std of the gyro rate
    threshold: float          # rad/s, hysteresis threshold of the lobe detector
    t: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    rate: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))  # bias removed
    notes: list[str] = field(default_factory=list)

    def kept(self, include_after_rest: bool = True) -> list[Segment]:
        return [s for s in self.segments if s.kept and (include_after_rest or not s.after_rest)]

    def to_frame(self) -> pd.DataFrame:
        cols = ["index", "start_s", "end_s", "duration_s", "kind", "direction", "peak_rate",
                "frequency_hz", "speed", "kept", "after_rest", "reason"]
        return pd.DataFrame([s.to_dict() for s in self.segments], columns=cols)


# ---------------------------------------------------------------------------------------------
# VFR rises


@dataclass
class _Lobe:
    sign: int
    t_zero: float
    t_peak: float
    peak: float
    complete: bool
    after_rest: bool
    piece: int


def _line(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares slope and intercept (closed form; np.polyfit is slow on tiny arrays)."""
    xm, ym = float(x.sum()) / x.size, float(y.sum()) / y.size
    dx = x - xm
    sxx = float(dx @ dx)
    if sxx == 0.0:
        return 0.0, ym
    c1 = float(dx @ (y - ym)) / sxx
    return c1, ym - c1 * xm


def _parabola(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares c2, c1, c0 of y = c2 x^2 + c1 x + c0 (normal equations by Cramer's rule:
    called once per lobe, where np.polyfit / np.linalg.solve overheads dominate)."""
    scale = float(np.max(np.abs(x))) or 1.0
    u = x / scale
    u2 = u * u
    n = float(u.size)
    s1, s2 = float(u.sum()), float(u2.sum())
    s3, s4 = float(u2 @ u), float(u2 @ u2)
    t0, t1, t2 = float(y.sum()), float(u @ y), float(u2 @ y)
    # | s4 s3 s2 | |a2|   |t2|
    # | s3 s2 s1 | |a1| = |t1|
    # | s2 s1 n  | |a0|   |t0|
    det = s4 * (s2 * n - s1 * s1) - s3 * (s3 * n - s1 * s2) + s2 * (s3 * s1 - s2 * s2)
    if abs(det) < 1e-12 * max(s4 * s2 * n, 1e-300):
        return 0.0, 0.0, t0 / n
    a2 = (t2 * (s2 * n - s1 * s1) - s3 * (t1 * n - s1 * t0) + s2 * (t1 * s1 - s2 * t0)) / det
    a1 = (s4 * (t1 * n - s1 * t0) - t2 * (s3 * n - s1 * s2) + s2 * (s3 * t0 - t1 * s2)) / det
    a0 = (s4 * (s2 * t0 - s1 * t1) - s3 * (s3 * t0 - s2 * t1) + t2 * (s3 * s1 - s2 * s2)) / det
    return a2 / scale ** 2, a1 / scale, a0


def _zero_crossing(tp: np.ndarray, rp: np.ndarray, rs: np.ndarray, j: int, a: int,
                   sign: int) -> float:
    """Sub-sample zero crossing near smoothed crossing j (rs[j]*sign <= 0 < rs[j+1]*sign)."""
    m = max(2, a - j)
    lo, hi = max(0, j - m), min(rp.size, a + 1)
    tt = tp[lo:hi] - tp[j]
    if tt.size >= 3:
        c1, c0 = _line(tt, rp[lo:hi])
        if c1 * sign > 0:
            tz = -c0 / c1
            if tt[0] <= tz <= tt[-1]:
                return float(tp[j] + tz)
    if j + 1 < rs.size and rs[j + 1] != rs[j]:
        f = -rs[j] / (rs[j + 1] - rs[j])
        return float(tp[j] + np.clip(f, 0.0, 1.0) * (tp[j + 1] - tp[j]))
    return float(tp[j])


def _onset_from_rest(tp: np.ndarray, rp: np.ndarray, j: int, a: int, sign: int,
                     t_min: float) -> float:
    lo, hi = j, min(rp.size, a + 1)
    y = sign * rp[lo:hi]
    ok = y > 0
    if ok.sum() >= 3:
        c1, c0 = _line(tp[lo:hi][ok] - tp[j], np.sqrt(y[ok]))
        if c1 > 0:
            t0 = tp[j] - c0 / c1
            if t_min <= t0 <= tp[min(a, rp.size - 1)]:
                return float(t0)
    return float(tp[j])


def _peak(tp: np.ndarray, rp: np.ndarray, rs: np.ndarray, j: int, p: int,
          sign: int) -> tuple[float, float]:
    """Peak time and value: parabola through the raw rate around the smoothed maximum p."""
    w = max(3, int(round(0.3 * (p - j))))
    lo, hi = max(0, p - w), min(rp.size, p + w + 1)
    tt = tp[lo:hi] - tp[p]
    if tt.size >= 5:
        c2, c1, c0 = _parabola(tt, rp[lo:hi])
        if c2 * sign < 0:
            tv = -c1 / (2.0 * c2)
            if tt[0] <= tv <= tt[-1]:
                return float(tp[p] + tv), float(c0 - c1 * c1 / (4.0 * c2))
    return float(tp[p]), float(rs[p])


def _lobes(t: np.ndarray, r: np.ndarray, h: float, smooth_n: int, rest_s: float,
           noise: float) -> list[_Lobe]:
    out: list[_Lobe] = []
    floor_sd = noise / np.sqrt(smooth_n)
    for k, (a0, b0) in enumerate(gap_free_pieces(t)):
        tp, rp = t[a0:b0], r[a0:b0]
        if tp.size < 8:
            continue
        rs = moving_average(rp, smooth_n)
        state = hysteresis_state(rs, h)
        starts = np.concatenate(([0], np.flatnonzero(np.diff(state)) + 1))
        ends = np.concatenate((starts[1:], [state.size]))
        loud = np.abs(rs) >= h
        # index of the last loud sample at or before each index (-1: none yet)
        last_loud = np.maximum.accumulate(np.where(loud, np.arange(loud.size), -1))
        for i, (a, b) in enumerate(zip(starts, ends)):
            sign = int(state[a])
            if sign == 0:
                continue
            search_lo = int(starts[i - 1]) if i > 0 else 0
            seg = sign * rs[search_lo:a]
            nz = np.flatnonzero(seg <= 0.0)
            if nz.size == 0:
                continue  # the piece begins mid-lobe: no zero crossing to start from
            j = search_lo + int(nz[-1])
            jl = int(last_loud[j - 1]) if j > 0 else -1
            quiet_since = tp[jl] if jl >= 0 else tp[0]
            after_rest = (tp[j] - quiet_since) >= rest_s
            if after_rest:
                # from yaw rest the rate leaves zero tangentially (about quadratically), so a
                # noise crossing somewhere in the quiet stretch says nothing: fit sqrt(rate)
                # against time between the noise floor and the threshold, extrapolate to zero
                floor = np.flatnonzero(sign * rs[search_lo:a] <= 2.0 * floor_sd)
                jf = search_lo + int(floor[-1]) if floor.size else j
                j = max(j, jf)
                t_zero = _onset_from_rest(tp, rp, j, a, sign, quiet_since)
            else:
                t_zero = _zero_crossing(tp, rp, rs, j, a, sign)
            p = j + int(np.argmax(sign * rs[j:b]))
            complete = not (b == state.size and p >= b - 2)
            t_peak, peak = _peak(tp, rp, rs, j, p, sign)
            out.append(_Lobe(sign, t_zero, max(t_peak, t_zero), peak, complete, after_rest, k))
    return out


def _command_crossings(ct: np.ndarray, cv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times where the command changes sign (midpoint of any zero plateau) and the new sign."""
    s = np.sign(cv).astype(np.int8)
    nzi = np.flatnonzero(s != 0)
    if nzi.size < 2:
        return np.zeros(0), np.zeros(0, dtype=np.int8)
    sv = s[nzi]
    flip = np.flatnonzero(np.diff(sv) != 0)
    t_last = ct[nzi[flip]]
    t_next = ct[nzi[flip + 1]]
    # after a straight stretch the half cycle starts at the last zero command before the turn
    t_before = ct[np.maximum(nzi[flip + 1] - 1, 0)]
    cross = np.where(t_next - t_last > 0.5, t_before, 0.5 * (t_last + t_next))
    first = ct[max(int(nzi[0]) - 1, 0)]
    return np.concatenate(([first], cross)), np.concatenate(([sv[0]], sv[flip + 1]))


def find_rise_segments(t: np.ndarray, rate: np.ndarray, *, cmd_t: np.ndarray | None = None,
                       cmd: np.ndarray | None = None, min_fraction: float = 0.35,
                       rest_s: float = 0.5, smooth_s: float = 0.03) -> SegmentResult:
    """Each lobe's rise from the zero crossing to the peak (0 -> +peak and 0 -> -peak).

    ``rate`` is the raw gyro z rate (rad/s) on stamps ``t``; the bias is estimated and removed.
    A lobe whose peak is below ``min_fraction`` of the typical (90th percentile) peak is a cycle
    the robot failed to follow and is reported with kept=False.
    """
    t, r, bias_t, noise, notes = debiased_rate(t, rate, cmd_t, cmd)
    fs = 1.0 / float(np.median(np.diff(t)))
    smooth_n = max(1, int(round(smooth_s * fs)) | 1)
    amp = float(np.percentile(np.abs(r), 99))
    h = max(5.0 * noise / np.sqrt(smooth_n), MIN_TURN_RATE, 0.08 * amp)
    lobes = _lobes(t, r, h, smooth_n, rest_s, noise)

    full = [lb for lb in lobes if lb.complete]
    ref = float(np.percentile([abs(lb.peak) for lb in full], 90)) if full else 0.0
    cz, cs = (np.zeros(0), np.zeros(0, dtype=np.int8))
    starts_cmd = np.zeros(0)
    if cmd_t is not None and cmd is not None and len(cmd_t) > 2:
        ct_a, cv_a = np.asarray(cmd_t, float), np.asarray(cmd, float)
        cz, cs = _command_crossings(ct_a, cv_a)
        starts_cmd = ct_a[1:][(cv_a[:-1] == 0.0) & (cv_a[1:] != 0.0)]
    for lb in lobes:
        if lb.after_rest and starts_cmd.size:
            # causality: a turn from yaw rest cannot begin before the command leaves zero
            k = int(np.searchsorted(starts_cmd, lb.t_peak)) - 1
            if k >= 0 and lb.t_zero < starts_cmd[k] < lb.t_peak:
                lb.t_zero = float(starts_cmd[k])

    segs: list[Segment] = []
    dt = 1.0 / fs
    # without a command, a rise shorter than two smoothing spans is taken for yaw jitter (field
    # logs); with one, every commanded half cycle counts however fast
    min_rise = 3 * dt if cz.size >= 2 else max(3 * dt, 2.0 * smooth_s)
    for i, lb in enumerate(lobes):
        freq = float("nan")
        if cz.size >= 2:
            k = int(np.searchsorted(cz, lb.t_zero + 0.5 * dt, side="right")) - 1
            if 0 <= k < cz.size and cs[k] != lb.sign:
                k -= 1  # the robot lags more than a quarter period: the previous half cycle
            if 0 <= k < cz.size - 1:
                freq = 1.0 / (2.0 * (cz[k + 1] - cz[k]))
        else:
            nb = lobes[i + 1] if i + 1 < len(lobes) else None
            pv = lobes[i - 1] if i > 0 else None
            if nb is not None and nb.piece == lb.piece and nb.sign != lb.sign:
                freq = 1.0 / (2.0 * (nb.t_zero - lb.t_zero))
            elif pv is not None and pv.piece == lb.piece and pv.sign != lb.sign:
                freq = 1.0 / (2.0 * (lb.t_zero - pv.t_zero))
        reason = ""
        if not lb.complete:
            reason = "cut by the end of the log or a gap"
        elif abs(lb.peak) < min_fraction * ref:
            reason = f"peak {abs(lb.peak):.3f} rad/s < {min_fraction:.2f} x typical {ref:.3f}: not followed"
        elif lb.t_peak - lb.t_zero < min_rise:
            reason = f"rise shorter than {min_rise:.2f} s (yaw jitter, not a turn)"
        segs.append(Segment(index=i, start_s=lb.t_zero, end_s=lb.t_peak, kind="rise",
                            direction="left" if lb.sign > 0 else "right", peak_rate=lb.peak,
                            frequency_hz=float(freq), speed=float("nan"), kept=not reason,
                            after_rest=lb.after_rest, reason=reason))
    return SegmentResult(segs, "rise", float(np.median(bias_t)), noise, h, t, r, notes)


# ---------------------------------------------------------------------------------------------
# FSP / spiral holds


def find_hold_segments(t: np.ndarray, rate: np.ndarray, cmd_t: np.ndarray, cmd: np.ndarray, *,
                       settle_s: float = 0.3, min_hold_s: float = 0.15) -> SegmentResult:
    """Constant-command holds, minus a settling time for the rate lag; kept when |rate| grows."""
    cmd_t = np.asarray(cmd_t, dtype=np.float64)
    cmd = np.asarray(cmd, dtype=np.float64)
    t, r, bias_t, noise, notes = debiased_rate(t, rate, cmd_t, cmd)
    fs = 1.0 / float(np.median(np.diff(t)))
    change = np.flatnonzero(np.diff(cmd) != 0) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [cmd.size]))
    segs: list[Segment] = []
    prev_level = 0.0
    t_last_nonzero = -np.inf
    for a, b in zip(starts, ends):
        level = float(cmd[a])
        t0 = float(cmd_t[a])
        t1 = float(cmd_t[b]) if b < cmd.size else float(cmd_t[-1])
        if abs(level) < 1e-9:
            prev_level = 0.0
            continue
        lo, hi = t0 + settle_s, t1
        if hi - lo < min_hold_s:
            prev_level = level
            continue
        i0, i1 = np.searchsorted(t, [lo, hi])
        n_expect = (hi - lo) * fs
        reason = ""
        if i1 - i0 < max(3, 0.8 * n_expect):
            reason = "message dropout inside the hold"
        mean_rate = float(np.mean(r[i0:i1])) if i1 > i0 else float("nan")
        if not reason and abs(level) < abs(prev_level) and np.sign(level) == np.sign(prev_level):
            reason = "decreasing rate step"
        after_rest = (prev_level == 0.0) and (t0 - t_last_nonzero >= 0.5)
        segs.append(Segment(index=len(segs), start_s=lo, end_s=hi, kind="hold",
                            direction="left" if level > 0 else "right", peak_rate=mean_rate,
                            frequency_hz=float("nan"), speed=float("nan"), kept=not reason,
                            after_rest=bool(after_rest), reason=reason))
        prev_level = level
        t_last_nonzero = t1
    h = max(5.0 * noise, MIN_TURN_RATE)
    return SegmentResult(segs, "hold", float(np.median(bias_t)), noise, h, t, r, notes)


def _looks_like_holds(cmd_t: np.ndarray, cmd: np.ndarray) -> bool:
    """Holds (FSP/spiral) when constant non-zero command runs >= 0.4 s cover most turning time."""
    nz = cmd != 0
    if cmd.size < 3 or not nz.any():
        return False
    change = np.flatnonzero(np.diff(cmd) != 0) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [cmd.size]))
    t_end = np.append(cmd_t, cmd_t[-1])
    dur = t_end[ends] - cmd_t[starts]
    turning = cmd[starts] != 0
    long_runs = dur[turning & (dur >= 0.4)].sum()
    total = dur[turning].sum()
    return total > 0 and long_runs / total > 0.5


def _segment_speeds(log: Log, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Mean linear speed over each [start, end] (vectorised with cumulative sums).

    Missing samples (NaN) are left out of each mean; a span with no finite sample takes the
    speed interpolated at its middle. The first of command, odometry and wheel speeds present
    is used (wheel speeds: the mean of the two sides).
    """
    starts = np.atleast_1d(np.asarray(starts, dtype=np.float64))
    ends = np.atleast_1d(np.asarray(ends, dtype=np.float64))
    out = np.full(starts.size, np.nan)
    if starts.size == 0:
        return out
    for names in (("cmd_speed",), ("odom_speed",), ("wheel_speed_l", "wheel_speed_r")):
        if log.has(*names):
            acc = np.zeros(starts.size)
            for nm in names:
                c = log.channels[nm]
                v = c.v.astype(np.float64)
                finite = np.isfinite(v)
                cs = np.concatenate(([0.0], np.cumsum(np.where(finite, v, 0.0))))
                cn = np.concatenate(([0], np.cumsum(finite)))
                i0 = np.searchsorted(c.t, starts, side="left")
                i1 = np.searchsorted(c.t, ends, side="right")
                cnt = cn[i1] - cn[i0]
                mid = np.interp(0.5 * (starts + ends), c.t[finite], v[finite]) if finite.any() \
                    else np.full(starts.size, np.nan)
                acc += np.where(cnt > 0, (cs[i1] - cs[i0]) / np.maximum(cnt, 1), mid)
            return np.round(acc / len(names), 9)
    return out


def _detection_smoothing(log: Log) -> float:
    """Smoothing span (s) of the lobe detector: 30 ms, or one current period when the motor
    currents are logged much slower than the gyro (the MCR samples cannot resolve finer phases,
    and field gyros carry vibration ripple that would otherwise split turns into many lobes)."""
    g = log.channels["gyro_z"]
    rates = [log.channels[n].rate_hz for n in ("motor_current_l", "motor_current_r") if log.has(n)]
    rates = [r for r in rates if np.isfinite(r) and r > 0]
    if rates and np.isfinite(g.rate_hz) and min(rates) < g.rate_hz / 3.0:
        return max(0.03, 1.0 / min(rates))
    return 0.03


def segment_log(log: Log, kind: str = "auto", **kwargs: Any) -> SegmentResult:
    """Segment a log's gyro z rate: "rise" (VFR/field turns), "hold" (FSP/spiral) or "auto"."""
    if not log.has("gyro_z"):
        raise ChannelMissingError(f"{log.label}: segmentation needs gyro_z (rate of turn)")
    g = log.channels["gyro_z"]
    has_cmd = log.has("cmd_yaw_rate") and log.channels["cmd_yaw_rate"].n > 2
    if kind not in ("auto", "rise", "hold"):
        raise UsageError(f"segment kind must be auto, rise or hold, not {kind!r}")
    if kind == "auto":
        kind = "hold" if has_cmd and _looks_like_holds(log.channels["cmd_yaw_rate"].t,
                                                        log.channels["cmd_yaw_rate"].v) else "rise"
    if kind == "hold":
        if not has_cmd:
            raise ChannelMissingError(f"{log.label}: hold segmentation needs cmd_yaw_rate")
        c = log.channels["cmd_yaw_rate"]
        res = find_hold_segments(g.t, g.v, c.t, c.v, **kwargs)
    else:
        c = log.channels.get("cmd_yaw_rate") if has_cmd else None
        if "smooth_s" not in kwargs:
            kwargs["smooth_s"] = _detection_smoothing(log)
        res = find_rise_segments(g.t, g.v, cmd_t=c.t if c is not None else None,
                                 cmd=c.v if c is not None else None, **kwargs)
    segs = []
    speeds = _segment_speeds(log, np.array([s.start_s for s in res.segments]),
                             np.array([s.end_s for s in res.segments]))
    for s, v in zip(res.segments, speeds):
        after_rest = bool(s.after_rest)
        if after_rest:
            # yaw rest while driving straight is no standstill: no static friction to break
            before = float(_segment_speeds(log, [s.start_s - 0.5], [s.start_s])[0])
            after_rest = bool(not np.isfinite(before) or abs(before) < STILL_SPEED)
        segs.append(replace(s, speed=float(v), after_rest=after_rest))
    res.segments = segs
    return res


# ---------------------------------------------------------------------------------------------
# fixed windows


def fixed_windows(t: np.ndarray, duration: float, overlap: float = 0.0) -> np.ndarray:
    """Windows [start, end) of ``duration`` s stepping by duration*(1-overlap), inside t's span.

    Returns an (n, 2) float array; n = 0 when the span is shorter than one window.
    """
    if not duration > 0:
        raise UsageError(f"window duration must be > 0 s, not {duration}")
    if not 0.0 <= overlap < 1.0:
        raise UsageError(f"window overlap must be in [0, 1), not {overlap}")
    t = np.asarray(t, dtype=np.float64)
    if t.size == 0:
        return np.zeros((0, 2))
    t0, t1 = float(np.nanmin(t)), float(np.nanmax(t))
    step = duration * (1.0 - overlap)
    n = int(np.floor((t1 - t0 - duration) / step + 1e-9)) + 1 if t1 - t0 >= duration - 1e-12 else 0
    starts = t0 + step * np.arange(max(n, 0))
    return np.column_stack((starts, starts + duration))
