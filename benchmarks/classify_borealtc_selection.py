"""BorealTC (../shared/data): how the ensemble's inner search should choose the segment length
(issue 14b). For every pair of runs {a, b} and each segment length (2, 3, 5 s) one model is
trained without both; its unsmoothed held-out probabilities serve as the inner fold b of outer
run a and the inner fold a of outer run b, so every selection criterion is scored on the same
fits, offline: the nested leave-one-run-out figure each criterion gives, and the nested
leave-speed-out (each speed half's search on the other half and the runs turning in place).

Criteria: acc (accuracy after smoothing, the third pass), ll (class-balanced log-probability of
the true terrain after smoothing), brier, bacc_raw / ll_raw (segment length by the unsmoothed
balanced accuracy / log-probability, then P by accuracy), 1se (tuning.one_se_choice, shipped)
and combine (no choice: the product of the three lengths' whole-run probabilities).

Run: /work/venv/bin/python benchmarks/classify_borealtc_selection.py [DATA_DIR]   (~5 min CPU)
"""

from __future__ import annotations

import itertools
import os
import sys
import time
import warnings
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

from terrainctl.classify.crossval import run_spread, speed_groups
from terrainctl.classify.evaluate import evaluate
from terrainctl.classify.pipeline import TrainOptions, collect_features, fit_model
from terrainctl.classify.smoothing import smooth, whole_run_probabilities
from terrainctl.classify.tuning import LOG_FLOOR, one_se_choice
from terrainctl.io import load_runs

IMU6 = ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")
OPTS = TrainOptions(method="ensemble", channels=IMU6, spacing_hz=2.0, label_from="dirname",
                    class_weight="balanced", speed_correction=True, logistic_c=0.1)
SEGS = (2.0, 3.0, 5.0)
SMOOTHS = (None, 0.8, 0.9, 0.95, 0.98, "run")
CRITERIA = ("acc", "ll", "brier", "bacc_raw", "ll_raw", "1se", "combine")


def held(model, f):
    """(truth, classes, unsmoothed probabilities) of run f, segments in time order."""
    o = np.argsort(f.start_s, kind="stable")
    return [f.y[i] for i in o], model.labels, model.estimator.probabilities(f.X[o])


def fits(by_seg, jobs):
    """{(seg, job key, run): held} for jobs (key, training runs, held-out runs)."""
    out = {}
    for seg, feats in by_seg.items():
        for key, train_runs, held_runs in jobs(feats):
            m = fit_model([f for f in feats if f.run in train_runs], replace(OPTS, segment_s=seg))
            out.update({(seg, key, f.run): held(m, f) for f in feats if f.run in held_runs})
    return out


def scores(items):
    y, hit, lp, br, runs = [], [], [], [], []
    for run, truth, classes, Q in items:
        for k, t in enumerate(truth):
            if t is None:
                continue
            j = classes.index(t) if t in classes else None
            onehot = np.eye(len(classes))[j] if j is not None else np.zeros(len(classes))
            y.append(t)
            hit.append(classes[int(np.argmax(Q[k]))] == t)
            lp.append(np.log(max(Q[k][j] if j is not None else 0.0, LOG_FLOOR)))
            br.append(float(((Q[k] - onehot) ** 2).sum()) + (j is None))
            runs.append(run)
    y, hit, lp, br = map(np.asarray, (y, hit, lp, br))
    bal = lambda v: float(np.mean([v[y == c].mean() for c in dict.fromkeys(y.tolist())]))
    return {"acc": float(hit.mean()), "bacc": bal(hit), "ll": bal(lp), "brier": -bal(br),
            "scored": (list(y), runs, list(lp))}


def post(h, p):
    return h[2] if p is None else smooth(h[2], p)


def candidates(d, key_of, inner):
    out = []
    for s in SEGS:
        hs = [(i, d[(s, key_of(i), i)]) for i in inner if (s, key_of(i), i) in d]
        for p in SMOOTHS:
            out.append((s, p, scores([(i, h[0], h[1], post(h, p)) for i, h in hs])))
    return out


def choose(cands, crit):
    if crit in ("acc", "ll", "brier"):
        best = None
        for c in cands:
            if best is None or c[2][crit] > best[2][crit] + 1e-12:
                best = c
        return best[0], best[1]
    if crit in ("bacc_raw", "ll_raw"):
        raw = [c for c in cands if c[1] is None]
        seg = max(raw, key=lambda c: (c[2][crit[:-4]], -c[0]))[0]
        return choose([c for c in cands if c[0] == seg], "acc")
    chosen, _ = one_se_choice([(s, (s, p), None, sc["scored"]) for s, p, sc in cands])
    return chosen[1]


def outer(d, key, runs, crit, choice):
    """Items of the held-out runs (all segment lengths present) under ``choice`` (seg, P)."""
    items = []
    for r in runs:
        if crit == "combine":
            if any((s, key, r) not in d for s in SEGS):
                continue
            logp = sum(np.log(whole_run_probabilities(d[(s, key, r)][2])[0]) for s in SEGS)
            q = np.exp(logp - logp.max())
            truth, classes, _ = d[(2.0, key, r)]
            items.append((r, truth, classes, np.repeat((q / q.sum())[None], len(truth), axis=0)))
        elif (choice[0], key, r) in d:
            h = d[(choice[0], key, r)]
            items.append((r, h[0], h[1], post(h, choice[1])))
    return items


def line(items, label):
    y, pr, r = [], [], []
    for run, truth, classes, Q in items:
        for k, t in enumerate(truth):
            if t is not None:
                y.append(t)
                pr.append(classes[int(np.argmax(Q[k]))])
                r.append(run)
    ev, sp = evaluate(y, pr, sorted(set(y)), runs=r), run_spread(y, pr, r)
    rec = " / ".join(f"{v['recall']:.0%}" for v in ev.per_class.values())
    print(f"{label}: {ev.n} segments, accuracy {ev.accuracy:.1%}, balanced {ev.balanced_accuracy:.1%}, recall {rec}; "
          f"per run {sp['mean']:.2f} ± {sp['std']:.2f}, worst {[(w['run'], round(w['accuracy'], 2)) for w in sp['worst']]}",
          flush=True)


def main() -> None:
    warnings.simplefilter("ignore")
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else \
        Path(os.environ.get("TERRAINCTL_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "data/borealtc"
    logs = load_runs(sorted(p for p in root.glob("*/*.csv") if p.parent.name != "MIXED"))
    c0 = time.process_time()
    by_seg = {s: collect_features(logs, replace(OPTS, segment_s=s))[0] for s in SEGS}
    names = [f.run for f in by_seg[2.0]]
    pair = lambda o, i: tuple(sorted((o, i), key=names.index))
    d = fits(by_seg, lambda feats: [((a,), set(names) - {a}, {a}) for a in names]
             + [((a, b), set(names) - {a, b}, {a, b}) for a, b in itertools.combinations(names, 2)])
    groups = speed_groups(by_seg[2.0])  # the halves of the 2-s features, for every length
    halves = {h: [n for n in names if n not in groups[h]] for h in ("slower", "faster")}
    dl = fits(by_seg, lambda feats: [((h, "outer"), set(tr), set(groups[h])) for h, tr in halves.items()]
              + [((h, i), set(tr) - {i}, {i}) for h, tr in halves.items() for i in tr])
    print(f"fits: {time.process_time() - c0:.0f} s CPU", flush=True)
    for crit in CRITERIA:
        items, chosen = [], {}
        for o in names:
            ch = ("all", "run") if crit == "combine" else \
                choose(candidates(d, lambda i, o=o: pair(o, i), [i for i in names if i != o]), crit)
            chosen[o] = ch
            items += outer(d, (o,), [o], crit, ch)
        line(items, f"nested LORO, {crit}")
        print(f"  choices {Counter(chosen.values()).most_common()}; FLOORING/00 {chosen.get('FLOORING/00')}")
        lso, keep, desc = [], set(), []
        for h, tr in halves.items():
            ch = ("all", "run") if crit == "combine" else choose(candidates(dl, lambda i, h=h: (h, i), tr), crit)
            desc.append(f"{h} held out: {ch}")
            for r, truth, classes, Q in outer(dl, (h, "outer"), groups[h], crit, ch):
                truth = [t if t in classes else None for t in truth]  # a terrain the fold never trained
                lso.append((r, truth, classes, Q))
                keep |= {(r, t) for t in truth if t is not None}
        line(lso, f"  nested LSO ({'; '.join(desc)})")
        line([(r, [t if (r, t) in keep else None for t in truth], c, Q) for r, truth, c, Q in items],
             "  nested LORO on the same segments")


if __name__ == "__main__":
    main()
