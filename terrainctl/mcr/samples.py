"""Per-sample MCR table: (rate of turn, motor current) pairs inside the kept increasing-rate
segments, aligned on the current's own stamps (currents are often the slower topic, e.g.
6.5 Hz against a 100 Hz gyro on the Husky, and interpolating current would invent samples)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..errors import ChannelMissingError, NotEnoughDataError, UsageError
from ..log import Channel, Log, Pairing, parse_delay, parse_window, resample
from ..segment import SegmentResult, segment_log

SIDES = ("both", "l", "r")
# Skid-steer robots with four drives log per-wheel currents; a side is the mean of its wheels.
_SIDE_WHEELS = {"l": ("l", "fl", "rl"), "r": ("r", "fr", "rr")}
# Below this |rate| (rad/s, ~2.9 deg/s) a field-log sample is not counted as turning.
FALLBACK_TURN_RATE = 0.05
# Samples this long after a turn onset from rest are left out (breakaway current), s.
BREAKAWAY_S = 0.8


@dataclass
class McrData:
    samples: pd.DataFrame
    segmentation: SegmentResult
    notes: list[str] = field(default_factory=list)
    fallback: bool = False   # True: all turning samples were used, not increasing-rate phases


def side_current(log: Log, side: str) -> Channel | None:
    """Motor current of one side ('l' or 'r'): its channel, or the mean of its wheels' channels."""
    names = [f"motor_current_{w}" for w in _SIDE_WHEELS[side] if log.has(f"motor_current_{w}")]
    if not names:
        return None
    if len(names) == 1 or names[0] == f"motor_current_{side}":
        return log.channels[names[0]]
    base = log.channels[names[0]]
    vals = np.nanmean([resample(log.channels[n], base.t) for n in names], axis=0)
    return Channel(f"motor_current_{side}", "A", base.t, vals, "mean of " + ", ".join(names))


def _speed_channel(log: Log) -> Channel | None:
    for n in ("cmd_speed", "odom_speed"):
        if log.has(n):
            return log.channels[n]
    if log.has("wheel_speed_l", "wheel_speed_r"):
        lc = log.channels["wheel_speed_l"]
        v = 0.5 * (lc.v + resample(log.channels["wheel_speed_r"], lc.t))
        return Channel("speed", "m/s", lc.t, v, "mean wheel speed")
    return None


def _window_integral(t: np.ndarray, v: np.ndarray, good: np.ndarray, x: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(integral of the linear interpolant of v, length covered) from t[0] to x over the good
    segments (both ends finite, no gap). Exact for the piecewise-linear signal and continuous
    in x, so a window edge that rounds onto either side of a sample changes nothing."""
    dt = np.diff(t)
    seg = np.where(good, 0.5 * (v[:-1] + v[1:]) * dt, 0.0)
    ci = np.concatenate(([0.0], np.cumsum(seg)))
    cl = np.concatenate(([0.0], np.cumsum(np.where(good, dt, 0.0))))
    x = np.clip(x, t[0], t[-1])
    k = np.clip(np.searchsorted(t, x, side="right") - 1, 0, t.size - 2)
    u = x - t[k]
    ok = good[k]
    slope = np.where(ok, (v[k + 1] - v[k]) / np.where(dt[k] > 0, dt[k], 1.0), 0.0)
    part = np.where(ok, u * (v[k] + 0.5 * slope * u), 0.0)
    return ci[k] + part, cl[k] + np.where(ok, u, 0.0)


def pairing_of(log: Log) -> Pairing:
    """The log's current pairing (``log.meta["metadata"]["sensors"]``), the default when unset.
    The default is the period mean: the BorealTC Husky's currents fit as means over their
    period (pooled on all five terrains; run by run 21 of 32), and no delay is identifiable
    there (benchmarks/mcr_current_pairing.py, docs/mcr.md)."""
    sensors = (log.meta.get("metadata") or {}).get("sensors") or {}
    if not isinstance(sensors, dict):   # a hand-written file's free-form sensor description
        sensors = {}
    return Pairing(parse_window(sensors.get("current_window", "period"), log.label),
                   parse_delay(sensors.get("current_delay", 0.0), log.label))


def _rate_at(gyro: Channel, tc: np.ndarray, pairing: Pairing | None = None) -> np.ndarray:
    """Rate for the current stamps ``tc`` under ``pairing``: the time average of the gyro's
    linear interpolant over a window of the pairing's length centred on ``tc - delay``, or the
    interpolated rate there ("instant", a zero length, or a gyro less than 3x faster than a
    "period" window's currents: a mean over fewer samples would only blur). The average comes
    from the exact running integral at the window edges: counting the samples inside an
    inclusive window took one more on one side whenever the stamps fell on the gyro grid
    (floating-point rounding), a half-period time offset. Gyro gaps and non-finite samples are
    left out of the window, not bridged."""
    pairing = pairing or Pairing()
    x = tc - pairing.delay
    om = resample(gyro, x)
    if tc.size < 2 or gyro.t.size < 2 or pairing.window == "instant":
        return om
    if pairing.window == "period":
        width = float(np.median(np.diff(tc)))
        if not np.isfinite(gyro.rate_hz) or gyro.rate_hz * width < 3.0:
            return om
    else:
        width = float(pairing.window)
        if width <= 0.0:
            return om
    t, v = gyro.t, gyro.v.astype(np.float64)
    dt = np.diff(t)
    good = np.isfinite(v[:-1]) & np.isfinite(v[1:]) & (dt > 0) & (dt <= gyro.gap_threshold())
    vz = np.where(np.isfinite(v), v, 0.0)
    i_lo, l_lo = _window_integral(t, vz, good, x - 0.5 * width)
    i_hi, l_hi = _window_integral(t, vz, good, x + 0.5 * width)
    cover = l_hi - l_lo
    mean = np.where(cover > 0, (i_hi - i_lo) / np.where(cover > 0, cover, 1.0), np.nan)
    # no rate outside the gyro's span or inside its gaps (as resample); a single non-finite
    # gyro sample at the stamp is no reason to drop a window its neighbours cover
    span = resample(Channel(gyro.name, gyro.unit, t, np.zeros(t.size), ""), x)
    return np.where(np.isfinite(span), mean, np.nan)


def _side_currents(log: Log, side: str, notes: list[str]) -> dict[str, Channel]:
    """The motor current channel of each wanted side that the log has (a note for a missing
    one); ChannelMissingError when it has none."""
    wanted = ("l", "r") if side == "both" else (side,)
    currents = {s: side_current(log, s) for s in wanted}
    missing = [s for s, c in currents.items() if c is None]
    if len(missing) == len(wanted):
        raise ChannelMissingError(
            f"{log.label}: MCR needs motor current ({' or '.join('motor_current_' + s for s in wanted)})")
    for s in missing:
        notes.append(f"no motor current for side {s}; using the other side only")
        del currents[s]
    return currents


def mcr_data(log: Log, side: str = "both", kind: str = "auto", min_segments: int = 3,
             min_samples: int = 20, include_after_rest: bool = False) -> McrData:
    """Segment ``log`` and collect the MCR samples of its kept increasing-rate segments.

    With fewer than ``min_segments`` kept segments (field logs without clean manoeuvres) all
    samples turning faster than FALLBACK_TURN_RATE are used instead, with a note. Raises
    NotEnoughDataError when even that leaves fewer than ``min_samples`` per side.
    """
    if side not in SIDES:
        raise UsageError(f"--side must be one of {', '.join(SIDES)}, not {side!r}")
    log.require("gyro_z")
    notes: list[str] = []
    currents = _side_currents(log, side, notes)
    pairing = pairing_of(log)

    seg = segment_log(log, kind=kind)
    notes.extend(seg.notes)
    kept = seg.kept(include_after_rest=include_after_rest)
    gyro = Channel("omega", "rad/s", seg.t, seg.rate, "gyro_z minus bias")
    speed_ch = _speed_channel(log)
    extra = [n for n in ("motor_temperature", "battery_voltage") if log.has(n)]
    # the static-friction breakaway after a rest decays over a few tenths of a second: samples
    # that close to a turn onset do not belong to the terrain's curve
    onsets = np.array([s.start_s for s in seg.segments if s.after_rest])
    starts = np.array([s.start_s for s in kept])
    ends = np.array([s.end_s for s in kept])
    idx = np.array([s.index for s in kept], dtype=int)

    def collect(fallback: bool) -> pd.DataFrame:
        frames = []
        for s, cur in currents.items():
            ok = np.isfinite(cur.v)
            tc, ic = cur.t[ok], cur.v[ok]
            om = _rate_at(gyro, tc, pairing)
            if fallback:
                sel = np.isfinite(om) & (np.abs(om) > max(FALLBACK_TURN_RATE, seg.threshold))
                segno = np.full(tc.size, -1, dtype=int)
            else:
                k = np.searchsorted(starts, tc, side="right") - 1
                inside = (k >= 0) & (tc <= ends[np.clip(k, 0, None)]) if starts.size else np.zeros(tc.size, bool)
                sel = inside & np.isfinite(om)
                if onsets.size and not include_after_rest:
                    ko = np.searchsorted(onsets, tc, side="right") - 1
                    near = (ko >= 0) & (tc - onsets[np.clip(ko, 0, None)] < BREAKAWAY_S)
                    sel &= ~near
                segno = np.where(inside, idx[np.clip(k, 0, None)] if idx.size else -1, -1)
            d = {"t": tc[sel], "omega": om[sel], "current": ic[sel],
                 "speed": resample(speed_ch, tc[sel]) if speed_ch is not None else np.full(int(sel.sum()), np.nan),
                 "side": np.full(int(sel.sum()), s, dtype=object), "segment": segno[sel]}
            for n in extra:
                d[n] = resample(log.channels[n], tc[sel])
            frames.append(pd.DataFrame(d))
        df = pd.concat(frames, ignore_index=True)
        df["direction"] = np.where(df["omega"].to_numpy() >= 0, "left", "right")
        return df

    fallback = len(kept) < min_segments
    df = collect(False) if not fallback else None
    if df is not None and df.groupby("side").size().min() < min_samples:
        fallback = True
    if fallback:
        notes.append(f"{len(kept)} usable increasing-rate segment(s) of {len(seg.segments)} found; "
                     f"fell back to all samples turning faster than "
                     f"{max(FALLBACK_TURN_RATE, seg.threshold):.3f} rad/s")
        df = collect(True)
    per_side = df.groupby("side").size()
    if df.empty or per_side.min() < min_samples:
        top = float(np.nanmax(np.abs(seg.rate))) if seg.rate.size else 0.0
        raise NotEnoughDataError(
            f"{log.label}: not enough turning for an MCR curve: found {len(seg.segments)} "
            f"increasing-rate segment(s) ({len(kept)} usable) and {int(per_side.min()) if not df.empty else 0} "
            f"current sample(s) turning faster than {max(FALLBACK_TURN_RATE, seg.threshold):.3f} rad/s "
            f"(peak |rate| {top:.3f} rad/s); need at least {min_samples}")
    return McrData(df, seg, notes, fallback)


def mcr_samples(log: Log, side: str = "both", **kwargs) -> pd.DataFrame:
    """Columns t, omega (rad/s, bias removed), current (A), speed (m/s), side ('l'/'r'),
    segment (index, -1 in fallback), direction, + motor_temperature / battery_voltage if logged.
    One row per current sample per side inside the kept increasing-rate segments."""
    return mcr_data(log, side=side, **kwargs).samples
