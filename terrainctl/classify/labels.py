"""Ground-truth labels for segments: from the terrain channel, the simulator's sidecar, or the
name of the folder holding the log (the BorealTC layout: ASPHALT/imu_00.csv)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ChannelMissingError, UsageError
from ..log import Log

LABEL_SOURCES = ("terrain", "sidecar", "dirname")
SIDE_CHANNEL = {"both": "terrain", "left": "terrain_l", "right": "terrain_r"}
SIDE_KEY = {"both": "terrain", "left": "left", "right": "right"}


def _majority(values: np.ndarray, purity: float) -> str | None:
    vals = [str(v) for v in values if v is not None and str(v) not in ("", "nan", "None")]
    if not vals:
        return None
    names, counts = np.unique(vals, return_counts=True)
    k = int(np.argmax(counts))
    return str(names[k]) if counts[k] >= purity * len(values) else None


def segment_labels(log: Log, start_s: np.ndarray, end_s: np.ndarray, source: str = "terrain",
                   side: str = "both", purity: float = 0.8) -> list[str | None]:
    """One label per segment, or None where the segment is not at least ``purity`` one terrain."""
    source = source.lower()
    if source == "dirname":
        name = Path(log.paths[0]).resolve().parent.name if log.paths else ""
        if not name:
            raise UsageError(f"{log.label}: no folder name to take the label from")
        return [name] * len(start_s)
    if source == "terrain":
        ch = SIDE_CHANNEL[side]
        if not log.has(ch) and side != "both":
            ch = "terrain"
        if not log.has(ch):
            raise ChannelMissingError(f"{log.label}: --label-from terrain needs a {ch} channel")
        c = log[ch]
        out = []
        for a, b in zip(start_s, end_s):
            m = (c.t >= a) & (c.t < b)
            out.append(_majority(c.v[m], purity) if m.any() else None)
        return out
    if source == "sidecar":
        truth = log.meta.get("truth")
        if not truth:
            raise UsageError(f"{log.label}: --label-from sidecar but the log has no .truth.json sidecar")
        intervals = truth.get("terrain_intervals")
        if not intervals:
            lab = truth.get("terrain")
            if isinstance(lab, str):
                return [lab] * len(start_s)
            raise UsageError(f"{log.label}: sidecar has no terrain_intervals")
        key = SIDE_KEY[side]
        out = []
        for a, b in zip(start_s, end_s):
            cover: dict[str, float] = {}
            for iv in intervals:
                ov = min(b, float(iv["end_s"])) - max(a, float(iv["start_s"]))
                if ov > 0:
                    lab = str(iv.get(key, iv.get("terrain")))
                    cover[lab] = cover.get(lab, 0.0) + ov
            best = max(cover, key=cover.get) if cover else None
            out.append(best if best is not None and cover[best] >= purity * (b - a) else None)
        return out
    raise UsageError(f"--label-from must be one of {', '.join(LABEL_SOURCES)}, got {source!r}")
