"""`train` (a terrain classifier from labelled logs, optionally tuned and cross-validated) and
`identify-vehicle` (the TIC vehicle model from straight drives)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..errors import UsageError
from .base import Result
from .classify import check_smooth, label_source


@dataclass(frozen=True)
class TrainCommandOptions:
    """The command's options, as given (classify.pipeline.TrainOptions is what training takes)."""

    logs: tuple[Path, ...]
    method: str
    output: Path
    label_from: str = "terrain"
    cv: bool = False
    tune: bool = False
    segment: float = 1.0                 # s
    channels: str = "accel_z"            # comma-separated
    stats_channels: str = ""
    band: str = "1,50"                   # LO,HI Hz
    spacing: float = 1.0                 # Hz
    frequency: str = "time"
    motion_features: bool = False
    p: int | None = None
    threshold: float = 1.0
    svm_c: float = 10.0
    logistic_c: float = 0.1
    sigma: float | None = None
    segment_m: float = 1.0               # m
    vehicle_model: str | None = None
    mcr_classifier: str = "logistic"
    window: float = 10.0                 # s
    smooth: float | str | None = None    # or "run"
    speed_correction: bool = False
    class_weight: str = "none"
    profile: str | None = None
    strict: bool = False


@dataclass
class TrainResult(Result):
    """``messages`` are the text-mode lines (the JSON has the same facts); ``evaluations``:
    (leave-one-run-out, leave-speed-out, leave-one-run-out on moving runs) with --cv."""

    evaluations: Any = None


def _floats(text: str, n: int, name: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.replace(":", ",").split(","))
    except ValueError:
        raise UsageError(f"{name} expects {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise UsageError(f"{name} expects {n} comma-separated numbers, got {text!r}")
    return vals


def _names(text: str) -> tuple[str, ...]:
    return tuple(c.strip() for c in text.split(",") if c.strip())


def train_options(opts: TrainCommandOptions) -> Any:
    """The pipeline's TrainOptions; refuses unknown methods and values out of range."""
    from ..classify.pipeline import METHODS, TrainOptions
    method = opts.method.strip().lower()
    if method not in METHODS:
        raise UsageError(f"--method must be one of {', '.join(METHODS)}")
    if opts.mcr_classifier not in ("logistic", "rules"):
        raise UsageError("--mcr-classifier must be logistic or rules")
    smooth = check_smooth(opts.smooth)
    if opts.class_weight not in ("none", "balanced"):
        raise UsageError(f"--class-weight must be none or balanced, got {opts.class_weight!r}")
    if opts.speed_correction and method not in ("svm", "ensemble"):
        raise UsageError("--speed-correction is an svm and ensemble option")
    if opts.frequency not in ("time", "spatial"):
        raise UsageError(f"--frequency must be time or spatial, got {opts.frequency!r}")
    return TrainOptions(method=method, label_from=label_source(opts.label_from),
                        segment_s=opts.segment, channels=_names(opts.channels),
                        stats_channels=_names(opts.stats_channels),
                        band_hz=_floats(opts.band, 2, "--band"), spacing_hz=opts.spacing,
                        p=opts.p, threshold=opts.threshold, tune=opts.tune, svm_c=opts.svm_c, logistic_c=opts.logistic_c,
                        sigma=opts.sigma, vehicle_model=opts.vehicle_model,
                        segment_m=opts.segment_m, mcr_window_s=opts.window,
                        mcr_classifier=opts.mcr_classifier, smooth=smooth,
                        frequency=opts.frequency, motion_features=opts.motion_features,
                        speed_correction=opts.speed_correction,
                        class_weight=None if opts.class_weight == "none" else opts.class_weight)


def run_train(opts: TrainCommandOptions) -> TrainResult:
    from ..classify.modelfile import save_model_doc
    from ..classify.pipeline import train
    from ..classify.tuning import tuning_cache
    from ..io import load_runs
    topts = train_options(opts)
    method = topts.method
    runs = load_runs(list(opts.logs), opts.profile)
    # With --tune --cv the features of every candidate are extracted once, for the search and
    # for the nested evaluation.
    cache = tuning_cache(runs, topts) if opts.tune else None
    model, feats, extra = train(runs, topts, cache=cache)
    save_model_doc(opts.output, model.to_doc())
    out = {"method": method, "model": str(opts.output), "labels": model.labels,
           "n_runs": len(feats), "n_segments": model.provenance["n_segments"],
           "tunables": model.tunables, "train_seconds": model.provenance.get("train_seconds")}
    out.update(extra)
    evs = None
    if opts.cv:
        from ..classify.crossval import cross_validate
        from ..classify.methods import method as method_of
        if opts.tune:  # nested: every held-out run is scored by a model tuned without it
            res = cross_validate(feats, topts, cache)
        else:
            res = cross_validate(feats, replace(topts, tune=False, **method_of(method).options_from(
                model.features, model.tunables)))
        evs = res.pop("_evaluations")
        out.update(res)
    lines = [f"skipped {s['run']}: {s['reason']}" for s in extra.get("skipped", [])]
    lines.append(f"wrote {opts.output}: {method}, {len(model.labels)} terrains ({', '.join(model.labels)}), "
                 f"{out['n_segments']} segments from {len(feats)} runs")
    if opts.tune:
        lines.append("--tune chose: " + _choice_text(extra["search"]["best"])
                     + f" ({extra['search']['n_candidates']} candidates; {extra['search']['objective']})")
    return TrainResult(doc=out, messages=lines, evaluations=evs)


def _choice_text(best: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in best.items()
                     if k not in ("accuracy", "balanced_accuracy", "unknown_rate", "min_confidence"))


@dataclass(frozen=True)
class IdentifyVehicleOptions:
    logs: tuple[Path, ...]
    output: Path
    mass: float                          # kg
    track: float                         # m
    wheelbase: float                     # m
    name: str = "identified"
    profile: str | None = None


def run_identify_vehicle(opts: IdentifyVehicleOptions) -> Result:
    import json

    from ..io import load_runs
    from ..io.atomic import write_text_atomic
    from ..vibration.sysid import identify_vehicle
    for opt, val in (("--mass", opts.mass), ("--track", opts.track), ("--wheelbase", opts.wheelbase)):
        if not val > 0:
            raise UsageError(f"{opt} must be positive")
    model, report = identify_vehicle(load_runs(list(opts.logs), opts.profile), opts.mass,
                                     opts.track, opts.wheelbase, opts.name)
    write_text_atomic(opts.output, json.dumps(model.to_dict(), indent=1, allow_nan=False) + "\n")
    v, r = report["vertical"], report["roll"]
    line = (f"wrote {opts.output}: vertical {v['natural_hz']:.2f} Hz (damping {v['damping_ratio']:.2f}), roll "
            f"{r['natural_hz']:.2f} Hz (damping {r['damping_ratio']:.2f}) from {v['n_runs']} straight drives; "
            f"log10 PSD residual {v['rms_log10_residual']:.2f} / {r['rms_log10_residual']:.2f}")
    return Result(doc={"output": str(opts.output), "model": model.to_dict(), **report},
                  messages=[line])
