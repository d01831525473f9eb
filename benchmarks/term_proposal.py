"""Term proposal on simulated logs with off-registry effects: how often the right channels are
proposed, how much of the true term's held-out cut the proposal achieves, how often a null log
gets a term, and whether ``--with-term`` with the true expression covers the coefficient.

Run: nice -n 10 /work/venv/bin/python benchmarks/term_proposal.py [--replicates N] [--case C]...
Cases: battery (soil, DP += a (V_batt - 24) W), slip-drag (soil, DP -= c v_s^2),
temperature-offset (mcr, I += b (Theta - 25)), null-soil, null-mcr. Prints one JSON line per
replicate and a summary with Wilson 95 % intervals (docs/diagnose.md, "Term proposal").
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

SOIL_DURATION = 15.0
TEMPERATURE_STARTS = (30.0, 40.0, 50.0, 60.0, 70.0, 80.0)

CASES = {
    # name: (model, truth expression, true parameter value, channels the term must contain)
    "battery": ("soil", "DP += a*(battery_voltage - 24)*W", 0.01, ("battery_voltage",)),
    "slip-drag": ("soil", "DP -= c*slip_velocity**2", 150.0, ("slip_velocity",)),
    "temperature-offset": ("mcr", "current += b*(motor_temperature - 25)", 0.01,
                           ("motor_temperature",)),
    "null-soil": ("soil", None, None, ()),
    "null-mcr": ("mcr", None, None, ()),
}


def case_logs(case: str, seed: int) -> list:
    from terrainctl.simulate.testbed import simulate_testbed
    if CASES[case][0] == "soil":
        effects = [("battery-sag", {"a": 0.0})]       # the channel is logged in every case
        if case == "battery":
            effects = [("battery-sag", {})]
        elif case == "slip-drag":
            effects.append(("slip-drag", {}))
        log, _ = simulate_testbed(seed=seed, effects=effects, duration=SOIL_DURATION)
        return [log]
    from terrainctl.diagnose.selftest import robot_logs
    eff = [("temperature-offset", {})] if case == "temperature-offset" else []
    logs = robot_logs(seed, effects=eff)
    if case == "temperature-offset":
        # robot_logs varies the start temperature for temperature-torque only: do it here
        from terrainctl.simulate.robot import simulate_robot
        from terrainctl.diagnose.selftest import SPEEDS
        logs = []
        for k, t0 in enumerate(TEMPERATURE_STARTS):
            log, _ = simulate_robot(seed=seed * 100 + k, speed=SPEEDS[k],
                                    effects=[("temperature-offset", {"start": t0})])
            log.run = f"vfr{k + 1:02d}"
            logs.append(log)
    return logs


def replicate(case: str, seed: int, with_alone: bool = True) -> dict:
    from terrainctl.diagnose import diagnose
    model, truth, value, channels = CASES[case]
    logs = case_logs(case, seed)
    t0 = time.process_time()
    res = diagnose(logs, model, max_steps=1, propose=True)
    cpu = time.process_time() - t0
    d = res.to_dict()
    prop = d["proposal"]
    terms = prop["terms"]
    base = d["baseline"]["heldout_rmse"]
    row = {"case": case, "seed": seed, "verdict": d["verdict"], "effect": d["effect"],
           "selected": d["selected"], "dropped": [e["name"] for e in prop["dropped_effects"]],
           "proposed": [t["expression"] for t in terms], "cpu_s": round(cpu, 2),
           "heldout_base": base, "heldout_after_proposal": prop["heldout_rmse_after"]}
    row["right_channels"] = bool(terms) and all(c in terms[0]["channels"] for c in channels)
    # The largest held-out gain of a first-step library term (screened ones only): its margin to
    # the library bar (terms.LIBRARY_MIN_GAIN) on nulls and on logs with an effect.
    gains = [r["heldout_gain"] for r in (prop["steps"][0] if prop["steps"] else [])
             if r["heldout_gain"] is not None and math.isfinite(r["heldout_gain"])]
    row["best_library_gain"] = max(gains) if gains else None
    off = prop["offsets"]
    row["offsets"] = None if off is None else {k: off[k] for k in ("passes", "heldout_gain", "p_adj")}
    if truth is not None:
        row.update(coverage(logs, model, truth, value))
        cut_true = base - row["heldout_true_term"]
        cut_prop = base - prop["heldout_rmse_after"]
        row["cut_ratio"] = cut_prop / cut_true if cut_true > 0 else float("nan")
        if with_alone:
            row.update(alone(logs, model, row))
    return row


def coverage(logs: list, model: str, truth: str, value: float) -> dict:
    """--with-term with the true expression: the coefficient and its 95 % interval, and the
    held-out error, as ``diagnose(..., with_terms=[truth])`` reports them in ``after`` (the
    model with the term; the registry screen, black box and views after it change nothing
    there, so they are not run)."""
    from terrainctl.diagnose.adapters import get_adapter
    from terrainctl.diagnose.engine import forward_select
    from terrainctl.diagnose.terms import term_effect
    adapter = get_adapter(model)
    ds = adapter.dataset(list(logs))
    adapter = adapter.bound(ds)
    term = term_effect(truth, adapter, ds)
    state = forward_select(adapter, ds, [], [term], max_steps=0).forced
    key = f"{term.name}.{next(iter(term.parameters))}"
    lo, hi = state.ci()[key]
    return {"true_value": value, "fitted": state.params()[key], "ci": [lo, hi],
            "covered": bool(lo <= value <= hi),
            "heldout_true_term": state.metrics[ds.primary].heldout_rmse}


def alone(logs: list, model: str, row: dict) -> dict:
    """The proposed terms on their own (--with-term, no registry effect beside them): their
    held-out cut against the true term's, both from the same baseline."""
    from terrainctl.diagnose import diagnose
    if not row["proposed"]:
        return {"cut_ratio_alone": 0.0}
    d = diagnose(logs, model, max_steps=0, with_terms=row["proposed"]).to_dict()
    cut_true = row["heldout_base"] - row["heldout_true_term"]
    cut = row["heldout_base"] - d["after"]["heldout_rmse"]
    return {"heldout_proposed_alone": d["after"]["heldout_rmse"],
            "cut_ratio_alone": cut / cut_true if cut_true > 0 else float("nan")}


def wilson(k: int, n: int) -> tuple[float, float]:
    if n == 0:
        return float("nan"), float("nan")
    z = 1.959964
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, c - h), min(1.0, c + h)


def offsets_pass(row: dict) -> bool:
    return bool(row.get("offsets") and row["offsets"]["passes"])


def bias(rs: list[dict]) -> str:
    """Mean and spread of the fitted coefficient against the mean of its 95 % interval
    half-widths / 1.96 (what the interval states, as a normal standard error)."""
    est = np.array([r["fitted"] for r in rs])
    se = np.array([(r["ci"][1] - r["ci"][0]) / (2 * 1.959964) for r in rs])
    v = rs[0]["true_value"]
    return (f"fitted mean {est.mean():.4g} (truth {v:g}), sd {est.std(ddof=1):.3g} across "
            f"replicates, mean interval half-width / 1.96 {se.mean():.3g}")


def gain_line(rs: list[dict]) -> str:
    """Distribution of the best first-step library gain (rows without a screened term: 0)."""
    g = np.array([r["best_library_gain"] or 0.0 for r in rs if "best_library_gain" in r])
    if g.size == 0:
        return ""
    from terrainctl.diagnose.terms import LIBRARY_MIN_GAIN
    return (f"; best first-step library gain: median {100 * np.median(g):.1f} %, 95th percentile "
            f"{100 * np.quantile(g, 0.95):.1f} %, min {100 * g.min():.1f} %, max {100 * g.max():.1f} %"
            f" (bar {100 * LIBRARY_MIN_GAIN:.0f} %; above it in {int(np.sum(g > LIBRARY_MIN_GAIN))})")


def summary(rows: list[dict]) -> list[str]:
    out = []
    for case in CASES:
        rs = [r for r in rows if r["case"] == case]
        if not rs:
            continue
        n = len(rs)
        if CASES[case][1] is None:
            k = sum(bool(r["proposed"]) or offsets_pass(r) for r in rs)
            lo, hi = wilson(k, n)
            out.append(f"{case}: a term or per-run offsets proposed in {k}/{n} ({100 * k / n:.0f} "
                       f"%, 95 % CI {100 * lo:.0f}-{100 * hi:.0f} %; offsets alone "
                       f"{sum(offsets_pass(r) for r in rs)}); verdicts "
                       + ", ".join(f"{v} {sum(r['verdict'] == v for r in rs)}"
                                   for v in sorted({r['verdict'] for r in rs})) + gain_line(rs))
            continue
        kc = sum(r["covered"] for r in rs)
        clo, chi = wilson(kc, n)
        if "right_channels" not in rs[0]:        # --coverage-only rows
            out.append(f"{case}: --with-term CI covers the truth in {kc}/{n} ({100 * kc / n:.0f} %, "
                       f"CI {100 * clo:.0f}-{100 * chi:.0f} %); {bias(rs)}")
            continue
        k = sum(r["right_channels"] for r in rs)
        lo, hi = wilson(k, n)
        kp = sum(bool(r["selected"]) for r in rs)
        out.append(f"{case}: verdicts " + ", ".join(f"{v} {sum(r['verdict'] == v for r in rs)}"
                                                    for v in sorted({r['verdict'] for r in rs}))
                   + f"; a registry effect left beside the term in {kp}/{n}, dropped as its "
                   f"proxy in {sum(bool(r['dropped']) for r in rs)}/{n}; per-run offsets passed "
                   f"in {sum(offsets_pass(r) for r in rs)}/{n}" + gain_line(rs))
        ratios = [r["cut_ratio"] for r in rs if math.isfinite(r["cut_ratio"])]
        k80 = sum(x >= 0.8 for x in ratios)
        rlo, rhi = wilson(k80, len(ratios))
        solo = [r["cut_ratio_alone"] for r in rs if math.isfinite(r.get("cut_ratio_alone", math.nan))]
        s80 = sum(x >= 0.8 for x in solo)
        slo, shi = wilson(s80, len(solo))
        out.append(f"{case}: right channels in {k}/{n} ({100 * k / n:.0f} %, CI {100 * lo:.0f}-"
                   f"{100 * hi:.0f} %); cut >= 80 % of the true term's in {k80}/{len(ratios)} "
                   f"(CI {100 * rlo:.0f}-{100 * rhi:.0f} %), median ratio "
                   f"{np.median(ratios):.2f}; "
                   + (f"proposed term(s) alone >= 80 % in {s80}/{len(solo)} (CI {100 * slo:.0f}-"
                      f"{100 * shi:.0f} %, median {np.median(solo):.2f}); " if solo else "")
                   + f"--with-term CI covers the truth in {kc}/{n} "
                   f"({100 * kc / n:.0f} %, CI {100 * clo:.0f}-{100 * chi:.0f} %); {bias(rs)}")
    cpu = [r["cpu_s"] for r in rows if "cpu_s" in r]
    if cpu:
        out.append(f"diagnose --propose CPU per replicate: median {np.median(cpu):.1f} s, max "
                   f"{max(cpu):.1f} s")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--replicates", type=int, default=20)
    ap.add_argument("--case", action="append", choices=list(CASES))
    ap.add_argument("--seed0", type=int, default=500)
    ap.add_argument("--alone-from", help="JSON lines of an earlier run: add the proposed terms' "
                                         "own cut (cut_ratio_alone) and summarise")
    ap.add_argument("--skip-alone", action="store_true",
                    help="leave out the proposed terms' own cut (add it later with --alone-from)")
    ap.add_argument("--coverage-only", action="store_true",
                    help="only --with-term with the true expression (cases with an effect)")
    a = ap.parse_args()
    rows = []
    if a.coverage_only:
        for case in a.case or [c for c in CASES if CASES[c][1] is not None]:
            model, truth, value, _ = CASES[case]
            for r in range(a.replicates):
                row = {"case": case, "seed": a.seed0 + r,
                       **coverage(case_logs(case, a.seed0 + r), model, truth, value)}
                rows.append(row)
                print(json.dumps(row), flush=True)
        print("\n".join(summary(rows)), flush=True)
        return
    if a.alone_from:
        import pathlib
        for line in pathlib.Path(a.alone_from).read_text().splitlines():
            if line.startswith("{"):
                row = json.loads(line)
                if CASES[row["case"]][1] is not None and "cut_ratio_alone" not in row:
                    row.update(alone(case_logs(row["case"], row["seed"]), CASES[row["case"]][0], row))
                rows.append(row)
                print(json.dumps(row), flush=True)
        print("\n".join(summary(rows)), flush=True)
        return
    for case in a.case or list(CASES):
        for r in range(a.replicates):
            row = replicate(case, a.seed0 + r, with_alone=not a.skip_alone)
            rows.append(row)
            print(json.dumps(row), flush=True)
    print("\n".join(summary(rows)), flush=True)
    _ = sys


if __name__ == "__main__":
    main()
