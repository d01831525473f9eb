"""False-alarm and recovery rates of `diagnose --model soil` on the INDEPENDENT wheel simulator
(tests/diagnose/independent_wheel.py: its own quadrature and load balance), drawn from the
issue-11 family. Each built-in soil effect is planted, written independently, at the magnitude
that changes DP by 10 % in RMS (slip-sinkage: the logged sinkage; temperature-torque: the
logged torque; neither changes DP). One JSON line per replicate to the output file (append:
run it in chunks with different seeds); a summary with Wilson 95 % intervals at the end (also:
python benchmarks/diagnose_rates.py --summary FILE [FILE...]).

Run: nice -n 10 python benchmarks/diagnose_rates.py OUT.jsonl --nulls 60 --effects 10 [--seed 0]
     (--effects: replicates per effect; --only NAME,NAME: plant only those effects)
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

    def pct(k: int, m: int) -> str:
        lo, hi = wilson(k, m)
        return f"{k}/{m} = {100 * k / max(m, 1):.1f} % [95 % {100 * lo:.1f}, {100 * hi:.1f}]"

    out = []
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
    secs = [r["seconds"] for r in rows]
    if secs:
        out.append(f"{len(rows)} replicates, median {np.median(secs):.1f} s CPU each")
    return "\n".join(out)


def main() -> None:
    if "--summary" in sys.argv:
        files = [a for a in sys.argv[sys.argv.index("--summary") + 1:] if not a.startswith("--")]
        rows = [json.loads(x) for f in files for x in Path(f).read_text().splitlines() if x]
        print(summary(rows))
        return
    from terrainctl.diagnose import diagnose
    from tests.diagnose.independent_wheel import EFFECTS, draw_case, simulate_case

    out = Path(sys.argv[1])
    arg = lambda name, d: int(sys.argv[sys.argv.index(name) + 1]) if name in sys.argv else d  # noqa: E731
    n_null, n_eff, seed = arg("--nulls", 60), arg("--effects", 10), arg("--seed", 0)
    only = sys.argv[sys.argv.index("--only") + 1].split(",") if "--only" in sys.argv else EFFECTS
    plan = [(0.0, "none")] * n_null + [(0.10, e) for e in only for _ in range(n_eff)]
    order = np.random.default_rng(seed).permutation(len(plan))   # interleave nulls and effects
    with out.open("a") as fh:
        for k in order:
            rng = np.random.default_rng([seed, int(k)])
            case = draw_case(rng)
            size, planted = plan[k]
            log, truth = simulate_case(case, seed=int(rng.integers(2**31)), effect_size=size,
                                       duration=DURATION_S, effect=planted if size > 0 else "bulldozing")
            t0 = time.process_time()
            res = diagnose([log], "soil", max_steps=1)
            row = {"seed": seed, "replicate": int(k), "effect_size": size, "planted": planted,
                   "magnitude": truth["magnitude"], "verdict": res.verdict,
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
