"""Why is a planted viscous term (10 % of the motor current) recovered so rarely by `diagnose
--model mcr`? Its identifiable part, against the noise, on the INDEPENDENT skid-steer simulator
(tests/diagnose/independent_mcr.py), and the manoeuvre design that identifies it.

Per replicate (the simulator's family; viscous planted at the size that changes the RMS current
by 10 %):
- g = the planted change in the diagnosed samples (the same case and seed simulated with and
  without the effect: same stamps, same noise), in the engine's noise units;
- the non-absorbable part: g minus its least-squares projection on the base model's Jacobian
  columns (i_max, k, i0) at the null fit, the part no re-fit of the curve can take up. Any
  reparameterisation of the viscous term (relative to a reference rate, orthogonalised against
  the Jacobian) leaves span[J, g] and so this part unchanged: only the design can grow it;
- the score test's noncentrality lambda = |g_perp|^2 and lambda_eff = lambda (1 - rho)/(1 + rho)
  (rho: lag-1 autocorrelation of the null residual), theoretical power of a 1-df chi^2 test at
  0.05 / 3 (Holm's first step over the three MCR candidates);
- what the diagnosis did: the viscous candidate's adjusted p, held-out gain, folds, delta BIC
  and the gate that rejected it.
``--amplitude-kw X`` sets the manoeuvre's rate amplitude to X K_w (the design question: how far
beyond the knee must the rates go); without it the family's own amplitude (0.6-1.4 rad/s).
One JSON line per replicate appended to OUT (resumes), a summary at the end.

Run: nice -n 10 python benchmarks/diagnose_power_mcr.py OUT.jsonl [--cases 40] [--seed 300]
     [--amplitude-kw 3]
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
EFFECT_SIZE = 0.10
N_CANDIDATES = 3


def power_chi2_1(lam: float, alpha: float) -> float:
    from scipy.stats import chi2, ncx2
    return float(ncx2.sf(chi2.ppf(1.0 - alpha, 1), 1, max(lam, 1e-12)))


def one(case, seed: int) -> dict:
    from terrainctl.diagnose import diagnose
    from terrainctl.diagnose.adapters import McrAdapter
    from terrainctl.diagnose.engine import output_weights
    from terrainctl.diagnose.model import Composite
    from terrainctl.diagnose.stats import lag1_autocorr
    from tests.diagnose.independent_mcr import simulate_case

    null_logs, _ = simulate_case(case, seed=seed)
    eff_logs, truth = simulate_case(case, seed=seed, effect="viscous", effect_size=EFFECT_SIZE)
    ad = McrAdapter()
    ds, ds_eff = ad.dataset(null_logs), ad.dataset(eff_logs)
    if ds.n != ds_eff.n or not np.array_equal(ds.frame["t"], ds_eff.frame["t"]):
        raise RuntimeError("the effect changed the sample rows")
    bound = ad.bound(ds)
    weights, first = output_weights(bound, ds)
    wgt = weights["current"]
    g = (ds_eff.y("current") - ds.y("current")) * wgt
    J = first.jac
    coef, *_ = np.linalg.lstsq(J, g, rcond=None)
    g_perp = g - J @ coef
    r = ds.y("current") * wgt - Composite(bound, []).stacked(first.x, ds.frame, weights)
    rho = float(np.clip(lag1_autocorr(r, ds.run_codes), 0.0, 0.98))
    lam = float(g_perp @ g_perp)
    lam_eff = lam * (1.0 - rho) / (1.0 + rho)
    res = diagnose(eff_logs, "mcr", max_steps=1)
    cand = next(c for c in res.candidates if c.name == "viscous")
    w = ds.frame["omega"].to_numpy(float)
    return {"k_w": case.k_w, "amplitude": case.amplitude, "w95_over_kw": float(np.percentile(w, 95) / case.k_w),
            "manoeuvre": case.manoeuvre, "rho_sim": case.rho, "n": ds.n, "b": truth["value"],
            "absorbed": 1.0 - lam / max(float(g @ g), 1e-300), "g_norm2": float(g @ g), "lambda": lam,
            "rho_resid": rho, "lambda_eff": lam_eff, "power": power_chi2_1(lam_eff, 0.05 / N_CANDIDATES),
            "verdict": res.verdict, "effect": res.effect, "p_adj": cand.p_adj,
            "gain": cand.heldout_gain, "dbic": cand.delta_bic,
            "folds": f"{cand.folds_improved_active}/{cand.folds_active}", "reason": cand.reason}


def summary(rows: list[dict]) -> str:
    from terrainctl.diagnose.selftest import wilson
    out = []
    edges = [0.0, 1.5, 2.5, 4.0, np.inf]
    for lo, hi in itertools.pairwise(edges):
        sel = [r for r in rows if lo <= r["w95_over_kw"] < hi]
        if not sel:
            continue
        k = sum(r["verdict"] == "missing-effect" and r["effect"] == "viscous" for r in sel)
        a, b = wilson(k, len(sel))
        ab = np.array([r["absorbed"] for r in sel])
        pw = np.array([r["power"] for r in sel])
        lam = np.array([r["lambda_eff"] for r in sel])
        out.append(f"w95/K_w {lo:.1f}-{hi:.1f}: {len(sel):3d} cases, non-absorbable share |g_perp|^2/|g|^2 median {np.median(1 - ab):.1e} "
                   f"(IQR {np.percentile(1 - ab, 25):.1e}-{np.percentile(1 - ab, 75):.1e}), lambda_eff median "
                   f"{np.median(lam):.1f}, score-test power mean {pw.mean():.2f}; named viscous {k}/{len(sel)} "
                   f"= {100 * k / len(sel):.0f} % [95 % {100 * a:.0f}, {100 * b:.0f}]")
    reasons: dict[str, int] = {}
    for r in rows:
        if not (r["verdict"] == "missing-effect" and r["effect"] == "viscous"):
            first = str(r["reason"]).split(";")[0]
            key = next((g for g in ("score test", "held-out gain", "folds", "delta BIC") if g in first),
                       first or r["verdict"])
            reasons[key] = reasons.get(key, 0) + 1
    out.append("not named viscous, first gate: "
               + (", ".join(f"{k} {v}" for k, v in sorted(reasons.items())) or "none"))
    return "\n".join(out)


def main() -> None:
    from tests.diagnose.independent_mcr import draw_case
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--seed", type=int, default=300)
    ap.add_argument("--amplitude-kw", type=float, default=None)
    ap.add_argument("--summary", action="store_true")
    a = ap.parse_args()
    rows = [json.loads(x) for x in a.out.read_text().splitlines() if x] if a.out.exists() else []
    if not a.summary:
        done = {r["replicate"] for r in rows}
        with a.out.open("a") as fh:
            for k in range(a.cases):
                rng = np.random.default_rng([a.seed, k])
                case, s = draw_case(rng), int(rng.integers(2**31))
                if k in done:
                    continue
                if a.amplitude_kw is not None:
                    case = replace(case, amplitude=a.amplitude_kw * case.k_w)
                row = {"replicate": k, "amplitude_kw": a.amplitude_kw, **one(case, s)}
                rows.append(row)
                fh.write(json.dumps(row) + "\n")
                fh.flush()
                print(f"{k:3d} w95/K_w {row['w95_over_kw']:4.2f} kept {1 - row['absorbed']:.1e} "
                      f"lambda_eff {row['lambda_eff']:7.1f} power {row['power']:.2f} | {row['verdict']} "
                      f"{row['effect']} p_adj {row['p_adj']:.2g} gain {100 * row['gain']:.1f} % "
                      f"folds {row['folds']} dBIC {row['dbic']:.1f} | {row['reason']}", flush=True)
    print(summary(rows))


if __name__ == "__main__":
    main()
