"""False-alarm and recovery rates of `diagnose --model drawbar` on the independent
triangular-stress wheel (tests/diagnose/independent_drawbar.py), drawn from its family.

Replicate k draws one case (benchmarks/diagnose_rates_models.py's drawing, same seeds) and
diagnoses its null; every ``--effects-every``-th replicate is also diagnosed once per planted
effect (10 % of the DP the form with theory's constants does not predict). A null costs a fifth
of a replicate with all effects, so a run cut short still has both kinds of figure.

One JSON line per diagnosis, a replicate written whole and flushed; an interrupted run resumes.
Run: nice -n 10 python benchmarks/diagnose_rates_drawbar.py OUT.jsonl --replicates 200
Summary: python benchmarks/diagnose_rates_models.py --summary OUT.jsonl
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--replicates", type=int, default=200)
    ap.add_argument("--effects-every", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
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
