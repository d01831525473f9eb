"""Why is planted bulldozing (10 % of DP) recovered so rarely? Its identifiable part, against
the noise, on the INDEPENDENT wheel simulator (tests/diagnose/independent_wheel.py).

Per replicate (issue-11 family, bulldozing planted at the magnitude that changes DP by 10 %):
- g = the planted change in the weighted (noise-unit) stacked outputs, i.e. the bulldozing
  column of the engine at its null times the planted scale;
- the non-absorbable part: g minus its least-squares projection on the base model's Jacobian
  columns (c, phi, k, n, K, c1, c2), the part no re-fit of the base model can take up;
- the score test's noncentrality lambda = |g_perp|^2 (white noise; noise units) and lambda_eff
  = lambda (1 - rho)/(1 + rho) with rho the lag-1 autocorrelation of the base residual (AR(1)
  noise: the information in n correlated samples); theoretical power of a 1-df chi^2 test at
  alpha / 6 (Holm's first step over the six soil candidates);
- what the diagnosis did: the bulldozing candidate's adjusted p, held-out gain, folds, delta BIC
  and the gate(s) that rejected it.
Prints one line per replicate and a summary.
Run: nice -n 10 python benchmarks/diagnose_power.py [--cases 16] [--seed 100]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
DURATION_S = 10.0


def power_chi2_1(lam: float, alpha: float) -> float:
    from scipy.stats import chi2, ncx2
    crit = chi2.ppf(1.0 - alpha, 1)
    return float(ncx2.sf(crit, 1, max(lam, 1e-12)))


def one(case, seed: int) -> dict:
    from terrainctl.diagnose import diagnose
    from terrainctl.diagnose.adapters import SoilAdapter
    from terrainctl.diagnose.effects import builtin_registry
    from terrainctl.diagnose.engine import output_weights
    from terrainctl.diagnose.model import Composite, jacobian_fd
    from terrainctl.diagnose.stats import lag1_autocorr
    from tests.diagnose.independent_wheel import simulate_case

    log, truth = simulate_case(case, seed=seed, effect_size=0.10, effect="bulldozing",
                               duration=DURATION_S)
    null, _ = simulate_case(case, seed=seed, effect_size=0.0, duration=DURATION_S)
    ad = SoilAdapter()
    ds = ad.dataset([null])
    bound = ad.bound(ds)
    weights, first = output_weights(bound, ds)
    eff = builtin_registry().get("soil", "bulldozing")
    comp = Composite(bound, [eff])
    x_null = np.concatenate([first.x, comp.x0[comp.n_base:]])
    G = jacobian_fd(comp, x_null, ds, np.arange(ds.n), weights, [comp.n_base])[:, 0]
    g = G * truth["magnitude"]
    J = first.jac
    coef, *_ = np.linalg.lstsq(J, g, rcond=None)
    g_perp = g - J @ coef
    r = (np.concatenate([ds.y(o) * weights[o] for o in ds.outputs])
         - Composite(bound, []).stacked(first.x, ds.frame, weights))
    runs = np.tile(ds.run_codes, len(ds.outputs)) + np.repeat(np.arange(len(ds.outputs)), ds.n) * 1000
    rho = float(np.clip(lag1_autocorr(r, runs), 0.0, 0.98))
    lam = float(g_perp @ g_perp)
    lam_eff = lam * (1.0 - rho) / (1.0 + rho)
    res = diagnose([log], "soil", max_steps=1)
    cand = next(c for c in res.candidates if c.name == "bulldozing")
    return {"n": case.n, "phi_deg": float(np.degrees(case.phi)), "c_kpa": case.c / 1e3,
            "noise": case.noise, "rho_sim": case.rho, "absorbed": 1.0 - lam / max(float(g @ g), 1e-300),
            "g_norm2": float(g @ g), "lambda": lam, "rho_resid": rho, "lambda_eff": lam_eff,
            "power": power_chi2_1(lam_eff, 0.05 / 6), "verdict": res.verdict, "effect": res.effect,
            "p_adj": cand.p_adj, "gain": cand.heldout_gain, "dbic": cand.delta_bic,
            "folds": f"{cand.folds_improved_active}/{cand.folds_active}", "reason": cand.reason}


def main() -> None:
    from tests.diagnose.independent_wheel import draw_case
    arg = lambda name, d: int(sys.argv[sys.argv.index(name) + 1]) if name in sys.argv else d  # noqa: E731
    n_cases, seed = arg("--cases", 16), arg("--seed", 100)
    rows = []
    for k in range(n_cases):
        rng = np.random.default_rng([seed, k])
        case = draw_case(rng)
        row = one(case, int(rng.integers(2**31)))
        rows.append(row)
        print(f"{k:2d} n {row['n']:.2f} phi {row['phi_deg']:4.1f} c {row['c_kpa']:5.2f} kPa  "
              f"absorbed {100 * row['absorbed']:5.1f} %  lambda {row['lambda']:8.1f} rho {row['rho_resid']:.2f} "
              f"lambda_eff {row['lambda_eff']:7.1f} power {row['power']:.2f} | {row['verdict']} "
              f"{row['effect']} p_adj {row['p_adj']:.2g} gain {100 * row['gain']:.1f} % "
              f"folds {row['folds']} dBIC {row['dbic']:.1f} | {row['reason']}", flush=True)
    pw = np.array([r["power"] for r in rows])
    ab = np.array([r["absorbed"] for r in rows])
    got = sum(r["verdict"] == "missing-effect" and r["effect"] == "bulldozing" for r in rows)
    print(f"{len(rows)} replicates: median absorbed share {100 * np.median(ab):.1f} % "
          f"(IQR {100 * np.percentile(ab, 25):.1f}-{100 * np.percentile(ab, 75):.1f}), mean "
          f"theoretical score-test power {pw.mean():.2f}, named bulldozing {got}/{len(rows)}")


if __name__ == "__main__":
    main()
