"""`classify`: label each segment of each log with a terrain, with a trained model file."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import NotEnoughDataError, UsageError
from .base import Result


def label_source(value: str) -> str:
    """--label-from's value: terrain, sidecar or dirname (also spelt dir or folder)."""
    v = value.strip().lower()
    if v in ("dirname", "dir", "folder"):
        return "dirname"
    if v not in ("terrain", "sidecar"):
        raise UsageError(f"--label-from must be terrain, sidecar or dirname, got {value!r}")
    return v


def check_smooth(smooth: float | str | None) -> float | str | None:
    """--smooth's value: None, a probability of staying in (0, 1), or "run" (one terrain per run)."""
    from ..classify.smoothing import parse_smooth
    try:
        return parse_smooth(smooth)
    except (TypeError, ValueError):
        raise UsageError('--smooth is the probability of staying on the same terrain, in (0, 1), '
                         'or "run" (each run holds one terrain)') from None


@dataclass(frozen=True)
class ClassifyOptions:
    logs: tuple[Path, ...]
    model_path: Path                    # the model file from `train` (--classifier)
    label_from: str | None = None       # also score against these labels
    smooth: float | str | None = None   # overrides the model's temporal smoothing ("run": one terrain per run)
    profile: str | None = None
    strict: bool = False


@dataclass
class ClassifyResult(Result):
    """``evaluation``: the classify.evaluate result when labels were given (its table and
    rates are printed as text); ``skipped``: runs the method could not use, with the reason."""

    evaluation: Any = None
    skipped: list[dict[str, str]] | None = None


def run_classify(opts: ClassifyOptions) -> ClassifyResult:
    from ..classify.evaluate import evaluate_segments
    from ..classify.modelfile import load_model_doc
    from ..classify.pipeline import SKIPPABLE, TrainedModel, skip_reason, summary
    from ..io import load_runs
    model = TrainedModel.from_doc(load_model_doc(opts.model_path))
    smooth_opt = check_smooth(opts.smooth)
    if smooth_opt is not None:
        model.tunables["smooth"] = smooth_opt
    src = label_source(opts.label_from) if opts.label_from else None
    segments: list[dict] = []
    skipped: list[dict] = []
    for run in load_runs(list(opts.logs), opts.profile):
        try:
            segments += model.classify(run, src).segments()
        except SKIPPABLE as exc:  # a run this method cannot use is reported, the others classified
            skipped.append({"run": run.label, "reason": skip_reason(run, exc)})
    if not segments:
        raise NotEnoughDataError("no run could be classified" + (f" ({skipped[0]['run']}: {skipped[0]['reason']})"
                                                                 if skipped else ""))
    out: dict = {"model": str(opts.model_path), "method": model.method, "segments": segments,
                 "summary": summary([s["label"] for s in segments])}
    if skipped:
        out["skipped"] = skipped
    ev = None
    if src:
        ev = evaluate_segments(segments, model.labels)
        out["evaluation"] = ev.to_dict()
    return ClassifyResult(doc=out, evaluation=ev, skipped=skipped)
