"""False-alarm and recovery rates of `diagnose --model soil` on the INDEPENDENT wheel simulator
(tests/diagnose/independent_wheel.py: its own quadrature and load balance), drawn from the
issue-11 family. One JSON line per replicate to the output file; a summary with Wilson 95 %
intervals at the end (also: python benchmarks/diagnose_rates.py --summary FILE).

Run: nice -n 10 python benchmarks/diagnose_rates.py OUT.jsonl --nulls 60 --effects 40 [--seed 0]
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


def summary(rows: list[dict]) -> str:
    from terrainctl.diagnose.selftest import wilson
    out = []
    nulls = [r for r in rows if r["effect_size"] == 0]
    eff = [r for r in rows if r["effect_size"] > 0]
    fa = sum(r["verdict"] != "no-missing-effect" for r in nulls)
    lo, hi = wilson(fa, len(nulls))
    out.append(f"null: false alarms {fa}/{len(nulls)} = {100 * fa / max(len(nulls), 1):.1f} % "
               f"[95 % {100 * lo:.1f}, {100 * hi:.1f}] (target <= 5 %)")
    rec = sum(r["verdict"] == "missing-effect" for r in eff)
    right = sum(r["verdict"] == "missing-effect" and r["effect"] == "bulldozing" for r in eff)
    lo, hi = wilson(rec, len(eff))
    out.append(f"bulldozing (10 % of DP): recovered {rec}/{len(eff)} = {100 * rec / max(len(eff), 1):.1f} % "
               f"[95 % {100 * lo:.1f}, {100 * hi:.1f}] (target >= 90 %)")
    lo, hi = wilson(right, rec)
    out.append(f"  named right {right}/{rec} = {100 * right / max(rec, 1):.1f} % [95 % {100 * lo:.1f}, "
               f"{100 * hi:.1f}] (target >= 95 %)")
    secs = [r["seconds"] for r in rows]
    if secs:
        out.append(f"{len(rows)} replicates, median {np.median(secs):.1f} s each")
    return "\n".join(out)


def main() -> None:
    if "--summary" in sys.argv:
        rows = [json.loads(x) for x in Path(sys.argv[sys.argv.index("--summary") + 1]).read_text().splitlines() if x]
        print(summary(rows))
        return
    from terrainctl.diagnose import diagnose
    from tests.diagnose.independent_wheel import draw_case, simulate_case

    out = Path(sys.argv[1])
    arg = lambda name, d: int(sys.argv[sys.argv.index(name) + 1]) if name in sys.argv else d  # noqa: E731
    n_null, n_eff, seed = arg("--nulls", 60), arg("--effects", 40), arg("--seed", 0)
    plan = [0.0] * n_null + [0.10] * n_eff
    order = np.random.default_rng(seed).permutation(len(plan))   # interleave nulls and effects
    with out.open("a") as fh:
        for k in order:
            rng = np.random.default_rng([seed, int(k)])
            case = draw_case(rng)
            log, truth = simulate_case(case, seed=int(rng.integers(2**31)), effect_size=plan[k],
                                       duration=DURATION_S)
            t0 = time.process_time()
            res = diagnose([log], "soil", max_steps=1)
            row = {"replicate": int(k), "effect_size": plan[k], "verdict": res.verdict,
                   "effect": res.effect, "seconds": time.process_time() - t0,
                   "n": case.n, "c": case.c, "phi_deg": math.degrees(case.phi), "k": case.k,
                   "c1": case.c1, "c2": case.c2, "radius": case.radius, "width": case.width,
                   "rho": case.rho, "noise": case.noise, "loads": [case.loads[0], case.loads[-1]],
                   "fit_c": res.baseline["params"].get("c"), "fit_phi": res.baseline["params"].get("phi"),
                   "message": res.message}
            fh.write(json.dumps(row) + "\n")
            fh.flush()
    rows = [json.loads(x) for x in out.read_text().splitlines() if x]
    print(summary(rows))


if __name__ == "__main__":
    main()
