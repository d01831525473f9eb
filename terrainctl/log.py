"""The Log container: canonical channels, each on its own time stamps, plus provenance.

Channels keep their native rates (an IMU at 100 Hz and motor currents at 6.5 Hz stay as
recorded); ``Log.aligned`` builds one table on a common time base when an analysis needs it,
without extrapolating past a channel's span and without interpolating across gaps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np

if TYPE_CHECKING:  # pandas is imported when a table is built (start-up time of the CLI)
    import pandas as pd

from .channels import CHANNELS
from .errors import ChannelMissingError, InputError, NotEnoughDataError


@dataclass
class Channel:
    name: str
    unit: str
    t: np.ndarray  # seconds, strictly increasing float64
    v: np.ndarray  # float64 values (object array for label channels)
    source: str = ""

    @property
    def is_label(self) -> bool:
        return self.v.dtype == object

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def rate_hz(self) -> float:
        """Nominal rate: samples over the span. Not 1 / median step, which a sensor that
        delivers in bursts (IMU messages in pairs 0.4 ms apart) turns into a much higher rate."""
        if self.t.size < 2:
            return float("nan")
        span = float(self.t[-1] - self.t[0])
        return (self.t.size - 1) / span if span > 0 else float("nan")

    def gap_threshold(self) -> float:
        """A step longer than this is a gap: 5 nominal periods (tolerates jitter and bursts)."""
        if self.t.size < 2:
            return float("inf")
        return 5.0 * float(self.t[-1] - self.t[0]) / (self.t.size - 1)

    def gaps(self) -> list[tuple[float, float]]:
        if self.t.size < 2:
            return []
        dt = np.diff(self.t)
        idx = np.nonzero(dt > self.gap_threshold())[0]
        return [(float(self.t[i]), float(self.t[i + 1])) for i in idx]


@dataclass
class TopicInfo:
    topic: str
    type: str
    count: int
    rate_hz: float                  # messages over the topic's span (nominal rate)
    encoding: str = ""              # message encoding / serialization format
    reason: str = ""                # why it is not decoded ("" = decodable)

    def to_dict(self) -> dict[str, Any]:
        return {"topic": self.topic, "type": self.type, "count": self.count,
                "rate_hz": _finite_or_none(self.rate_hz), "encoding": self.encoding,
                "decoded": not self.reason, "reason": self.reason}


def _finite_or_none(x: float) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


@dataclass
class Log:
    channels: dict[str, Channel]
    format: str
    paths: list[str]
    time_base: str = "log_time"
    topics: list[TopicInfo] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)  # profile geometry, sidecar truth, ...
    run: str = ""

    # -- access -------------------------------------------------------------------------
    def has(self, *names: str) -> bool:
        return all(n in self.channels for n in names)

    def require(self, *names: str) -> None:
        missing = [n for n in names if n not in self.channels]
        if missing:
            have = ", ".join(sorted(self.channels)) or "none"
            raise ChannelMissingError(
                f"{self.label}: required channel(s) {', '.join(missing)} missing (have: {have})")

    def __getitem__(self, name: str) -> Channel:
        self.require(name)
        return self.channels[name]

    @property
    def label(self) -> str:
        return self.run or (", ".join(self.paths) if self.paths else "<log>")

    @property
    def start_s(self) -> float:
        starts = [c.t[0] for c in self.channels.values() if c.t.size]
        return float(min(starts)) if starts else 0.0

    @property
    def end_s(self) -> float:
        ends = [c.t[-1] for c in self.channels.values() if c.t.size]
        return float(max(ends)) if ends else 0.0

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def add(self, name: str, t: np.ndarray, v: np.ndarray, unit: str | None = None,
            source: str = "") -> None:
        if unit is None:
            unit = CHANNELS[name].unit if name in CHANNELS else ""
        t = np.asarray(t, dtype=np.float64)
        v = np.asarray(v) if np.asarray(v).dtype == object else np.asarray(v, dtype=np.float64)
        self.channels[name] = Channel(name, unit, t, v, source)

    # -- alignment ----------------------------------------------------------------------
    def aligned(self, names: Iterable[str], rate_hz: float | None = None,
                base: str | None = None, optional: Iterable[str] = ()) -> pd.DataFrame:
        """One table with column ``t`` (s) and one column per channel on a common time base.

        The base is a uniform grid at ``rate_hz``, or the stamps of channel ``base``, or (default)
        the stamps of the fastest requested channel. Rows are restricted to the span every
        required channel covers (no extrapolation); a value that would be interpolated across a
        gap of its channel is NaN. Optional channels that are absent are omitted.
        """
        import pandas as pd
        names = list(names)
        self.require(*names)
        opt = [n for n in optional if n in self.channels and n not in names]
        cols = names + opt
        if not cols:
            raise NotEnoughDataError(f"{self.label}: no channels to align")
        chans = [self.channels[n] for n in cols]
        req = [self.channels[n] for n in names] or chans
        if any(c.t.size == 0 for c in req):
            empty = [c.name for c in req if c.t.size == 0]
            raise NotEnoughDataError(f"{self.label}: channel(s) {', '.join(empty)} hold no samples")
        lo = max(float(c.t[0]) for c in req)
        hi = min(float(c.t[-1]) for c in req)
        if hi <= lo:
            raise NotEnoughDataError(f"{self.label}: channels {', '.join(names)} do not overlap in time")
        if rate_hz:
            tb = lo + np.arange(int(np.floor((hi - lo) * rate_hz)) + 1) / rate_hz
        else:
            ref = self.channels[base] if base else max(req, key=lambda c: (c.rate_hz if np.isfinite(c.rate_hz) else 0))
            tb = ref.t[(ref.t >= lo) & (ref.t <= hi)]
        out = {"t": tb}
        for c in chans:
            out[c.name] = resample(c, tb)
        return pd.DataFrame(out)

    def series(self, name: str) -> pd.Series:
        import pandas as pd
        c = self[name]
        return pd.Series(c.v, index=pd.Index(c.t, name="t"), name=name)


def resample(c: Channel, tb: np.ndarray) -> np.ndarray:
    """Values of channel ``c`` at times ``tb``: linear for numbers, previous value for labels.

    NaN outside the channel's span and inside its gaps (never bridged)."""
    if c.t.size == 0:
        return np.full(tb.shape, np.nan) if not c.is_label else np.full(tb.shape, None, dtype=object)
    j = np.searchsorted(c.t, tb, side="right")  # c.t[j-1] <= tb < c.t[j]
    inside = (tb >= c.t[0]) & (tb <= c.t[-1])
    jl = np.clip(j - 1, 0, c.t.size - 1)
    jr = np.clip(j, 0, c.t.size - 1)
    step = c.t[jr] - c.t[jl]
    in_gap = step > c.gap_threshold()
    exact = c.t[jl] == tb
    bad = ~inside | (in_gap & ~exact)
    if c.is_label:
        out = c.v[jl].copy()
        out[bad] = None
        return out
    vals = np.interp(tb, c.t, c.v.astype(np.float64))
    vals[bad] = np.nan
    return vals


def run_labels(log: Log) -> list[str]:
    """The runs a log holds: the distinct values of its ``run`` channel in order of appearance
    (a testbed log holds one run per load), else the log itself as one run. fit, diagnose and
    report count runs this way."""
    c = log.channels.get("run")
    if c is None or not c.n:
        return [log.label]
    labels = [str(v) for v in c.v if v is not None and str(v) != ""]
    return list(dict.fromkeys(labels)) or [log.label]


def count_runs(logs: list[Log]) -> int:
    return sum(len(run_labels(log)) for log in logs)


# What a sensors table (a profile's [sensors], a metadata file's "sensors") may say: how a
# motor-current sample meets the gyro in the MCR table, and the declared noise sd of the
# testbed's force sensors (docs/profiles.md).
SENSOR_KEYS = ("current_window", "current_delay", "noise_sd")
# the channels whose noise the drawbar fit weighs (diagnose/drawbar_eiv.py)
NOISE_SD_CHANNELS = ("drawbar_pull", "wheel_torque", "sinkage", "normal_load")


@dataclass(frozen=True)
class Pairing:
    """How a motor-current sample meets the gyro (a property of the current sensor, from the
    profile's or the metadata file's ``[sensors]``: docs/profiles.md). ``window``: "period"
    (the mean over the current's sampling period), "instant" (the rate interpolated at the
    stamp) or a length in seconds; ``delay``: how much later than the middle of that window
    the current is stamped (s)."""
    window: str | float = "period"
    delay: float = 0.0


def parse_window(value: object, where: str) -> str | float:
    """``current_window``: "period", "instant" or a non-negative length in seconds."""
    if isinstance(value, str) and value in ("period", "instant"):
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value) \
            and value >= 0:
        return float(value)
    raise InputError(f"{where}: current_window must be \"period\", \"instant\" or a length in "
                     f"seconds >= 0, not {value!r}")


def parse_noise_sd(value: object, where: str) -> dict[str, float]:
    """``noise_sd``: a table channel -> sd, a number in the channel's SI unit (N, N*m, m) or
    text "VALUE UNIT" (e.g. "0.1 mm"); finite and >= 0. Returns SI values."""
    from .channels import to_canonical
    from .errors import ProfileError
    if not isinstance(value, dict) or not value:
        raise InputError(f"{where}: noise_sd must be a table of channel = sd, not {value!r}")
    out = {}
    for ch, v in value.items():
        if ch not in NOISE_SD_CHANNELS:
            raise InputError(f"{where}: noise_sd of {ch!r}: only {', '.join(NOISE_SD_CHANNELS)}")
        factor, text = 1.0, v
        if isinstance(v, str):
            num, _, unit = v.strip().partition(" ")
            try:
                factor, text = to_canonical(ch, unit.strip() or CHANNELS[ch].unit)[0], float(num)
            except (ValueError, ProfileError) as exc:
                raise InputError(f"{where}: noise_sd of {ch} must be a number or \"VALUE UNIT\" "
                                 f"in units of {CHANNELS[ch].unit} ({exc})") from None
        if not isinstance(text, (int, float)) or isinstance(text, bool) or not np.isfinite(text) \
                or text < 0:
            raise InputError(f"{where}: noise_sd of {ch} must be a finite sd >= 0 "
                             f"({CHANNELS[ch].unit}), not {v!r}")
        out[ch] = float(text) * factor
    return out


def parse_delay(value: object, where: str) -> float:
    """``current_delay``: a finite number of seconds (negative: the current is stamped early)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value) \
            and abs(value) <= 10.0:
        return float(value)
    raise InputError(f"{where}: current_delay must be a number of seconds within +-10 s, "
                     f"not {value!r}")
