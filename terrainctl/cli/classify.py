"""`terrainctl train` and `terrainctl classify`: terrain classifiers from labelled logs."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import typer

from .app import app
from .common import JSON_OPT, PROFILE_OPT, emit_json, handle_errors, info
from .common import STRICT_OPT

LABEL_HELP = "Where labels come from: terrain (the terrain channel), sidecar (the simulator's .truth.json) or dirname (the parent folder, as in BorealTC)."


@app.command("train")
@handle_errors
def train_cmd(
    logs: list[Path] = typer.Argument(..., help="Labelled logs (CSV files sharing a run number form one run)."),
    method: str = typer.Option(..., "--method", "-m", help="vibration | tic | mcr | svm | logistic | ensemble"),
    output: Path = typer.Option(..., "--output", "-o", help="Model file to write (JSON)."),
    label_from: str = typer.Option("terrain", "--label-from", help=LABEL_HELP),
    cv: bool = typer.Option(False, "--cv", help="Also evaluate: leave-one-run-out and leave-speed-out, per class, with the spread over runs (nested with --tune)."),
    tune: bool = typer.Option(False, "--tune", help="Choose the tunables by leave-one-run-out search on the training runs (vibration: band, spacing, p, threshold; svm, logistic: segment, C, smoothing; ensemble: segment, smoothing; tic: travel per segment, smoothing; mcr: smoothing)."),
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
    logistic_c: float = typer.Option(0.1, "--logistic-c", help="logistic: inverse L2 regularisation C."),
    sigma: Optional[float] = typer.Option(None, "--sigma", help="tic: PNN kernel width (default: leave-one-out choice)."),
    segment_m: float = typer.Option(1.0, "--segment-m", help="tic: travel per segment, m."),
    vehicle_model: Optional[str] = typer.Option(None, "--vehicle-model", help="tic: pioneer3at (default), pioneer3at-4k or a JSON file of G1..G3 coefficients."),
    mcr_classifier: str = typer.Option("logistic", "--mcr-classifier", help="mcr: logistic (scikit-learn) | rules (the paper's logic)."),
    window: float = typer.Option(10.0, "--window", help="mcr: feature window, s."),
    smooth: Optional[str] = typer.Option(None, "--smooth", help="Temporal smoothing: probability of staying on a terrain between segments, or run (each run holds one terrain); off by default."),
    speed_correction: bool = typer.Option(False, "--speed-correction", help="svm: remove each feature's dependence on log track speed (within-terrain fit on the training runs; needs wheel_speed_l/r)."),
    class_weight: str = typer.Option("none", "--class-weight", help="svm, mcr logistic: none | balanced (weight each terrain by the inverse of its segment count)."),
    profile: Optional[str] = PROFILE_OPT,
    strict: bool = STRICT_OPT,
    json_out: bool = JSON_OPT,
) -> None:
    """Train a terrain classifier. Written as a versioned, checksummed JSON model file."""
    from dataclasses import fields

    from ..commands.train import TrainCommandOptions, run_train
    params = locals()
    res = run_train(TrainCommandOptions(logs=tuple(logs), **{
        f.name: params[f.name] for f in fields(TrainCommandOptions) if f.name != "logs"}))
    if json_out:
        emit_json(res)
        return
    for line in res.messages:
        info(line)
    if res.evaluations is not None:
        _print_cv(res.doc, *res.evaluations)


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
    smooth: Optional[str] = typer.Option(None, "--smooth", help="Override the model's temporal smoothing (probability of staying on a terrain, or run: one terrain per run)."),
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
    from ..commands.train import IdentifyVehicleOptions, run_identify_vehicle
    res = run_identify_vehicle(IdentifyVehicleOptions(
        logs=tuple(logs), output=output, mass=mass, track=track, wheelbase=wheelbase, name=name,
        profile=profile))
    if json_out:
        emit_json(res)
        return
    for line in res.messages:
        info(line)
