"""`terrainctl train` and `terrainctl classify`: terrain classifiers from labelled logs."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import typer

from ..classify.modelfile import save_model_doc
from ..classify.pipeline import METHODS, TrainOptions, train
from ..classify.tuning import tuning_cache
from ..commands.classify import check_smooth, label_source
from ..errors import UsageError
from ..io import load_runs
from .app import app
from .common import JSON_OPT, PROFILE_OPT, emit_json, handle_errors, info
from .common import STRICT_OPT

LABEL_HELP = "Where labels come from: terrain (the terrain channel), sidecar (the simulator's .truth.json) or dirname (the parent folder, as in BorealTC)."


def _floats(text: str, n: int, name: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.replace(":", ",").split(","))
    except ValueError:
        raise UsageError(f"{name} expects {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise UsageError(f"{name} expects {n} comma-separated numbers, got {text!r}")
    return vals


@app.command("train")
@handle_errors
def train_cmd(
    logs: list[Path] = typer.Argument(..., help="Labelled logs (CSV files sharing a run number form one run)."),
    method: str = typer.Option(..., "--method", "-m", help="vibration | tic | mcr | svm"),
    output: Path = typer.Option(..., "--output", "-o", help="Model file to write (JSON)."),
    label_from: str = typer.Option("terrain", "--label-from", help=LABEL_HELP),
    cv: bool = typer.Option(False, "--cv", help="Also evaluate: leave-one-run-out and leave-speed-out, per class, with the spread over runs (nested with --tune)."),
    tune: bool = typer.Option(False, "--tune", help="Choose the tunables by leave-one-run-out search on the training runs (vibration: band, spacing, p, threshold; svm: segment, C, smoothing; tic: travel per segment, smoothing; mcr: smoothing)."),
    segment: float = typer.Option(1.0, "--segment", help="vibration/svm: segment duration, s."),
    channels: str = typer.Option("accel_z", "--channels", help="vibration/svm: comma-separated channels whose log-PSDs are stacked."),
    stats_channels: str = typer.Option("", "--stats-channels", help="vibration/svm: comma-separated channels added as per-segment mean and std (e.g. motor_current_l,motor_current_r)."),
    band: str = typer.Option("1,50", "--band", help="vibration/svm: frequency band LO,HI in Hz."),
    spacing: float = typer.Option(1.0, "--spacing", help="vibration/svm: feature bin spacing, Hz."),
    frequency: str = typer.Option("time", "--frequency", help="vibration/svm: time (log-PSD in Hz) or spatial (cycles/m, mapped with the wheels' track speed)."),
    motion_features: bool = typer.Option(False, "--motion-features", help="vibration/svm: add forward, turn and track speed (from wheel_speed_l/r) as features."),
    p: Optional[int] = typer.Option(None, "--p", help="vibration: principal components (default: 90 % of variance, at most 15)."),
    threshold: float = typer.Option(1.0, "--threshold", help="vibration: Mahalanobis-distance difference below which a pair says unknown."),
    svm_c: float = typer.Option(10.0, "--svm-c", help="svm: regularisation C."),
    sigma: Optional[float] = typer.Option(None, "--sigma", help="tic: PNN kernel width (default: leave-one-out choice)."),
    segment_m: float = typer.Option(1.0, "--segment-m", help="tic: travel per segment, m."),
    vehicle_model: Optional[str] = typer.Option(None, "--vehicle-model", help="tic: pioneer3at (default), pioneer3at-4k or a JSON file of G1..G3 coefficients."),
    mcr_classifier: str = typer.Option("logistic", "--mcr-classifier", help="mcr: logistic (scikit-learn) | rules (the paper's logic)."),
    window: float = typer.Option(10.0, "--window", help="mcr: feature window, s."),
    smooth: Optional[float] = typer.Option(None, "--smooth", help="Temporal smoothing: probability of staying on a terrain between segments (off by default)."),
    profile: Optional[str] = PROFILE_OPT,
    strict: bool = STRICT_OPT,
    json_out: bool = JSON_OPT,
) -> None:
    """Train a terrain classifier. Written as a versioned, checksummed JSON model file."""
    method = method.strip().lower()
    if method not in METHODS:
        raise UsageError(f"--method must be one of {', '.join(METHODS)}")
    if mcr_classifier not in ("logistic", "rules"):
        raise UsageError("--mcr-classifier must be logistic or rules")
    check_smooth(smooth)
    if frequency not in ("time", "spatial"):
        raise UsageError(f"--frequency must be time or spatial, got {frequency!r}")
    opts = TrainOptions(method=method, label_from=label_source(label_from), segment_s=segment,
                        channels=tuple(c.strip() for c in channels.split(",") if c.strip()),
                        stats_channels=tuple(c.strip() for c in stats_channels.split(",") if c.strip()),
                        band_hz=_floats(band, 2, "--band"), spacing_hz=spacing, p=p, threshold=threshold,
                        tune=tune, svm_c=svm_c, sigma=sigma, vehicle_model=vehicle_model,
                        segment_m=segment_m, mcr_window_s=window, mcr_classifier=mcr_classifier, smooth=smooth,
                        frequency=frequency, motion_features=motion_features)
    runs = load_runs(logs, profile)
    # With --tune --cv the features of every candidate are extracted once, for the search and
    # for the nested evaluation.
    cache = tuning_cache(runs, opts) if tune else None
    model, feats, extra = train(runs, opts, cache=cache)
    save_model_doc(output, model.to_doc())
    out = {"method": method, "model": str(output), "labels": model.labels,
           "n_runs": len(feats), "n_segments": model.provenance["n_segments"],
           "tunables": model.tunables, "train_seconds": model.provenance.get("train_seconds")}
    out.update(extra)
    evs = None
    if cv:
        from dataclasses import replace

        from ..classify.crossval import cross_validate
        from ..classify.methods import method as method_of
        if tune:  # nested: every held-out run is scored by a model tuned without it
            res = cross_validate(feats, opts, cache)
        else:
            res = cross_validate(feats, replace(opts, tune=False, **method_of(method).options_from(
                model.features, model.tunables)))
        evs = res.pop("_evaluations")
        out.update(res)
    if json_out:
        emit_json(out)
        return
    for s in extra.get("skipped", []):
        info(f"skipped {s['run']}: {s['reason']}")
    info(f"wrote {output}: {method}, {len(model.labels)} terrains ({', '.join(model.labels)}), "
         f"{out['n_segments']} segments from {len(feats)} runs")
    if tune:
        info("--tune chose: " + _choice_text(extra["search"]["best"])
             + f" ({extra['search']['n_candidates']} candidates; {extra['search']['objective']})")
    if evs is not None:
        _print_cv(out, *evs)


def _choice_text(best: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in best.items()
                     if k not in ("accuracy", "balanced_accuracy", "unknown_rate", "min_confidence"))


def _print_cv(out: dict, loro, lso, loro_moving) -> None:
    typer.echo(loro.table())
    typer.echo(f"accuracy {loro.accuracy:.3f}  balanced {loro.balanced_accuracy:.3f}  run-balanced "
               f"{loro.run_balanced_accuracy:.3f}  unknown {loro.unknown_rate:.3f}  ({out['evaluation']})")
    typer.echo("recall " + "  ".join(f"{k} {v['recall']:.3f}" for k, v in loro.per_class.items()
                                     if v["recall"] is not None))
    sp = out["run_spread"]
    typer.echo(f"per-run accuracy over {sp['n_runs']} held-out runs: mean {sp['mean']:.3f}, sd {sp['std']:.3f}, "
               f"min {sp['min']:.3f}, lower quartile {sp['q25']:.3f}; worst "
               + ", ".join(f"{w['run']} {w['accuracy']:.2f}" for w in sp["worst"]))
    if lso is not None:
        lsd = out["leave_speed_out"]
        folds = "; ".join(f"{f['held_out']} runs ({f['speeds_m_s'][0]:g}-{f['speeds_m_s'][1]:g} m/s) "
                          f"{f['accuracy']:.3f}" for f in lsd["folds"])
        typer.echo(f"leave-speed-out: accuracy {lso.accuracy:.3f}  balanced {lso.balanced_accuracy:.3f}  "
                   f"on {len(set(lsd['spread']['per_run']))} moving runs ({folds}); leave-one-run-out on the "
                   f"same segments {loro_moving.accuracy:.3f}")
        if lsd["not_scorable"]:
            typer.echo("  not scorable (terrain never driven at the other speeds): "
                       + ", ".join(f"{k} {v}" for k, v in lsd["not_scorable"].items())
                       + f" segments; with them counted wrong {lsd['accuracy_all']:.3f}")
        typer.echo("leave-speed-out recall " + "  ".join(f"{k} {v['recall']:.3f}" for k, v in lso.per_class.items()
                                                         if v["recall"] is not None))
    typer.echo(out["expected_on_new_runs"])


@app.command("classify")
@handle_errors
def classify_cmd(
    logs: list[Path] = typer.Argument(..., help="Logs to classify."),
    model_path: Path = typer.Option(..., "--classifier", help="Model file written by `terrainctl train` (was --model)."),
    label_from: Optional[str] = typer.Option(None, "--label-from", help="If given, also score against these labels. " + LABEL_HELP),
    smooth: Optional[float] = typer.Option(None, "--smooth", help="Override the model's temporal smoothing (probability of staying on a terrain)."),
    profile: Optional[str] = PROFILE_OPT,
    strict: bool = STRICT_OPT,
    json_out: bool = JSON_OPT,
) -> None:
    """Label each segment of each log with a terrain. Per side for TIC, with scores, "unknown" and a summary."""
    from ..commands.classify import run_classify
    res = run_classify(classify_options(locals()))
    if json_out:
        emit_json(res)
        return
    out, ev = res.doc, res.evaluation
    for s in res.skipped:
        info(f"skipped {s['run']}: {s['reason']}")
    typer.echo(f"run\t{'start (s)':>9}\t{'end (s)':>9}\tside\tlabel")
    for s in out["segments"]:
        typer.echo(f"{s['run']}\t{s['start_s']:9.2f}\t{s['end_s']:9.2f}\t{s['side']}\t{s['label']}")
    typer.echo("summary: " + ", ".join(f"{k} {v:.1%}" for k, v in out["summary"].items()))
    if ev is not None:
        typer.echo(ev.table())
        typer.echo(f"accuracy {ev.accuracy:.3f}  balanced {ev.balanced_accuracy:.3f}  unknown {ev.unknown_rate:.3f}")
        typer.echo("recall " + "  ".join(f"{k} {v['recall']:.3f}" for k, v in ev.per_class.items()
                                         if v["recall"] is not None))


def classify_options(params: dict[str, Any]) -> Any:
    """ClassifyOptions from the parsed parameters (by name: the command's, or batch's parse)."""
    from ..commands.classify import ClassifyOptions
    return ClassifyOptions(logs=tuple(params["logs"]), model_path=params["model_path"],
                           label_from=params.get("label_from"), smooth=params.get("smooth"),
                           profile=params.get("profile"), strict=bool(params.get("strict")))


@app.command("identify-vehicle")
@handle_errors
def identify_vehicle_cmd(
    logs: list[Path] = typer.Argument(..., help="Logs of the robot driving straight (accel_z, gyro_x, wheel_speed_l/r)."),
    output: Path = typer.Option(..., "--output", "-o", help="Vehicle-model file to write (JSON), for train --method tic --vehicle-model."),
    mass: float = typer.Option(..., "--mass", help="Robot mass, kg (sets k and c; the fitted shapes do not depend on it)."),
    track: float = typer.Option(..., "--track", help="Distance between the left and right wheels, m."),
    wheelbase: float = typer.Option(..., "--wheelbase", help="Distance between the front and rear axles, m."),
    name: str = typer.Option("identified", "--name", help="Name stored in the model."),
    profile: Optional[str] = PROFILE_OPT,
    json_out: bool = JSON_OPT,
) -> None:
    """Identify the TIC vehicle model from straight drives. Fits the vertical and roll transfer
    functions (G1, G3) from accel_z, gyro_x and the wheel speeds."""
    import json

    from ..io.atomic import write_text_atomic
    from ..vibration.sysid import identify_vehicle
    for opt, val in (("--mass", mass), ("--track", track), ("--wheelbase", wheelbase)):
        if not val > 0:
            raise UsageError(f"{opt} must be positive")
    model, report = identify_vehicle(load_runs(logs, profile), mass, track, wheelbase, name)
    write_text_atomic(output, json.dumps(model.to_dict(), indent=1, allow_nan=False) + "\n")
    if json_out:
        emit_json({"output": str(output), "model": model.to_dict(), **report})
        return
    v, r = report["vertical"], report["roll"]
    info(f"wrote {output}: vertical {v['natural_hz']:.2f} Hz (damping {v['damping_ratio']:.2f}), roll "
         f"{r['natural_hz']:.2f} Hz (damping {r['damping_ratio']:.2f}) from {v['n_runs']} straight drives; "
         f"log10 PSD residual {v['rms_log10_residual']:.2f} / {r['rms_log10_residual']:.2f}")
