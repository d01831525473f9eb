"""False-alarm and recovery rates of `diagnose --model drawbar` on the independent
triangular-stress wheel (tests/diagnose/independent_drawbar.py), drawn from its family.

Replicate k draws one case (benchmarks/diagnose_rates_models.py's drawing, same seeds) and
diagnoses its null; every ``--effects-every``-th replicate is also diagnosed once per planted
effect (10 % of the DP the form with theory's constants does not predict). A null costs a fifth
of a replicate with all effects, so a run cut short still has both kinds of figure.

One JSON line per diagnosis, a replicate written whole and flushed; an interrupted run resumes.
Each line records every candidate's gate figures (raw score-test p, held-out gain, folds, delta
BIC, whether the other gates pass), so ``--alpha`` re-scores the verdicts at another score-test
level without re-running (Holm over the same candidates; the black box is not re-run, so a null
whose only passing candidate fails the new level counts as no-missing-effect).
Run: nice -n 10 python benchmarks/diagnose_rates_drawbar.py OUT.jsonl --replicates 200
Summary: python benchmarks/diagnose_rates_models.py --summary OUT.jsonl
Declared: nice -n 10 python benchmarks/diagnose_rates_drawbar.py OUT.jsonl --declared-noise
Re-scored: python benchmarks/diagnose_rates_drawbar.py OUT.jsonl --summary --alpha 0.01
  (also --fold-share 0.6; --no-band: the verdicts without the noise-ratio band, same file)
Absorbed: python benchmarks/diagnose_rates_drawbar.py OUT.jsonl --absorbed 12
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from diagnose_rates_models import _cases, summary

from terrainctl.diagnose.gates import Gates


def absorbed(n_cases: int, seed: int) -> str:
    """How much of each planted effect the calibrated form can see: least-squares K1..K3 on
    the noise-free channels with and without the effect; the growth of the form's misfit in %
    of the RMS DP (the effect is planted at 10 % of the DP the theory form (1, 1, 0) leaves)."""
    import numpy as np

    import tests.diagnose.independent_drawbar as idb

    def misfit(case, ch):
        th1 = np.arccos(1 - ch["sinkage"] / case.radius)
        X = np.column_stack([ch["wheel_torque"] / case.radius, -ch["normal_load"] * th1 / 2,
                             ch["normal_load"]])
        k, *_ = np.linalg.lstsq(X, ch["drawbar_pull"], rcond=None)
        return float(np.sqrt(np.mean((ch["drawbar_pull"] - X @ k) ** 2)))

    grow: dict[str, list[float]] = {e: [] for e in idb.EFFECTS}
    for k in range(n_cases):
        rng = np.random.default_rng([seed, k])
        case, s = idb.draw_case(rng), int(rng.integers(2**31))
        prog = idb.programme(case, s)
        null = idb._channels(case, prog, None, 0.0)
        rms, base = float(np.sqrt(np.mean(null["drawbar_pull"] ** 2))), misfit(case, null)
        for e in idb.EFFECTS:
            ch = idb._channels(case, prog, e, idb.effect_value(case, prog, e, 0.10))
            grow[e].append(100 * (misfit(case, ch) - base) / rms)
    return "\n".join(f"{e:<19} calibrated form's misfit grows by {np.median(v):.2f} % of RMS DP "
                     f"(median of {n_cases}; {min(v):.2f} to {max(v):.2f})" for e, v in grow.items())


def candidate_rows(res) -> list[dict]:
    """The first screening step's candidates: the figures each gate used."""
    if not res.steps:
        return []
    keep = ("name", "p_raw", "heldout_gain", "folds_improved_active", "folds_active",
            "delta_bic", "passes_gates", "reason", "test", "folds_computed")
    return [{**{k: c.to_dict()[k] for k in keep}, "nuisance": c.nuisance} for c in res.steps[0]]


def rescore(rows: list[dict], alpha: float | None = None, fold_share: float | None = None,
            robust: bool = True) -> list[dict]:
    """Verdicts at score-test level ``alpha`` and fold share ``fold_share`` (None: the drawbar
    model's own, ``DrawbarAdapter.gates``), from the recorded figures: Holm over the recorded
    raw p of the testable candidates; a candidate passes when every gate passes on its figures
    and, with ``robust``, on its figures at each end of the noise-ratio band (``nuisance``,
    recorded for the candidates that passed or failed only the fold vote; ``robust=False``
    gives the verdicts without the band). A recorded unexplained-structure verdict stands (the
    black box is not re-run); a candidate the term proposal dropped stays dropped."""
    from terrainctl.diagnose.adapters import DrawbarAdapter
    from terrainctl.diagnose.stats import holm
    over = {k: v for k, v in (("alpha", alpha), ("fold_share", fold_share)) if v is not None}
    gates = replace(DrawbarAdapter.gates, **over)
    out = []
    for r in rows:
        if "candidates" not in r:
            raise SystemExit(f"replicate {r['replicate']}: no candidate figures recorded")
        cs = [c for c in r["candidates"] if c["test"] != "not-testable"]
        padj = holm([c["p_raw"] for c in cs])
        ok = [c for c, p in zip(cs, padj) if _gates(c, p, gates)
              and (not robust or all(_gates(v, v["p_adj"], gates) for v in c.get("nuisance", [])))
              and not c["reason"].startswith("accepted, then dropped")]
        if r["verdict"] == "unexplained-structure":
            out.append(r)
            continue
        best = max(ok, key=lambda c: c["heldout_gain"]) if ok else None
        out.append({**r, "verdict": "missing-effect" if best else "no-missing-effect",
                    "named": best["name"] if best else None})
    return out


def _gates(c: dict, p_adj: float, gates: Gates) -> bool:
    """engine.screen's gates on one row of recorded figures."""
    g, fa, fi = c["heldout_gain"], c["folds_active"], c["folds_improved_active"]
    if not c.get("folds_computed", math.isfinite(g)) or not math.isfinite(g):
        return False
    return not gates.failures(p_adj, g, fa, fi, c["delta_bic"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--replicates", type=int, default=200)
    ap.add_argument("--effects-every", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--declared-noise", action="store_true",
                    help="the logs declare the cases' nominal noise sds (sensors.noise_sd)")
    ap.add_argument("--bias-band", type=float, default=None,
                    help="drawbar_eiv.RATIO_BIAS_BAND for this run (a measurement of the band's width)")
    ap.add_argument("--absorbed", type=int, metavar="N",
                    help="only print how much of each planted effect K1..K3 absorb, N cases")
    ap.add_argument("--summary", action="store_true", help="only summarise OUT.jsonl")
    ap.add_argument("--alpha", type=float, default=None,
                    help="re-score the recorded candidates at this score-test level")
    ap.add_argument("--fold-share", type=float, default=None,
                    help="re-score the recorded candidates at this fold share")
    ap.add_argument("--no-band", action="store_true",
                    help="re-score without the noise-ratio band (the verdicts before it)")
    a = ap.parse_args()
    if a.absorbed:
        print(absorbed(a.absorbed, a.seed))
        return
    if a.summary:
        rows = [json.loads(x) for x in a.out.read_text().splitlines() if x]
        again = a.alpha is not None or a.fold_share is not None or a.no_band
        print(summary(rescore(rows, a.alpha, a.fold_share, not a.no_band) if again else rows))
        return
    if a.bias_band is not None:
        from terrainctl.diagnose import drawbar_eiv
        drawbar_eiv.RATIO_BIAS_BAND = a.bias_band
    run(a.out, "drawbar", a.replicates, a.seed, a.effects_every, a.declared_noise)
    print(summary([json.loads(x) for x in a.out.read_text().splitlines() if x]))


def run(out: Path, model: str, replicates: int, seed: int, effects_every: int = 1,
        declared_noise: bool = False) -> None:
    """Append replicates 0..replicates-1 of ``model`` (mcr, drawbar) to ``out``, skipping
    those already there; a replicate is written whole and flushed. ``declared_noise``
    (drawbar): each log declares its case's nominal noise sds in its metadata."""
    import numpy as np

    from terrainctl.diagnose import diagnose
    from tests.diagnose.independent_drawbar import declare_noise, draw_case
    done = set()
    if out.exists():
        done = {r["replicate"] for r in map(json.loads, out.read_text().splitlines()) if r}
    with out.open("a") as fh:
        for k in range(replicates):
            if k in done:
                continue
            rows = []
            for eff, logs, info in _cases(model, k, seed):
                if eff is not None and k % effects_every:
                    break      # the generator simulates lazily: no effect is simulated
                if declared_noise:    # the replicate's case, drawn as _cases draws it
                    case = draw_case(np.random.default_rng([seed, k]))
                    logs = [declare_noise(log, case) for log in logs]
                t0 = time.process_time()
                res = diagnose(logs, model, max_steps=1)
                rows.append({"model": model, "replicate": k, "seed": seed, "effect": eff,
                             "verdict": res.verdict, "named": res.effect,
                             "seconds": time.process_time() - t0,
                             "baseline": res.baseline["params"],
                             "candidates": candidate_rows(res), **info})
            fh.write("".join(json.dumps(r) + "\n" for r in rows))
            fh.flush()

if __name__ == "__main__":
    main()
