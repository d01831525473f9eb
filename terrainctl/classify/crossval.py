"""What `train --cv` reports: leave-one-run-out (each run held out in turn) and leave-speed-out
(the moving runs split at their median speed; each half held out in turn, so the model is
scored at speeds it never saw), each with per-class and balanced accuracy and the spread of the
per-run accuracy over the held-out runs, and which of the two to expect on new runs."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..errors import NotEnoughDataError
from .evaluate import Evaluation, evaluate
from .features import SegmentFeatures

MOVING_M_S = 0.05  # a run whose median forward speed is below this turns in place (or stands)


def run_speeds(feats: Sequence[SegmentFeatures]) -> dict[str, float]:
    """Median forward speed of each run's labelled segments (runs without speed left out)."""
    out = {}
    for f in feats:
        if f.speed is not None and f.labelled().any():
            sp = np.asarray(f.speed, dtype=np.float64)[f.labelled()]
            if np.isfinite(sp).any():
                out[f.run] = float(np.nanmedian(sp))
    return out


def speed_groups(feats: Sequence[SegmentFeatures]) -> dict[str, list[str]] | None:
    """{"slower": runs, "faster": runs, "in place": runs}: the moving runs split at the median
    of their speeds (a run at exactly the median goes to the slower half), or None when fewer
    than two distinct speeds are driven."""
    speeds = run_speeds(feats)
    moving = {r: v for r, v in speeds.items() if v >= MOVING_M_S}
    if len({round(v, 2) for v in moving.values()}) < 2:
        return None
    med = float(np.median(list(moving.values())))
    slower = [r for r, v in moving.items() if v <= med]
    faster = [r for r, v in moving.items() if v > med]
    if not faster:  # the median is the top speed: split below it instead
        top = max(moving.values())
        slower = [r for r, v in moving.items() if v < top]
        faster = [r for r, v in moving.items() if v >= top]
    return {"slower": slower, "faster": faster, "in place": [r for r, v in speeds.items() if v < MOVING_M_S]}


def run_spread(actual: Sequence[str], predicted: Sequence[str], runs: Sequence[str]) -> dict[str, Any]:
    """Accuracy of each held-out run: mean, standard deviation, minimum, quartiles and the
    worst runs, so the user sees how much one new run can differ from the average."""
    hit = np.array([a == p for a, p in zip(actual, predicted)], dtype=np.float64)
    r = np.asarray(list(runs), dtype=object)
    per = {str(k): float(hit[r == k].mean()) for k in dict.fromkeys(r.tolist())}
    vals = np.array(list(per.values()))
    worst = sorted(per, key=per.get)[:3]
    return {"n_runs": len(per), "mean": float(vals.mean()), "std": float(vals.std()), "min": float(vals.min()),
            "q25": float(np.percentile(vals, 25)), "median": float(np.median(vals)),
            "worst": [{"run": k, "accuracy": per[k]} for k in worst], "per_run": per}


def leave_speed_out(feats: Sequence[SegmentFeatures], fold) -> dict[str, Any] | None:
    """Train on every run outside one speed half (in-place runs always train), score that half.
    ``fold(held_runs)`` -> (model trained without them, their features) or None; ``feats`` give
    the runs' speeds and labels. A held-out segment whose terrain no training run of the fold
    holds (e.g. a terrain driven at one speed only) cannot be right by construction: it is counted
    apart (``not_scorable``) and left out of the figure, and ``accuracy_all`` includes it.
    Returns None when the runs do not span two speeds."""
    from .pipeline import _score_held
    groups = speed_groups(feats)
    if groups is None:
        return None
    labels = sorted({v for f in feats for v in f.y if v is not None})
    out: tuple[list, list, list] = ([], [], [])
    n_all, hit_all = 0, 0
    not_scorable: dict[str, int] = {}
    folds = []
    speeds = run_speeds(feats)
    for name in ("slower", "faster"):
        try:
            got = fold(set(groups[name]))
        except NotEnoughDataError:
            got = None
        if got is None:
            continue
        model, held = got
        trained = set(model.labels)
        part: tuple[list, list, list] = ([], [], [])
        for h in held:
            _score_held(model, h, part)
        for a, p, r in zip(*part):
            n_all += 1
            hit_all += a == p
            if a in trained:
                out[0].append(a)
                out[1].append(p)
                out[2].append(r)
            else:
                not_scorable[a] = not_scorable.get(a, 0) + 1
        ev = evaluate([a for a in part[0] if a in trained], [p for a, p in zip(part[0], part[1]) if a in trained], labels)
        sp = [speeds[r] for r in groups[name]]
        folds.append({"held_out": name, "runs": len(groups[name]), "speeds_m_s": [round(min(sp), 2), round(max(sp), 2)],
                      "accuracy": ev.accuracy, "balanced_accuracy": ev.balanced_accuracy,
                      "terrains_not_in_training": sorted({a for a in part[0] if a not in trained})})
    if not out[0]:
        return None
    ev = evaluate(out[0], out[1], labels, runs=out[2])
    return {"evaluation": ev, "folds": folds, "scored": list(zip(*out)), "not_scorable": not_scorable,
            "accuracy_all": hit_all / n_all if n_all else float("nan"),
            "spread": run_spread(out[0], out[1], out[2])}


def _plain_fold(feats: Sequence[SegmentFeatures], opts: Any):
    from .pipeline import fit_model

    def fold(held_runs: set[str]):
        rest = [f for f in feats if f.run not in held_runs]
        if len({v for f in rest for v in f.y if v is not None}) < 2:
            return None
        return fit_model(rest, opts), [f for f in feats if f.run in held_runs]
    return fold


def _nested_fold(cache: Any, opts: Any):
    from .pipeline import fit_model
    from .tuning import tune, tuned_features

    def fold(held_runs: set[str]):
        inner = cache
        for r in held_runs:
            inner = inner.without(r)
        tuned, _ = tune(inner, opts)
        held = [f for f in tuned_features(cache, tuned) if f.run in held_runs]
        return fit_model(tuned_features(inner, tuned), tuned), held
    return fold


def cross_validate(feats: Sequence[SegmentFeatures], opts: Any, cache: Any = None) -> dict[str, Any]:
    """Leave-one-run-out and leave-speed-out of ``opts`` on ``feats``; with ``cache`` (a
    TuningCache) both are nested: every fold's tunables are chosen on its training runs only."""
    from .pipeline import _loro_folds, _score_held
    from .tuning import nested_predictions
    labels = sorted({v for f in feats for v in f.y if v is not None})
    out: tuple[list, list, list] = ([], [], [])
    if cache is not None:
        out, _, choices = nested_predictions(cache, opts)
        loro = evaluate(out[0], out[1], labels, runs=out[2])
    else:
        if len(feats) < 2:
            raise NotEnoughDataError("leave-one-run-out needs at least two runs")
        for model, held in _loro_folds(feats, opts):
            _score_held(model, held, out)
        if not out[0]:
            raise NotEnoughDataError("leave-one-run-out found no fold with two terrains to train on")
        loro, choices = evaluate(out[0], out[1], labels, runs=out[2]), None
    lso = leave_speed_out(feats, _nested_fold(cache, opts) if cache is not None else _plain_fold(feats, opts))
    keep = {(r, a) for a, _, r in lso["scored"]} if lso else set()
    loro_moving = same_segments(out[0], out[1], out[2], keep, labels) if lso else None
    res: dict[str, Any] = {"evaluation": "nested leave-one-run-out" if cache is not None else "leave-one-run-out",
                           **loro.to_dict(), "run_spread": run_spread(out[0], out[1], out[2])}
    if choices is not None:
        res["fold_choices"] = choices
    if lso is not None:
        res["leave_speed_out"] = {**lso["evaluation"].to_dict(), "folds": lso["folds"], "spread": lso["spread"],
                                  "not_scorable": lso["not_scorable"], "accuracy_all": lso["accuracy_all"],
                                  "same_runs_leave_one_run_out": loro_moving.to_dict()}
    else:
        res["leave_speed_out"] = None
    res["expected_on_new_runs"] = expectation(loro, lso, loro_moving)
    res["_evaluations"] = (loro, lso["evaluation"] if lso else None, loro_moving)
    return res


def same_segments(actual: Sequence[str], predicted: Sequence[str], runs: Sequence[str], keep: set[tuple[str, str]],
                  labels: Sequence[str]) -> Evaluation:
    """Leave-one-run-out restricted to the (run, terrain) pairs leave-speed-out scored."""
    idx = [i for i, (r, a) in enumerate(zip(runs, actual)) if (r, a) in keep]
    return evaluate([actual[i] for i in idx], [predicted[i] for i in idx], labels, runs=[runs[i] for i in idx])


def expectation(loro: Evaluation, lso: dict[str, Any] | None, loro_moving: Evaluation | None) -> str:
    if lso is None:
        return ("expect about the leave-one-run-out figure on new runs driven like these (no "
                "leave-speed-out score: the runs' speeds are unknown or do not span two); the run spread "
                "shows how far one run can fall below it")
    gap = (loro_moving.accuracy - lso["evaluation"].accuracy) if loro_moving is not None else float("nan")
    return (f"on new runs at the training speeds expect about the leave-one-run-out figure; at speeds "
            f"outside them expect the leave-speed-out figure ({abs(gap) * 100:.1f} points "
            f"{'above' if gap < 0 else 'below'} leave-one-run-out "
            f"on the same segments); when the new runs' speeds are unknown, quote the lower one")
