"""Automatic segmentation of turning manoeuvres into increasing-rate phases, and fixed windows.

Ojeda et al. use only the parts of a manoeuvre where |rate of turn| increases (0 -> +peak and
0 -> -peak of each VFR half cycle, or the constant-rate holds of a spiral), because standstill
friction and the hysteresis of decreasing rate make the other parts different. The paper finds
them "by heuristic rules"; here they are found from the gyro alone (the command, when logged,
only supplies the command frequency and tells holds from sinusoids):

1. split the rate trace at message gaps (a phase cut by a gap is never guessed across);
2. estimate the gyro bias from quiet stretches near zero rate (interpolated over time, so a
   drifting bias is followed) and subtract it;
3. find lobes with a hysteresis sign detector on a lightly smoothed trace (threshold above the
   noise floor, so noise near zero cannot split a lobe);
4. refine each lobe's zero crossing by a straight-line fit of the raw rate through zero, and its
   peak by a parabola fit around the maximum (both unbiased for smooth signals, sub-sample);
5. reject lobes whose peak is a small fraction of the typical peak (cycles the robot failed to
   follow) and flag the first lobe after a rest (static-friction breakaway).
"""

from __future__ import annotations

from .phases import (
    Segment,
    SegmentResult,
    find_hold_segments,
    find_rise_segments,
    fixed_windows,
    segment_log,
)

__all__ = [
    "Segment",
    "SegmentResult",
    "find_hold_segments",
    "find_rise_segments",
    "fixed_windows",
    "segment_log",
]
