"""`terrainctl train` and `terrainctl classify`: terrain classifiers from labelled logs."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..classify.modelfile import load_model_doc, save_model_doc
from ..classify.pipeline import (METHODS, TrainedModel, TrainOptions, leave_one_run_out, nested_leave_one_run_out,
                                  summary, svm_features_by_segment, train)
from ..classify.evaluate import evaluate
from ..errors import UsageError
from ..io import load_runs
from .app import app
from .common import JSON_OPT, PROFILE_OPT, emit_json, handle_errors, info
from .common import STRICT_OPT

LABEL_HELP = "Where labels come from: terrain (the terrain channel), sidecar (the simulator's .truth.json) or dirname (the parent folder, as in BorealTC)."


def _label_source(value: str) -> str:
    v = value.strip().lower()
    if v in ("dirname", "dir", "folder"):
        return "dirname"
    if v not in ("terrain", "sidecar"):
        raise UsageError(f"--label-from must be terrain, sidecar or dirname, got {value!r}")
    return v


def _floats(text: str, n: int, name: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.replace(":", ",").split(","))
    except ValueError:
        raise UsageError(f"{name} expects {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise UsageError(f"{name} expects {n} comma-separated numbers, got {text!r}")
    return vals


def _check_smooth(smooth: Optional[float]) -> None:
    if smooth is not None and not 0.0 < smooth < 1.0:
        raise UsageError("--smooth is the probability of staying on the same terrain, in (0, 1)")


@app.command("train")
@handle_errors
def train_cmd(
    logs: list[Path] = typer.Argument(..., help="Labelled logs (CSV files sharing a run number form one run)."),
    method: str = typer.Option(..., "--method", "-m", help="vibration | tic | mcr | svm"),
    output: Path = typer.Option(..., "--output", "-o", help="Model file to write (JSON)."),
    label_from: str = typer.Option("terrain", "--label-from", help=LABEL_HELP),
    cv: bool = typer.Option(False, "--cv", help="Also run leave-one-run-out evaluation."),
    tune: bool = typer.Option(False, "--tune", help="vibration: choose band, spacing, p and threshold; svm: segment length, C and smoothing; by leave-one-run-out search on the training runs."),
    segment: float = typer.Option(1.0, "--segment", help="vibration/svm: segment duration, s."),
    channels: str = typer.Option("accel_z", "--channels", help="vibration/svm: comma-separated channels whose log-PSDs are stacked."),
    stats_channels: str = typer.Option("", "--stats-channels", help="vibration/svm: comma-separated channels added as per-segment mean and std (e.g. motor_current_l,motor_current_r)."),
    band: str = typer.Option("1,50", "--band", help="vibration/svm: frequency band LO,HI in Hz."),
    spacing: float = typer.Option(1.0, "--spacing", help="vibration/svm: feature bin spacing, Hz."),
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
    _check_smooth(smooth)
    if tune and method not in ("vibration", "svm"):
        raise UsageError("--tune searches the vibration method's band, spacing, p and threshold or the svm's "
                         "segment, C and smoothing; tic picks its kernel width itself, mcr has no search")
    opts = TrainOptions(method=method, label_from=_label_source(label_from), segment_s=segment,
                        channels=tuple(c.strip() for c in channels.split(",") if c.strip()),
                        stats_channels=tuple(c.strip() for c in stats_channels.split(",") if c.strip()),
                        band_hz=_floats(band, 2, "--band"), spacing_hz=spacing, p=p, threshold=threshold,
                        tune=tune, svm_c=svm_c, sigma=sigma, vehicle_model=vehicle_model,
                        segment_m=segment_m, mcr_window_s=window, mcr_classifier=mcr_classifier, smooth=smooth)
    runs = load_runs(logs, profile)
    nested = cv and tune and method == "svm"
    by_segment = svm_features_by_segment(runs, opts) if nested else None
    model, feats, extra = train(runs, opts, svm_by_segment=by_segment)
    save_model_doc(output, model.to_doc())
    out = {"method": method, "model": str(output), "labels": model.labels,
           "n_runs": len(feats), "n_segments": model.provenance["n_segments"],
           "tunables": model.tunables, "train_seconds": model.provenance.get("train_seconds")}
    out.update(extra)
    if nested:
        # Nested: every held-out run is scored by a model tuned without it, so the figure is honest.
        ev, choices = nested_leave_one_run_out(by_segment, opts)
        out.update(ev.to_dict())
        out["evaluation"] = "nested leave-one-run-out"
        out["fold_choices"] = choices
    elif cv:
        from dataclasses import replace
        tuned = replace(opts, tune=False, **_tuned_fields(model))
        ev, _, _ = leave_one_run_out(feats, tuned)
        out.update(ev.to_dict())
        out["evaluation"] = "leave-one-run-out"
    if json_out:
        emit_json(out)
        return
    info(f"wrote {output}: {method}, {len(model.labels)} terrains ({', '.join(model.labels)}), "
         f"{out['n_segments']} segments from {len(feats)} runs")
    if cv:
        typer.echo(ev.table())
        typer.echo(f"accuracy {ev.accuracy:.3f}  balanced {ev.balanced_accuracy:.3f}  run-balanced "
                   f"{ev.run_balanced_accuracy:.3f}  unknown {ev.unknown_rate:.3f}  ({out['evaluation']})")


def _tuned_fields(model: TrainedModel) -> dict:
    t = model.tunables
    if model.method == "vibration":
        return {"band_hz": tuple(t["band_hz"]), "spacing_hz": t["spacing_hz"], "p": t["p"], "threshold": t["threshold"]}
    if model.method == "svm":
        return {"svm_c": t["C"], "smooth": t["smooth"], "segment_s": float(model.features["segment_s"])}
    return {}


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
    model = TrainedModel.from_doc(load_model_doc(model_path))
    _check_smooth(smooth)
    if smooth is not None:
        model.tunables["smooth"] = smooth
    src = _label_source(label_from) if label_from else None
    segments: list[dict] = []
    for run in load_runs(logs, profile):
        segments += model.classify(run, src).segments()
    out: dict = {"model": str(model_path), "method": model.method, "segments": segments,
                 "summary": summary([s["label"] for s in segments])}
    if src:
        scored = [s for s in segments if s["truth"] is not None]
        ev = evaluate([s["truth"] for s in scored], [s["label"] for s in scored],
                      sorted(set(model.labels) | {s["truth"] for s in scored}), runs=[s["run"] for s in scored])
        out["evaluation"] = ev.to_dict()
    if json_out:
        emit_json(out)
        return
    typer.echo(f"run\t{'start (s)':>9}\t{'end (s)':>9}\tside\tlabel")
    for s in segments:
        typer.echo(f"{s['run']}\t{s['start_s']:9.2f}\t{s['end_s']:9.2f}\t{s['side']}\t{s['label']}")
    typer.echo("summary: " + ", ".join(f"{k} {v:.1%}" for k, v in out["summary"].items()))
    if src:
        typer.echo(ev.table())
        typer.echo(f"accuracy {ev.accuracy:.3f}  unknown {ev.unknown_rate:.3f}")
