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
    for c in log.channels.values():
        gaps = c.gaps()
        if gaps:
            longest = max(b - a for a, b in gaps)
            out.append(f"{c.name}: {len(gaps)} gap(s) in the data, longest {longest:.3g} s "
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
