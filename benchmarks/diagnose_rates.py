"""False-alarm and recovery rates of `diagnose --model soil` on the INDEPENDENT wheel simulator
(tests/diagnose/independent_wheel.py: its own quadrature and load balance), drawn from the
issue-11 family. Each built-in soil effect is planted, written independently, at the magnitude
that changes DP by 10 % in RMS (slip-sinkage: the logged sinkage; temperature-torque: the
logged torque; neither changes DP). One JSON line per replicate to the output file (append:
run it in chunks with different seeds); a summary with Wilson 95 % intervals at the end (also:
python benchmarks/diagnose_rates.py --summary FILE [FILE...]).

Run: nice -n 10 python benchmarks/diagnose_rates.py OUT.jsonl --nulls 60 --effects 10 [--seed 0]
     (--effects: replicates per effect; --only NAME,NAME: plant only those effects;
     --design NAME: the testbed campaign of independent_wheel.DESIGNS, default "issue";
     --duration S: seconds per run, default 10)
Each line also keeps every candidate's gate figures (p_adj, held-out gain, active folds,
delta BIC), so a change of the gates can be re-scored on the same replicates
(``--summary FILE --gates GAIN,SHARE,BIC[,ALPHA[,BIG_GAIN,SHARE_BIG]]``: the first-step
verdict the engine's selection rule gives with those gate values). A candidate whose raw
score-test p was >= 0.05 was neither fitted nor cross-validated (engine.py UNTESTED: no
held-out gain or delta BIC, ``folds_computed`` false, raw p kept as ``p_raw``); it fails at
any ALPHA <= its p_adj (p_adj >= p_raw), and a replicate where it would reach gate 1 at a
larger ALPHA is counted as not re-scorable, not decided.
``--effect-gates NAME=GAIN,SHARE,BIC,ALPHA[,BIG_GAIN,SHARE_BIG]`` (repeatable, with --summary
or --classify): that effect's candidates are gated with these values, the others with --gates
(or the shipped ones); the per-effect gates an adapter may carry, re-scored.
``--by-rho`` (with --summary): the false alarms and each effect's recovery also by the colour
of the sensor noise (white, AR(1) rho < 0.8, rho >= 0.8).
``--classify FILE [FILE...] [--gates ...]``: every false alarm and every missed or misnamed
plant, with the gates the deciding candidates fail and the case's draws (rho, noise, wheel,
slip programme, n, k), to see which gate or which draws decide before changing anything.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
DURATION_S = 10.0   # per run (8 runs, 10 Hz: 800 samples)


def gate_fails(c: dict, gain: float, share: float, bic: float, alpha: float = 0.05,
               big_gain: float = math.inf, share_big: float = 0.5) -> list[str]:
    """The gates candidate ``c`` (a recorded row) fails under these gate values, as redecide
    applies them: "p", "gain", "folds", "bic"; a row the engine did not fit (raw p >= ALPHA,
    ``folds_computed`` false) has only its score test recorded: "p", or "not computed" at an
    alpha where it would have reached gate 1."""
    if not c.get("folds_computed", True):
        return ["p"] if c["p_adj"] >= alpha else ["not computed"]
    need = max(3, math.ceil((share_big if c["gain"] > big_gain else share) * c["folds_active"]))
    fails = [] if c["p_adj"] < alpha else ["p"]
    fails += [] if c["gain"] > gain else ["gain"]
    fails += [] if c["folds_active"] >= 3 and c["folds_improved_active"] >= need else ["folds"]
    return fails + ([] if c["dbic"] < bic else ["bic"])


def redecide(row: dict, gain: float, share: float, bic: float, alpha: float = 0.05,
             big_gain: float = math.inf, share_big: float = 0.5,
             own: dict[str, tuple[float, ...]] | None = None) -> tuple[str, str | None]:
    """The first-step verdict under other gate values, from the recorded candidate figures
    (engine.screen's gates, fold share ``share_big`` above a gain of ``big_gain``, the largest
    held-out gain of those passing; an unexplained-structure verdict of the black box is kept
    as recorded, and the black box is not re-run on the model a changed choice leaves).
    ``own``: gate values of named effects, used for their candidates instead."""
    if row["verdict"] == "unexplained-structure":
        return row["verdict"], row["effect"]
    passing = []
    for c in row.get("candidates", []):
        if c["test"] == "not-testable":
            continue
        mine = (own or {}).get(c["name"])
        fails = gate_fails(c, *mine) if mine else gate_fails(c, gain, share, bic, alpha, big_gain, share_big)
        if fails == ["not computed"]:   # gate 1 passed at this alpha, but no folds recorded
            return "not-rescorable", c["name"]
        if not fails:
            passing.append(c)
    if not passing:
        return "no-missing-effect", None
    return "missing-effect", max(passing, key=lambda c: c["gain"])["name"]


def classify(rows: list[dict], gates: tuple[float, ...],
             own: dict[str, tuple[float, ...]] | None = None) -> str:
    """One block per false alarm and per missed or misnamed plant: the case's draws, the
    verdict under ``gates``, and the figures of the candidates that decide it (the planted
    effect's own row for a miss; every candidate with p_adj < 0.2 or a gain above 1 % for an
    alarm)."""
    out = []
    for r in rows:
        if "candidates" not in r:
            continue
        verdict, effect = redecide(r, *gates, own=own)
        planted = r["planted"] if r["effect_size"] > 0 else None
        if (planted is None and verdict == "no-missing-effect") or (planted and effect == planted):
            continue
        kind = "ALARM" if planted is None else ("MISS" if verdict != "missing-effect" else "WRONG")
        out.append(f"{kind} seed {r['seed']} replicate {r['replicate']} planted {planted or 'none'} -> "
                   f"{effect or verdict}: rho {r['rho']:.2f}, noise {r['noise']:.2f}x, wheel "
                   f"{r['radius']:g}x{r['width']:g} m, n {r['n']:.2f}, k {1000 * r['k']:.1f} mm, "
                   f"c {r['c'] / 1000:.1f} kPa, phi {r['phi_deg']:.0f} deg"
                   + (f", slip {r['sweep']}" if "sweep" in r else ""))
        for c in r["candidates"]:
            if c["test"] == "not-testable":
                continue
            if not c.get("folds_computed", True):
                if c["name"] in (planted, effect):
                    out.append(f"    {c['name']}: p_adj {c['p_adj']:.2g}, not fitted (raw p >= 0.05)")
                continue
            if c["name"] == planted or (planted is None and (c["p_adj"] < 0.2 or c["gain"] > 0.01)) \
                    or c["name"] == effect:
                fails = gate_fails(c, *((own or {}).get(c["name"]) or gates))
                out.append(f"    {c['name']}: p_adj {c['p_adj']:.2g}, gain {100 * c['gain']:.1f} %, "
                           f"better in {c['folds_improved_active']}/{c['folds_active']} active folds, "
                           f"dBIC {c['dbic']:.0f}; fails {', '.join(fails) or 'none'}")
    return "\n".join(out) if out else "no false alarm and no missed plant"


def shipped_gates() -> tuple[float, ...]:
    """The soil model's gates in the ``--gates`` order: GAIN, SHARE, BIC, ALPHA, BIG_GAIN,
    SHARE_BIG."""
    from terrainctl.diagnose.adapters import SoilAdapter
    g = SoilAdapter.gates
    return (g.min_gain, g.fold_share, g.bic, g.alpha, g.big_gain, g.fold_share_big)


def summary(rows: list[dict], gates: tuple[float, ...] | None = None,
            own: dict[str, tuple[float, ...]] | None = None, by_rho: bool = False) -> str:
    lost = 0
    if own and gates is None:
        gates = shipped_gates()
    if gates is not None:
        rows = [dict(r, **dict(zip(("verdict", "effect"), redecide(r, *gates, own=own))))
                for r in rows if "candidates" in r]
        lost = sum(r["verdict"] == "not-rescorable" for r in rows)
        rows = [r for r in rows if r["verdict"] != "not-rescorable"]
    from terrainctl.diagnose.selftest import wilson

    def pct(k: int, m: int) -> str:
        lo, hi = wilson(k, m)
        return f"{k}/{m} = {100 * k / max(m, 1):.1f} % [95 % {100 * lo:.1f}, {100 * hi:.1f}]"

    out = [(f"{lost} replicate(s) left out: a candidate without folds (raw p >= 0.05) reaches "
            "gate 1 at this alpha")] if lost else []
    nulls = [r for r in rows if r["effect_size"] == 0]
    fa = sum(r["verdict"] != "no-missing-effect" for r in nulls)
    out.append(f"null: false alarms {pct(fa, len(nulls))} (target <= 5 %)")
    wrong: dict[str, int] = {}
    for r in nulls:
        if r["verdict"] != "no-missing-effect":
            key = r["effect"] or r["verdict"]
            wrong[key] = wrong.get(key, 0) + 1
    if wrong:
        out.append("  false alarms by verdict: " + ", ".join(f"{k} {v}" for k, v in sorted(wrong.items())))
    planted = sorted({r.get("planted", "bulldozing") for r in rows if r["effect_size"] > 0})
    for name in planted:
        eff = [r for r in rows if r["effect_size"] > 0 and r.get("planted", "bulldozing") == name]
        rec = sum(r["verdict"] == "missing-effect" for r in eff)
        right = sum(r["verdict"] == "missing-effect" and r["effect"] == name for r in eff)
        names: dict[str, int] = {}
        for r in eff:
            key = r["effect"] if r["verdict"] == "missing-effect" else r["verdict"]
            names[key] = names.get(key, 0) + 1
        out.append(f"{name} (10 %): recovered {pct(rec, len(eff))} (target >= 90 %); named right "
                   f"{pct(right, rec)} (target >= 95 %); verdicts: "
                   + ", ".join(f"{k} {v}" for k, v in sorted(names.items())))
    if by_rho:
        out.append(colour_breakdown(rows))
    secs = [r["seconds"] for r in rows]
    if secs:
        out.append(f"{len(rows)} replicates, median {np.median(secs):.1f} s CPU each")
    return "\n".join(out)


RHO_BANDS = (("white", lambda r: r == 0.0), ("rho < 0.8", lambda r: 0.0 < r < 0.8),
             ("rho >= 0.8", lambda r: r >= 0.8))


def colour_breakdown(rows: list[dict]) -> str:
    """False alarms and recoveries per band of the sensor noise's AR(1) coefficient."""
    out = []
    for label, inside in RHO_BANDS:
        sel = [r for r in rows if inside(r["rho"])]
        nulls = [r for r in sel if r["effect_size"] == 0]
        parts = [f"false alarms {sum(r['verdict'] != 'no-missing-effect' for r in nulls)}/{len(nulls)}"]
        for name in sorted({r["planted"] for r in sel if r["effect_size"] > 0}):
            eff = [r for r in sel if r["effect_size"] > 0 and r["planted"] == name]
            parts.append(f"{name} {sum(r['verdict'] == 'missing-effect' for r in eff)}/{len(eff)}")
        out.append(f"  {label}: " + ", ".join(parts))
    return "by noise colour (recovered of planted):\n" + "\n".join(out)


def effect_gates(argv: list[str]) -> dict[str, tuple[float, ...]]:
    """{effect: gate values} from each ``--effect-gates NAME=GAIN,SHARE,BIC,ALPHA[,...]``."""
    own = {}
    for k, a in enumerate(argv[:-1]):
        if a == "--effect-gates":
            name, values = argv[k + 1].split("=", 1)
            own[name] = tuple(float(v) for v in values.split(","))
    return own


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        return
    mode = next((m for m in ("--summary", "--classify") if m in sys.argv), None)
    if mode is not None:
        rest = sys.argv[sys.argv.index(mode) + 1:]
        files = [a for k, a in enumerate(rest) if not a.startswith("--")
                 and not (k > 0 and rest[k - 1] in ("--gates", "--effect-gates"))]
        own = effect_gates(sys.argv)
        rows = [json.loads(x) for f in files for x in Path(f).read_text().splitlines() if x]
        gates = None
        if "--gates" in sys.argv:
            gates = tuple(float(v) for v in sys.argv[sys.argv.index("--gates") + 1].split(","))
        if mode == "--classify":
            print(classify(rows, gates or shipped_gates(), own))
        else:
            print(summary(rows, gates, own, "--by-rho" in sys.argv))
        return
    from terrainctl.diagnose import diagnose
    from tests.diagnose.independent_wheel import (
        EFFECTS,
        draw_case,
        simulate_case,
        with_design,
    )

    out = Path(sys.argv[1])
    arg = lambda name, d: int(sys.argv[sys.argv.index(name) + 1]) if name in sys.argv else d
    n_null, n_eff, seed = arg("--nulls", 60), arg("--effects", 10), arg("--seed", 0)
    only = sys.argv[sys.argv.index("--only") + 1].split(",") if "--only" in sys.argv else EFFECTS
    design = sys.argv[sys.argv.index("--design") + 1] if "--design" in sys.argv else "issue"
    duration = float(sys.argv[sys.argv.index("--duration") + 1]) if "--duration" in sys.argv else DURATION_S
    plan = [(0.0, "none")] * n_null + [(0.10, e) for e in only for _ in range(n_eff)]
    order = np.random.default_rng(seed).permutation(len(plan))   # interleave nulls and effects
    with out.open("a") as fh:
        for k in order:
            rng = np.random.default_rng([seed, int(k)])
            case = with_design(draw_case(rng), design)
            size, planted = plan[k]
            log, truth = simulate_case(case, seed=int(rng.integers(2**31)), effect_size=size,
                                       duration=duration, effect=planted if size > 0 else "bulldozing")
            t0 = time.process_time()
            res = diagnose([log], "soil", max_steps=1)
            row = {"seed": seed, "replicate": int(k), "effect_size": size, "planted": planted,
                   "magnitude": truth["magnitude"], "verdict": res.verdict,
                   "effect": res.effect, "seconds": time.process_time() - t0,
                   "sweep": case.sweep, "n": case.n, "c": case.c, "phi_deg": math.degrees(case.phi), "k": case.k,
                   "c1": case.c1, "c2": case.c2, "radius": case.radius, "width": case.width,
                   "rho": case.rho, "noise": case.noise, "loads": [case.loads[0], case.loads[-1]],
                   "fit_c": res.baseline["params"].get("c"), "fit_phi": res.baseline["params"].get("phi"),
                   "message": res.message, "design": design, "duration": duration,
                   "candidates": [{"name": c.name, "p_adj": c.p_adj, "gain": c.heldout_gain,
                                   "p_raw": c.p_raw, "folds_computed": c.folds_computed,
                                   "folds_active": c.folds_active, "test": c.test_kind,
                                   "folds_improved_active": c.folds_improved_active,
                                   "dbic": c.delta_bic, "passes": c.passes, "params": c.params}
                                  for c in res.candidates]}
            fh.write(json.dumps(row) + "\n")
            fh.flush()
    rows = [json.loads(x) for x in out.read_text().splitlines() if x]
    print(summary(rows))


if __name__ == "__main__":
    main()
