"""Per-sample single-wheel testbed arrays from a Log, filtered to physically valid samples.

slip i = 1 - V/(r w); theta1 = acos(1 - z/r). Torque comes from ``wheel_torque`` or, with a
current-to-torque map, from ``motor_current``: T = kt (I - I0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np

from ..errors import ChannelMissingError, NotEnoughDataError, UsageError
from ..formatting import counts_text
from ..log import Log
from .soils import Wheel

REQUIRED = ("normal_load", "sinkage", "wheel_omega", "carriage_speed")


@dataclass(frozen=True)
class TestbedSamples:
    t: np.ndarray
    W: np.ndarray            # N
    T: np.ndarray            # N*m
    z: np.ndarray            # m
    omega: np.ndarray        # rad/s
    V: np.ndarray            # m/s
    slip: np.ndarray         # -
    theta1: np.ndarray       # rad
    dp: Optional[np.ndarray]  # N, None when drawbar_pull is not in the log
    run: np.ndarray          # object array of run labels, one per sample
    wheel: Wheel
    label: str
    torque_source: str       # "wheel_torque" or "motor_current"
    n_total: int
    n_kept: int
    dropped: dict[str, int] = field(default_factory=dict)
    temperature: Optional[np.ndarray] = None   # degC when motor_temperature is present

    __test__ = False  # not a pytest class despite the name

    @property
    def n(self) -> int:
        return int(self.W.size)

    @property
    def n_dropped(self) -> int:
        return self.n_total - self.n_kept

    @property
    def has_dp(self) -> bool:
        return self.dp is not None and bool(np.isfinite(self.dp).all())

    def counts(self) -> dict[str, Any]:
        return {"n_total": self.n_total, "n_kept": self.n_kept, "n_dropped": self.n_dropped,
                "dropped_by_reason": dict(self.dropped)}

    def subset(self, mask: np.ndarray) -> "TestbedSamples":
        def pick(a: Optional[np.ndarray]) -> Optional[np.ndarray]:
            return None if a is None else a[mask]
        return TestbedSamples(t=self.t[mask], W=self.W[mask], T=self.T[mask], z=self.z[mask],
                              omega=self.omega[mask], V=self.V[mask], slip=self.slip[mask],
                              theta1=self.theta1[mask], dp=pick(self.dp), run=self.run[mask],
                              wheel=self.wheel, label=self.label, torque_source=self.torque_source,
                              n_total=self.n_total, n_kept=int(np.count_nonzero(mask)),
                              dropped=dict(self.dropped), temperature=pick(self.temperature))


def wheel_geometry(log: Log, wheel_radius: Optional[float] = None,
                   wheel_width: Optional[float] = None) -> Wheel:
    """Options first, then the log's metadata file (<log>.meta.json) or profile geometry.
    Never the simulator's truth sidecar: a real log has none."""
    geo = dict(log.meta.get("geometry") or {})
    r = wheel_radius if wheel_radius is not None else geo.get("wheel_radius")
    b = wheel_width if wheel_width is not None else geo.get("wheel_width")
    if r is None or b is None:
        raise UsageError(f"{log.label}: wheel geometry unknown; give --wheel-radius and --wheel-width (m) "
                         "or write them into <log>.meta.json (docs/formats.md)")
    r, b = float(r), float(b)
    if not (r > 0 and b > 0):
        raise UsageError(f"wheel radius and width must be positive (got r={r}, b={b})")
    return Wheel(r, b)


def testbed_samples(log: Log, wheel_radius: Optional[float] = None,
                    wheel_width: Optional[float] = None, *, torque_constant: Optional[float] = None,
                    current_offset: float = 0.0, slip_min: float = 0.0, slip_max: float = 0.95,
                    min_samples: int = 1) -> TestbedSamples:
    """Samples on the stamps of ``normal_load``; dropped: non-finite, slip outside
    [slip_min, slip_max], sinkage <= 0 (or >= r), W <= 0, T <= 0 (a driven wheel)."""
    # Channels first: on a log that is not a testbed log, "channel missing" is the real problem,
    # and asking for wheel geometry would send the user the wrong way.
    log.require(*REQUIRED)
    wheel = wheel_geometry(log, wheel_radius, wheel_width)
    if torque_constant is not None:
        log.require("motor_current")
        torque_name = "motor_current"
    elif log.has("wheel_torque"):
        torque_name = "wheel_torque"
    elif log.has("motor_current"):
        raise UsageError(f"{log.label}: no wheel_torque channel; give --torque-constant (N*m/A) "
                         "to derive torque from motor_current")
    else:
        raise ChannelMissingError(f"{log.label}: need wheel_torque, or motor_current with --torque-constant")
    optional = [n for n in ("drawbar_pull", "run", "motor_temperature") if log.has(n)]
    df = log.aligned(list(REQUIRED) + [torque_name], base="normal_load", optional=optional)
    W = df["normal_load"].to_numpy(float)
    z = df["sinkage"].to_numpy(float)
    om = df["wheel_omega"].to_numpy(float)
    V = df["carriage_speed"].to_numpy(float)
    T = df[torque_name].to_numpy(float)
    if torque_name == "motor_current":
        T = float(torque_constant) * (T - float(current_offset))
    dp = df["drawbar_pull"].to_numpy(float) if "drawbar_pull" in df else None
    temp = df["motor_temperature"].to_numpy(float) if "motor_temperature" in df else None
    if "run" in df:
        run = np.array([str(x) if x is not None else log.label for x in df["run"]], dtype=object)
    else:
        run = np.full(W.size, log.label, dtype=object)
    r = wheel.radius
    with np.errstate(divide="ignore", invalid="ignore"):
        slip = 1.0 - V / (r * om)
    n_total = int(W.size)
    finite = np.isfinite(W) & np.isfinite(z) & np.isfinite(om) & np.isfinite(V) & np.isfinite(T)
    if dp is not None:
        finite &= np.isfinite(dp)
    reasons: dict[str, np.ndarray] = {
        "not_finite": ~finite,
        "load_not_positive": finite & ~(W > 0),
        "sinkage_out_of_range": finite & ~((z > 0) & (z < r)),
        "torque_not_positive": finite & ~(T > 0),
        "slip_out_of_range": finite & ~((slip >= slip_min) & (slip <= slip_max) & (om > 0)),
    }
    bad = np.zeros(n_total, dtype=bool)
    dropped: dict[str, int] = {}
    for name, m in reasons.items():
        new = m & ~bad   # each sample counted once, under its first failing reason
        dropped[name] = int(np.count_nonzero(new))
        bad |= m
    keep = ~bad
    theta1 = np.arccos(1.0 - z[keep] / r)
    s = TestbedSamples(t=df["t"].to_numpy(float)[keep], W=W[keep], T=T[keep], z=z[keep],
                       omega=om[keep], V=V[keep], slip=slip[keep], theta1=theta1,
                       dp=None if dp is None else dp[keep], run=run[keep], wheel=wheel,
                       label=log.label, torque_source=torque_name, n_total=n_total,
                       n_kept=int(np.count_nonzero(keep)), dropped=dropped,
                       temperature=None if temp is None else temp[keep])
    if s.n < min_samples:
        raise NotEnoughDataError(f"{log.label}: {s.n} valid testbed samples of {n_total} "
                                 f"(need {min_samples}); dropped: {counts_text(dropped)}")
    return s


def concat_samples(parts: Sequence[TestbedSamples]) -> TestbedSamples:
    """Samples of several logs as one set (same wheel required)."""
    if not parts:
        raise NotEnoughDataError("no testbed samples")
    if len(parts) == 1:
        return parts[0]
    w0 = parts[0].wheel
    for p in parts[1:]:
        if not (np.isclose(p.wheel.radius, w0.radius) and np.isclose(p.wheel.width, w0.width)):
            raise UsageError(f"logs use different wheels (r={w0.radius:g} m, b={w0.width:g} m vs "
                              f"r={p.wheel.radius:g} m, b={p.wheel.width:g} m); fit them separately")
    # Run labels restart in every log (run01, ...): qualify them so runs stay distinct groups.
    labels = [p.label for p in parts]
    qualify = len(set(labels)) == len(labels)
    runs = [np.array([f"{p.label}:{r}" if qualify else f"{k}:{r}" for r in p.run], dtype=object)
            for k, p in enumerate(parts)]
    has_dp = all(p.dp is not None for p in parts)
    has_temp = all(p.temperature is not None for p in parts)
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    dropped: dict[str, int] = {}
    for p in parts:
        for k, v in p.dropped.items():
            dropped[k] = dropped.get(k, 0) + v
    return TestbedSamples(t=cat("t"), W=cat("W"), T=cat("T"), z=cat("z"), omega=cat("omega"),
                          V=cat("V"), slip=cat("slip"), theta1=cat("theta1"),
                          dp=cat("dp") if has_dp else None, run=np.concatenate(runs), wheel=w0,
                          label=", ".join(p.label for p in parts),
                          torque_source=parts[0].torque_source,
                          n_total=sum(p.n_total for p in parts), n_kept=sum(p.n_kept for p in parts),
                          dropped=dropped, temperature=cat("temperature") if has_temp else None)


# The names start with "test": keep pytest from collecting them when a test module imports them.
testbed_samples.__test__ = False  # type: ignore[attr-defined]
