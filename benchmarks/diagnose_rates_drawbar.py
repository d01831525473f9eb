"""False-alarm and recovery rates of `diagnose --model drawbar` on the independent
triangular-stress wheel (tests/diagnose/independent_drawbar.py), drawn from its family.

Replicate k draws one case (benchmarks/diagnose_rates_models.py's drawing, same seeds) and
diagnoses its null; every ``--effects-every``-th replicate is also diagnosed once per planted
effect (10 % of the DP the form with theory's constants does not predict). A null costs a fifth
of a replicate with all effects, so a run cut short still has both kinds of figure.

One JSON line per diagnosis, a replicate written whole and flushed; an interrupted run resumes.
Run: nice -n 10 python benchmarks/diagnose_rates_drawbar.py OUT.jsonl --replicates 200
Summary: python benchmarks/diagnose_rates_models.py --summary OUT.jsonl
Absorbed: python benchmarks/diagnose_rates_drawbar.py OUT.jsonl --absorbed 12
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from diagnose_rates_models import _cases, summary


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--replicates", type=int, default=200)
    ap.add_argument("--effects-every", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--absorbed", type=int, metavar="N",
                    help="only print how much of each planted effect K1..K3 absorb, N cases")
    a = ap.parse_args()
    if a.absorbed:
        print(absorbed(a.absorbed, a.seed))
        return
    from terrainctl.diagnose import diagnose
    done = set()
    if a.out.exists():
        done = {r["replicate"] for r in map(json.loads, a.out.read_text().splitlines()) if r}
    with a.out.open("a") as fh:
        for k in range(a.replicates):
            if k in done:
                continue
            rows = []
            for eff, logs, info in _cases("drawbar", k, a.seed):
                if eff is not None and k % a.effects_every:
                    break      # the generator simulates lazily: no effect is simulated
                t0 = time.process_time()
                res = diagnose(logs, "drawbar", max_steps=1)
                rows.append({"model": "drawbar", "replicate": k, "seed": a.seed, "effect": eff,
                             "verdict": res.verdict, "named": res.effect,
                             "seconds": time.process_time() - t0,
                             "baseline": res.baseline["params"], **info})
            fh.write("".join(json.dumps(r) + "\n" for r in rows))
            fh.flush()
    print(summary([json.loads(x) for x in a.out.read_text().splitlines() if x]))


if __name__ == "__main__":
    main()
