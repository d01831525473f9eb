"""What a log holds: the result behind `terrainctl info` (and the report's data overview)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..log import Log

# |rate| above this on a gyro channel is implausible for a ground robot in rad/s
# (~1150 deg/s) but typical for a gyro logged in deg/s.
GYRO_DEG_SUSPECT_RAD_S = 20.0


def plausibility_warnings(log: Log) -> list[str]:
    out = []
    for axis in "xyz":
        c = log.channels.get(f"gyro_{axis}")
        if c is not None and c.n and np.nanmax(np.abs(c.v)) > GYRO_DEG_SUSPECT_RAD_S:
            out.append(f"gyro_{axis} reaches {np.nanmax(np.abs(c.v)):.1f} rad/s: the source is "
                       "probably in deg/s (set unit = \"deg/s\" in the profile)")
    az = log.channels.get("accel_z")
    if az is not None and az.n:
        med = float(np.nanmedian(az.v))
        if 0.5 < abs(med) < 1.5:
            out.append(f"accel_z median {med:.2f}: the source is probably in g (set unit = \"g\")")
    out.extend(gap_warnings(log))
    return out


MAX_GAP_LINES = 5


def _separates_runs(run: Any, a: float, b: float) -> bool:
    """True when the ``run`` label before the gap (at ``a``) differs from the one after (``b``):
    the pause between two testbed runs, not missing data."""
    if run is None or run.n < 2:
        return False
    i = int(np.searchsorted(run.t, a, side="right")) - 1
    j = int(np.searchsorted(run.t, b, side="left"))
    return 0 <= i < run.n and j < run.n and run.v[i] != run.v[j]


def _clusters(gaps: list[tuple[float, float, str]]) -> list[tuple[float, float, list[str]]]:
    """Gaps of several channels that overlap in time, as one (start, longest, channels): the
    same pause ends a 100 Hz and a 10 Hz channel at different stamps."""
    out: list[list] = []
    for a, b, name in sorted(gaps):
        if out and a < out[-1][3]:
            cur = out[-1]
            cur[1], cur[3] = max(cur[1], b - a), max(cur[3], b)
            cur[2].append(name)
        else:
            out.append([a, b - a, [name], b])
    return [(a, longest, names) for a, longest, names, _ in out]


def gap_warnings(log: Log) -> list[str]:
    """One warning per gap: a gap that several channels share (the logger paused) is one
    warning naming them, and a pause where the run label changes is no warning at all."""
    run = log.channels.get("run")
    gaps = [(a, b, c.name) for c in log.channels.values() for a, b in c.gaps()
            if not _separates_runs(run, a, b)]
    clusters = _clusters(gaps)
    n_channels = len(log.channels)
    out = []
    for a, longest, names in clusters[:MAX_GAP_LINES]:
        names = sorted(set(names))
        where = (f"all {n_channels} channels" if len(names) == n_channels > 1 else ", ".join(names))
        out.append(f"gap of {longest:.3g} s in the data at t = {a:.6g} s ({where}; not interpolated)")
    rest = clusters[MAX_GAP_LINES:]
    if rest:
        out.append(f"{len(rest)} more gap(s) in the data, longest {max(g[1] for g in rest):.3g} s "
                   "(not interpolated)")
    return out


def _log_duration(log: Log) -> float:
    """First to last message of the whole log (every topic), as `mcap info` and
    `ros2 bag info` report it; the span of the channels where the reader cannot tell."""
    span = log.meta.get("log_span_s")
    return float(span[1] - span[0]) if span else log.duration_s


def summarize(log: Log) -> dict[str, Any]:
    channels = {}
    rules = log.meta.get("channel_rules", {})
    for name in sorted(log.channels):
        c = log.channels[name]
        nan = 0 if c.is_label else int(np.isnan(c.v).sum())
        channels[name] = {
            "unit": c.unit, "n": c.n, "rate_hz": c.rate_hz if c.n > 1 else None,
            "start_s": float(c.t[0]) if c.n else None, "end_s": float(c.t[-1]) if c.n else None,
            "nan": nan, "source": c.source, "rule": rules.get(name, ""),
        }
    warnings = list(dict.fromkeys(log.warnings + plausibility_warnings(log)))
    return {
        "format": log.format,
        "paths": log.paths,
        "run": log.run,
        "profile": log.meta.get("profile", ""),
        "duration_s": _log_duration(log),
        "channels_span_s": log.duration_s,
        "time_base": log.time_base,
        "topics": [t.to_dict() for t in log.topics],
        "channels": channels,
        "warnings": warnings,
    }
