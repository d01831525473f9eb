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


def replicate(case: str, seed: int) -> dict:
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
           "proposed": [t["expression"] for t in terms], "cpu_s": round(cpu, 2),
           "heldout_base": base, "heldout_after_proposal": prop["heldout_rmse_after"]}
    row["right_channels"] = bool(terms) and all(c in terms[0]["channels"] for c in channels)
    if truth is not None:
        tr = diagnose(logs, model, max_steps=1, with_terms=[truth]).to_dict()
        key = next(k for k in tr["after"]["params"] if k.endswith("." + truth.split("*")[0].split()[-1]))
        lo, hi = tr["after"]["param_ci"][key]
        row.update({"true_value": value, "fitted": tr["after"]["params"][key], "ci": [lo, hi],
                    "covered": bool(lo <= value <= hi),
                    "heldout_true_term": tr["after"]["heldout_rmse"]})
        cut_true = base - tr["after"]["heldout_rmse"]
        cut_prop = base - prop["heldout_rmse_after"]
        row["cut_ratio"] = cut_prop / cut_true if cut_true > 0 else float("nan")
        row["heldout_true_term"] = tr["after"]["heldout_rmse"]
        row.update(alone(logs, model, row))
    return row


def alone(logs: list, model: str, row: dict) -> dict:
    """The proposed terms on their own (--with-term, no registry effect beside them): their
    held-out cut against the true term's, both from the same baseline."""
    from terrainctl.diagnose import diagnose
    if not row["proposed"]:
        return {"cut_ratio_alone": 0.0}
    d = diagnose(logs, model, max_steps=1, with_terms=row["proposed"]).to_dict()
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


def summary(rows: list[dict]) -> list[str]:
    out = []
    for case in CASES:
        rs = [r for r in rows if r["case"] == case]
        if not rs:
            continue
        n = len(rs)
        if CASES[case][1] is None:
            k = sum(bool(r["proposed"]) for r in rs)
            lo, hi = wilson(k, n)
            out.append(f"{case}: a term proposed in {k}/{n} ({100 * k / n:.0f} %, 95 % CI "
                       f"{100 * lo:.0f}-{100 * hi:.0f} %); verdicts "
                       + ", ".join(f"{v} {sum(r['verdict'] == v for r in rs)}"
                                   for v in sorted({r['verdict'] for r in rs})))
            continue
        k = sum(r["right_channels"] for r in rs)
        lo, hi = wilson(k, n)
        kc = sum(r["covered"] for r in rs)
        clo, chi = wilson(kc, n)
        ratios = [r["cut_ratio"] for r in rs if math.isfinite(r["cut_ratio"])]
        k80 = sum(x >= 0.8 for x in ratios)
        rlo, rhi = wilson(k80, len(ratios))
        solo = [r["cut_ratio_alone"] for r in rs if math.isfinite(r.get("cut_ratio_alone", math.nan))]
        s80 = sum(x >= 0.8 for x in solo)
        slo, shi = wilson(s80, len(solo))
        out.append(f"{case}: right channels in {k}/{n} ({100 * k / n:.0f} %, CI {100 * lo:.0f}-"
                   f"{100 * hi:.0f} %); cut >= 80 % of the true term's in {k80}/{len(ratios)} "
                   f"(CI {100 * rlo:.0f}-{100 * rhi:.0f} %), median ratio "
                   f"{np.median(ratios):.2f}; proposed term(s) alone >= 80 % in {s80}/{len(solo)} "
                   f"(CI {100 * slo:.0f}-{100 * shi:.0f} %, median "
                   f"{np.median(solo) if solo else float('nan'):.2f}); --with-term CI covers the truth in {kc}/{n} "
                   f"({100 * kc / n:.0f} %, CI {100 * clo:.0f}-{100 * chi:.0f} %)")
    cpu = [r["cpu_s"] for r in rows]
    out.append(f"diagnose --propose CPU per replicate: median {np.median(cpu):.1f} s, max {max(cpu):.1f} s")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--replicates", type=int, default=20)
    ap.add_argument("--case", action="append", choices=list(CASES))
    ap.add_argument("--seed0", type=int, default=500)
    ap.add_argument("--alone-from", help="JSON lines of an earlier run: add the proposed terms' "
                                         "own cut (cut_ratio_alone) and summarise")
    a = ap.parse_args()
    rows = []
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
            row = replicate(case, a.seed0 + r)
            rows.append(row)
            print(json.dumps(row), flush=True)
    print("\n".join(summary(rows)), flush=True)
    _ = sys


if __name__ == "__main__":
    main()
