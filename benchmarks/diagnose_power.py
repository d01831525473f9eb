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

``--designs``: which testbed campaigns make bulldozing, rate-shear and grouser identifiable
(no diagnosis, the independent simulator alone: its own finite-difference Jacobian of z, T
and DP in noise units over the seven base parameters, the effect planted at 10 % of DP,
the non-absorbable share and lambda_eff = |g_perp|^2 (1 - rho)/(1 + rho) with the
simulator's own AR(1) rho), for each design of independent_wheel.DESIGNS and for a
campaign with a second wheel (4 loads on each), with all three outputs and with DP alone.
One JSON line per (case, design, effect) to --out.
Run: nice -n 10 python benchmarks/diagnose_power.py --designs [--cases 12] [--out FILE]
     [--only issue,speeds,two-wheels] [--first K: start at case K]

``--nuisance``: can the grouser be told from an error in the measured slip? On the ``speeds``
campaign, the planted grouser's non-absorbable share and lambda_eff when the base (c, phi, k,
n, K, c1, c2) is joined by a slip nuisance: ``s`` a slip scale (1 - i -> (1 - i) s, the
grouser's kinematic part exactly), ``rc`` a regression-calibration shrink of each run's slip
towards its mean with the speed sensors' error share (1 - i)^2 / V^2. And the footprint of one
draw of the simulator's own speed-sensor noise (data at the true slip, model at the slip from
the noisy V and w): its score along the grouser's non-absorbable column (t_null, in sd units
with the AR(1) factor) and the height it alone would fit (h_null).
Run: nice -n 10 python benchmarks/diagnose_power.py --nuisance [--cases 10] [--out FILE]
"""

from __future__ import annotations

import math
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


BASE = ("c", "phi", "k", "n", "K", "c1", "c2")
HARD = ("bulldozing", "rate-shear", "grouser")


def _campaign(case, design: str, seed: int):
    """[(case, runs)] of a campaign: one wheel, or two (``two-wheels``: the drawn wheel and the
    one of most different radius, four loads each, loads scaled to the same entry angle)."""
    from dataclasses import replace

    from tests.diagnose.independent_wheel import WHEELS, _runs, forces, with_design
    rng = np.random.default_rng(seed)
    if design != "two-wheels":
        c = with_design(case, design)
        return [(c, _runs(c, rng, int(DURATION_S * 10), 10.0, 0.05, DURATION_S))]
    r2, b2 = max(WHEELS, key=lambda w: abs(w[0] - case.radius))
    probe = (np.array([0.35]), np.array([0.3]))
    other = replace(case, radius=r2, width=b2)
    ratio = float(forces(other, *probe)[0][0] / forces(case, *probe)[0][0])
    parts = [replace(case, loads=case.loads[0::2]), replace(other, loads=tuple(w * ratio for w in case.loads[1::2]))]
    return [(c, _runs(c, rng, int(DURATION_S * 10), 10.0, 0.05, DURATION_S)) for c in parts]


def _stacked(parts, theta: dict, effect: str, size: float) -> dict[str, np.ndarray]:
    """The campaign's outputs z, T, DP in noise units (true sensor sd), soil overridden by theta."""
    from dataclasses import replace

    from tests.diagnose.independent_wheel import NOISE_SD, _outputs
    chan = {"z": "sinkage", "T": "wheel_torque", "DP": "drawbar_pull"}
    rows: dict[str, list[np.ndarray]] = {o: [] for o in chan}
    for case, runs in parts:
        c = replace(case, **theta)
        fresh = [{k: v for k, v in r.items() if k != "contact"} for r in runs]
        y = _outputs(c, fresh, effect, size)
        for o in chan:
            rows[o].append(y[o] / (NOISE_SD[chan[o]] * case.noise))
    return {o: np.concatenate(v) for o, v in rows.items()}


OUTPUT_SETS = (("z", "T", "DP"), ("DP",))


def design_power(case, design: str, seed: int, effects=HARD) -> list[dict]:
    """Non-absorbable share and ideal score-test power of each effect on one campaign."""
    from tests.diagnose.independent_wheel import _outputs, _size_effect
    parts = _campaign(case, design, seed)
    theta0 = {"c": case.c, "phi": case.phi, "k": case.k, "n": case.n, "K": case.K,
              "c1": case.c1, "c2": case.c2}
    steps = {"c": 0.01 * case.c, "phi": 0.005, "k": 0.01 * case.k, "n": 0.005, "K": 0.01 * case.K,
             "c1": 0.005, "c2": 0.005}
    y0 = _stacked(parts, theta0, "bulldozing", 0.0)
    cols = []
    for name in BASE:
        hi = _stacked(parts, {**theta0, name: theta0[name] + steps[name]}, "bulldozing", 0.0)
        cols.append({o: (hi[o] - y0[o]) / steps[name] for o in y0})
    rows = []
    for eff in effects:
        sizes = []
        for case_w, runs in parts:
            plain = _outputs(case_w, [{k: v for k, v in r.items() if k != "contact"} for r in runs], eff, 0.0)
            sizes.append(_size_effect(case_w, runs, eff, 0.10, plain))
        size = float(np.mean(sizes))
        y1 = _stacked(parts, theta0, eff, size)
        for outs in OUTPUT_SETS:
            g = np.concatenate([y1[o] - y0[o] for o in outs])
            J = np.column_stack([np.concatenate([c[o] for o in outs]) for c in cols])
            Jn = J / np.linalg.norm(J, axis=0)
            coef, *_ = np.linalg.lstsq(Jn, g, rcond=None)
            g_perp = g - Jn @ coef
            lam = float(g_perp @ g_perp) * (1.0 - case.rho) / (1.0 + case.rho)
            rows.append({"design": design, "effect": eff, "outputs": "+".join(outs), "size": size,
                         "absorbed": 1.0 - float(g_perp @ g_perp) / max(float(g @ g), 1e-300),
                         "lambda_eff": lam, "power": power_chi2_1(lam, 0.05 / 6),
                         "n": case.n, "phi_deg": float(np.degrees(case.phi)), "rho": case.rho})
    return rows


def designs_main(n_cases: int, seed: int, out: Path, designs: tuple[str, ...],
                 arg_first: int = 0) -> None:
    import json

    from tests.diagnose.independent_wheel import draw_case
    rows = []
    with out.open("a") as fh:
        for k in range(arg_first, n_cases):
            rng = np.random.default_rng([seed, k])
            case = draw_case(rng)
            s = int(rng.integers(2**31))
            for design in designs:
                for row in design_power(case, design, s):
                    row["case"] = k
                    rows.append(row)
                    fh.write(json.dumps(row) + "\n")
                    print(f"{k:2d} {design:13s} {row['effect']:11s} {row['outputs']:7s} absorbed "
                          f"{100 * row['absorbed']:5.1f} % lambda_eff {row['lambda_eff']:8.1f} "
                          f"power {row['power']:.2f}", flush=True)
    print(design_summary(rows))


def design_summary(rows: list[dict]) -> str:
    out = []
    keys = sorted({(r["effect"], r["outputs"], r["design"]) for r in rows})
    for eff, outs, design in keys:
        sel = [r for r in rows if (r["effect"], r["outputs"], r["design"]) == (eff, outs, design)]
        ab = np.array([r["absorbed"] for r in sel])
        pw = np.array([r["power"] for r in sel])
        out.append(f"{eff:11s} {outs:7s} {design:13s} {len(sel):3d} cases: median absorbed "
                   f"{100 * np.median(ab):5.1f} %, mean power {pw.mean():.2f}, "
                   f"power >= 0.9 in {int(np.sum(pw >= 0.9))}")
    return "\n".join(out)


def _slip_stacked(parts, theta: dict, slipmap, effect: str = "bulldozing", size: float = 0.0):
    """_stacked with each run's slip replaced by slipmap(slip, run) (the model at another slip)."""
    moved = [(case, [{**r, "slip": slipmap(r["slip"], r)} for r in runs]) for case, runs in parts]
    return _stacked(moved, theta, effect, size)


def _perp(J: np.ndarray, g: np.ndarray) -> np.ndarray:
    Jn = J / np.linalg.norm(J, axis=0)
    coef, *_ = np.linalg.lstsq(Jn, g, rcond=None)
    return g - Jn @ coef


def nuisance_power(case, seed: int) -> dict:
    """The grouser against base, base + slip scale s, base + regression-calibration shrink."""
    from tests.diagnose.independent_wheel import NOISE_SD, _ar1, _outputs, _size_effect
    parts = _campaign(case, "speeds", seed)
    c0, runs = parts[0]
    theta0 = {p: getattr(c0, p) for p in BASE}
    steps = {"c": 0.01 * c0.c, "phi": 0.005, "k": 0.01 * c0.k, "n": 0.005, "K": 0.01 * c0.K,
             "c1": 0.005, "c2": 0.005}
    flat = lambda y: np.concatenate([y[o] for o in ("z", "T", "DP")])
    y0 = flat(_stacked(parts, theta0, "bulldozing", 0.0))
    J = np.column_stack([(flat(_stacked(parts, {**theta0, p: theta0[p] + steps[p]}, "bulldozing", 0.0))
                          - y0) / steps[p] for p in BASE])
    h = 1e-3
    s_col = (flat(_slip_stacked(parts, theta0, lambda i, r: 1.0 - (1.0 - i) * (1.0 + h))) - y0) / h
    # error share of the run's slip variance ~ (1 - i)^2 (sd_V^2 / V^2 + sd_w^2 / w^2), both ~ 1/V^2
    rc_col = (flat(_slip_stacked(parts, theta0, lambda i, r: i - h * 1e-4 * (1.0 - i.mean()) ** 2
                                 / r["V"].mean() ** 2 * (i - i.mean()))) - y0) / h
    plain = _outputs(c0, [{k: v for k, v in r.items() if k != "contact"} for r in runs], "grouser", 0.0)
    size = _size_effect(c0, runs, "grouser", 0.10, plain)
    g = flat(_stacked(parts, theta0, "grouser", size)) - y0
    rng = np.random.default_rng([seed, 7])

    def noisy(i, r):
        V = r["V"] + _ar1(rng, i.size, NOISE_SD["carriage_speed"] * c0.noise, c0.rho)
        w = r["omega"] + _ar1(rng, i.size, NOISE_SD["wheel_omega"] * c0.noise, c0.rho)
        return 1.0 - V / (c0.radius * w)

    foot = y0 - flat(_slip_stacked(parts, theta0, noisy))
    fac = (1.0 - c0.rho) / (1.0 + c0.rho)
    row = {"rho": c0.rho, "noise": c0.noise, "height_mm": 1e3 * size}
    for name, JJ in (("base", J), ("base+s", np.column_stack([J, s_col])),
                     ("base+rc", np.column_stack([J, rc_col]))):
        gp, fp = _perp(JJ, g), _perp(JJ, foot)
        lam = float(gp @ gp) * fac
        row[name] = {"absorbed": 1.0 - float(gp @ gp) / float(g @ g), "lambda_eff": lam,
                     "power": power_chi2_1(lam, 0.05 / 6),
                     "t_null": float(gp @ fp) / math.sqrt(float(gp @ gp)) * math.sqrt(fac),
                     "h_null_mm": 1e3 * size * float(gp @ fp) / float(gp @ gp)}
    return row


def nuisance_main(n_cases: int, seed: int, out: Path) -> None:
    import json

    from tests.diagnose.independent_wheel import draw_case
    with out.open("a") as fh:
        for k in range(n_cases):
            rng = np.random.default_rng([seed, k])
            case = draw_case(rng)
            row = {"case": k, **nuisance_power(case, int(rng.integers(2**31)))}
            fh.write(json.dumps(row) + "\n")
            print(f"{k:2d} rho {row['rho']:.2f} grouser {row['height_mm']:.1f} mm | " + " | ".join(
                f"{m}: absorbed {100 * row[m]['absorbed']:.1f} % lambda_eff {row[m]['lambda_eff']:.1f} "
                f"power {row[m]['power']:.2f} t_null {row[m]['t_null']:+.2f} h_null {row[m]['h_null_mm']:+.2f} mm"
                for m in ("base", "base+s", "base+rc")), flush=True)


def main() -> None:
    from tests.diagnose.independent_wheel import draw_case
    arg = lambda name, d: int(sys.argv[sys.argv.index(name) + 1]) if name in sys.argv else d
    n_cases, seed = arg("--cases", 16), arg("--seed", 100)
    if "--nuisance" in sys.argv:
        out = Path(sys.argv[sys.argv.index("--out") + 1]) if "--out" in sys.argv else Path("power_nuisance.jsonl")
        nuisance_main(arg("--cases", 10), seed, out)
        return
    if "--designs" in sys.argv:
        out = Path(sys.argv[sys.argv.index("--out") + 1]) if "--out" in sys.argv else Path("power_designs.jsonl")
        from tests.diagnose.independent_wheel import DESIGNS
        designs = tuple(sys.argv[sys.argv.index("--only") + 1].split(",")) if "--only" in sys.argv \
            else DESIGNS + ("two-wheels",)
        designs_main(n_cases, seed, out, designs, arg("--first", 0))
        return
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
