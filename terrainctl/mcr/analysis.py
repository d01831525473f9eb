"""The MCR analysis of one or more logs: segments -> samples -> fits, noise, slip, groups."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np
import pandas as pd

from ..errors import NotEnoughDataError
from ..log import Log
from .fit import CubicFit, ExponentialFit, fit_mcr_cubic, fit_mcr_exponential
from .models import mcr_cubic
from .samples import McrData, mcr_data
from .slip import SlipPoint, slip_at_peaks, slip_summary


@dataclass(frozen=True)
class CurveFits:
    exponential: ExponentialFit | None
    cubic: CubicFit | None
    noise_std: float
    n: int
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"exponential": self.exponential.to_dict() if self.exponential else None,
                "cubic": self.cubic.to_dict() if self.cubic else None,
                "noise_std": self.noise_std, "n": self.n, "notes": list(self.notes)}


def fit_curves(omega: np.ndarray, current: np.ndarray) -> CurveFits:
    """Exponential and cubic fits plus the Eq 7 noise; a fit that cannot be made is None."""
    notes: list[str] = []
    exp_fit = cub_fit = None
    try:
        exp_fit = fit_mcr_exponential(omega, current)
        if not exp_fit.identifiable:
            notes.append("exponential: the rates do not reach saturation (K at its limit or "
                         "less certain than its size); I_max and K are not identified, use the cubic")
    except NotEnoughDataError as exc:
        notes.append(f"exponential: {exc}")
    try:
        cub_fit = fit_mcr_cubic(omega, current)
    except NotEnoughDataError as exc:
        notes.append(f"cubic: {exc}")
    noise = float("nan")
    if cub_fit is not None:
        w = np.abs(np.asarray(omega, float))
        ok = np.isfinite(w) & np.isfinite(current)
        noise = float(np.std(mcr_cubic(w[ok], cub_fit.coef) - np.asarray(current, float)[ok]))
    return CurveFits(exp_fit, cub_fit, noise, int(np.isfinite(np.asarray(current, float)).sum()),
                     tuple(notes))


def average_sides(samples: pd.DataFrame) -> pd.DataFrame:
    """One row per stamp with the mean current of the logged sides ("average motor current")."""
    if samples.empty or samples["side"].nunique() < 2:
        return samples.reset_index(drop=True)
    by = [g for _, g in samples.groupby("side", sort=True)]
    if all(len(g) == len(by[0]) for g in by) and all(
            np.array_equal(g["t"].to_numpy(), by[0]["t"].to_numpy()) for g in by):
        out = by[0].copy()
        out["current"] = np.mean([g["current"].to_numpy() for g in by], axis=0)
        out["side"] = "mean"
        return out.reset_index(drop=True)
    keys = [c for c in samples.columns if c not in ("current", "side")]
    out = samples.groupby(keys, sort=True, dropna=False)["current"].mean().reset_index()
    out["side"] = "mean"
    return out


@dataclass
class RunAnalysis:
    log: Log
    run: str
    terrain: str
    data: McrData
    slip: list[SlipPoint]

    def to_dict(self) -> dict[str, Any]:
        seg = self.data.segmentation
        return {"run": self.run, "terrain": self.terrain, "kind": seg.kind,
                "segments_found": len(seg.segments), "segments": len(seg.kept(False)),
                "gyro_bias": seg.bias, "gyro_noise": seg.noise, "fallback": self.data.fallback,
                "notes": list(self.data.notes)}


def terrain_of(log: Log) -> str:
    """The terrain channel's most common label, else the run folder (BorealTC), else unknown;
    never the simulator's truth sidecar."""
    if log.has("terrain"):
        vals = [v for v in log.channels["terrain"].v if isinstance(v, str) and v]
        if vals:
            return Counter(vals).most_common(1)[0][0]
    if "/" in log.run:
        return log.run.split("/")[0]
    return "unknown"


def _speed_groups(speeds: np.ndarray) -> np.ndarray:
    """Group centres: sorted speeds split where consecutive values differ by > 15 % (and 2 cm/s)."""
    v = np.sort(speeds[np.isfinite(speeds)])
    if v.size == 0:
        return np.zeros(0)
    cut = np.flatnonzero(np.diff(v) > np.maximum(0.15 * v[1:], 0.02)) + 1
    # rounded to 1 um/s: cumulative-sum means carry 1e-15 noise that reads badly in reports
    return np.array([round(float(np.median(g)), 6) for g in np.split(v, cut)])


@dataclass
class McrResult:
    segments: int
    fits: CurveFits
    fits_left: CurveFits | None
    fits_right: CurveFits | None
    slip: list[SlipPoint]
    slip_features: dict[str, float]
    by_speed: list[dict[str, Any]]
    by_terrain: list[dict[str, Any]]
    runs: list[RunAnalysis]
    side: str
    notes: list[str] = field(default_factory=list)
    samples: pd.DataFrame = field(default_factory=pd.DataFrame, repr=False)  # side-averaged

    @property
    def noise_std(self) -> float:
        return self.fits.noise_std

    def fits_dict(self) -> dict[str, Any]:
        d = {"exponential": self.fits.exponential.to_dict() if self.fits.exponential else None,
             "cubic": self.fits.cubic.to_dict() if self.fits.cubic else None,
             "n": self.fits.n}
        d["left"] = self.fits_left.to_dict() if self.fits_left else None
        d["right"] = self.fits_right.to_dict() if self.fits_right else None
        return d

    def to_dict(self) -> dict[str, Any]:
        return {"model": "mcr", "segments": self.segments, "fits": self.fits_dict(),
                "noise_std": self.noise_std,
                "slip": [{"frequency_hz": p.frequency_hz, "omega_diff": p.omega_diff,
                          "direction": p.direction, "t": p.t, "run": r.run}
                         for r in self.runs for p in r.slip],
                "slip_features": dict(self.slip_features),
                "by_speed": self.by_speed, "by_terrain": self.by_terrain,
                "side": self.side, "runs": [r.to_dict() for r in self.runs],
                "notes": list(self.notes)}

    def segment_table(self) -> pd.DataFrame:
        """Per-segment features (one row per kept segment of every run)."""
        rows = []
        for r in self.runs:
            sm = average_sides(r.data.samples)
            # residuals about the run's own cubic: the pooled one may mix terrains
            try:
                cub = fit_mcr_cubic(sm["omega"].to_numpy(), sm["current"].to_numpy())
            except NotEnoughDataError:
                cub = None
            slip_by_seg = {p.segment: p.omega_diff for p in r.slip}
            groups = dict(tuple(sm.groupby("segment"))) if not sm.empty else {}
            for s in r.data.segmentation.kept(False):
                g = groups.get(s.index)
                n = 0 if g is None else len(g)
                w = g["omega"].to_numpy() if n else np.zeros(0)
                i = g["current"].to_numpy() if n else np.zeros(0)
                resid = float(np.std(mcr_cubic(w, cub.coef) - i)) if (n and cub) else float("nan")
                slope = float(np.polyfit(np.abs(w), i, 1)[0]) if n >= 3 and np.ptp(np.abs(w)) > 0 else float("nan")
                rows.append({"run": r.run, "terrain": r.terrain, "segment": s.index, "kind": s.kind,
                             "start_s": s.start_s, "end_s": s.end_s, "duration_s": s.duration_s,
                             "direction": s.direction, "peak_rate": s.peak_rate,
                             "frequency_hz": s.frequency_hz, "speed": s.speed, "n_samples": n,
                             "mean_current": float(np.mean(i)) if n else float("nan"),
                             "max_current": float(np.max(i)) if n else float("nan"),
                             "current_slope": slope, "residual_std": resid,
                             "omega_diff": slip_by_seg.get(s.index, float("nan"))})
        return pd.DataFrame(rows)

    def log_table(self) -> pd.DataFrame:
        """Per-log feature vectors (one row per run)."""
        from .features import feature_vector_from_run
        return pd.DataFrame([{"run": r.run, "terrain": r.terrain, **feature_vector_from_run(r)}
                             for r in self.runs])


def _group_fit(sm: pd.DataFrame, slip: list[tuple[str, SlipPoint]]) -> dict[str, Any]:
    cf = fit_curves(sm["omega"].to_numpy(), sm["current"].to_numpy())
    segs = sm.loc[sm["segment"] >= 0, ["run", "segment"]].drop_duplicates()
    d = {"segments": int(len(segs)), "fits": cf.to_dict(), "noise_std": cf.noise_std,
         "slip": [{"frequency_hz": p.frequency_hz, "omega_diff": p.omega_diff,
                   "direction": p.direction} for _, p in slip]}
    d["slip_features"] = slip_summary([p for _, p in slip])
    return d


def analyze_mcr(logs: Log | Iterable[Log], side: str = "both", kind: str = "auto",
                include_after_rest: bool = False) -> McrResult:
    """Full MCR analysis pooled over ``logs`` (one curve), with per-run, per-speed-group and
    per-terrain breakdowns. Raises NotEnoughDataError when no log has enough turning."""
    logs = [logs] if isinstance(logs, Log) else list(logs)
    runs: list[RunAnalysis] = []
    notes: list[str] = []
    errors: list[str] = []
    for lg in logs:
        try:
            data = mcr_data(lg, side=side, kind=kind, include_after_rest=include_after_rest)
        except NotEnoughDataError as exc:
            errors.append(str(exc))
            continue
        runs.append(RunAnalysis(lg, lg.label, terrain_of(lg), data,
                                slip_at_peaks(lg, data.segmentation)))
        notes.extend(f"{lg.label}: {n}" for n in data.notes)
    if not runs:
        raise NotEnoughDataError("; ".join(errors) if errors else "no logs given")
    notes.extend(f"skipped: {e}" for e in errors)

    frames = []
    for r in runs:
        sm = average_sides(r.data.samples)
        sm["run"] = r.run
        sm["terrain"] = r.terrain
        frames.append(sm)
    sm = pd.concat(frames, ignore_index=True)
    w, i = sm["omega"].to_numpy(), sm["current"].to_numpy()
    pooled = fit_curves(w, i)
    left = sm["omega"].to_numpy() > 0
    fl = fit_curves(w[left], i[left]) if left.sum() >= 8 else None
    fr = fit_curves(w[~left], i[~left]) if (~left).sum() >= 8 else None
    all_slip = [(r.run, p) for r in runs for p in r.slip]

    # speed groups from the segments' mean speeds (samples in fallback mode: their own speed)
    seg_speed = {(r.run, s.index): s.speed for r in runs for s in r.data.segmentation.segments}
    centres = _speed_groups(np.array(list(seg_speed.values()) + list(sm.loc[sm["segment"] < 0, "speed"])))
    by_speed: list[dict[str, Any]] = []
    if centres.size:
        keys = pd.MultiIndex.from_arrays([sm["run"].to_numpy(), sm["segment"].to_numpy()])
        table = pd.Series(seg_speed, dtype=float)
        table.index = pd.MultiIndex.from_tuples(table.index) if len(table) else table.index
        sp = table.reindex(keys).to_numpy() if len(table) else np.full(len(sm), np.nan)
        fallback_rows = (sm["segment"].to_numpy() < 0) | ~np.isfinite(sp)
        sp = np.where(fallback_rows, sm["speed"].to_numpy(dtype=float), sp)
        gi = np.where(np.isfinite(sp), np.argmin(np.abs(sp[:, None] - centres[None, :]), axis=1), -1)
        slip_speed = np.array([seg_speed.get((ru, p.segment), np.nan) for ru, p in all_slip])
        slip_gi = (np.argmin(np.abs(slip_speed[:, None] - centres[None, :]), axis=1)
                   if slip_speed.size else np.zeros(0, dtype=int))
        for k, c in enumerate(centres):
            sel = gi == k
            if sel.sum() < 8:
                continue
            slip_k = [sp_ for sp_, g_ in zip(all_slip, slip_gi) if g_ == k]
            by_speed.append({"speed": float(c), **_group_fit(sm[sel], slip_k)})
    by_terrain: list[dict[str, Any]] = []
    single = sm["terrain"].nunique() == 1
    for terr, g in sm.groupby("terrain", sort=True):
        if single:  # the pooled fit is the terrain's fit: do not fit it twice
            by_terrain.append({"terrain": str(terr), "runs": sorted(g["run"].unique().tolist()),
                               "segments": int(len(g.loc[g["segment"] >= 0, ["run", "segment"]].drop_duplicates())),
                               "fits": pooled.to_dict(), "noise_std": pooled.noise_std,
                               "slip": [{"frequency_hz": p.frequency_hz, "omega_diff": p.omega_diff,
                                         "direction": p.direction} for _, p in all_slip],
                               "slip_features": slip_summary([p for _, p in all_slip])})
            continue
        slip_t = [(ru, p) for ru, p in all_slip if any(r.run == ru and r.terrain == terr for r in runs)]
        by_terrain.append({"terrain": str(terr), "runs": sorted(g["run"].unique().tolist()),
                           **_group_fit(g, slip_t)})
    n_terrains = sm["terrain"].nunique()
    if n_terrains > 1:
        notes.append(f"the runs span {n_terrains} terrains: the pooled fit mixes them; "
                     "see by_terrain for one curve per terrain")
    notes.extend(f"pooled {n}" for n in pooled.notes)
    n_segments = sum(len(r.data.segmentation.kept(include_after_rest)) for r in runs
                     if not r.data.fallback)
    return McrResult(n_segments, pooled, fl, fr, [p for _, p in all_slip],
                     slip_summary([p for _, p in all_slip]), by_speed, by_terrain, runs, side,
                     notes, sm)
