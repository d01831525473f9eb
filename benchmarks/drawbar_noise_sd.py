"""The drawbar fit's sensor-noise estimate (diagnose/drawbar_eiv.py noise_sds) against the
noise the independent testbed realised, replicate by replicate of the rates family
(benchmarks/diagnose_rates_drawbar.py's drawing, nulls): the ratio estimate / realised per
channel, by noise colour. The realised sd is the simulator's answer: only this benchmark reads
it. ``--method second-differences`` is diagnose's (drawbar_eiv.noise_sds), ``reml`` the
candidate of benchmarks/drawbar_noise_reml.py.

Run: nice -n 10 python benchmarks/drawbar_noise_sd.py --replicates 40 [--method reml] [--out F.jsonl]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

CHANNELS = {"DP": "drawbar_pull", "T": "wheel_torque", "z": "sinkage", "W": "normal_load"}


def replicate(k: int, seed: int, method: str) -> dict:
    import pandas as pd

    import tests.diagnose.independent_drawbar as idb
    from terrainctl.diagnose import drawbar_eiv
    from terrainctl.diagnose.adapters import DrawbarAdapter
    rng = np.random.default_rng([seed, k])
    case, s = idb.draw_case(rng), int(rng.integers(2**31))
    log, _ = idb.simulate_case(case, seed=s)
    clean = idb._channels(case, idb.programme(case, s), None, 0.0)
    real = {c: float(np.std(log[n].v - clean[n])) for c, n in CHANNELS.items()}
    frame = DrawbarAdapter().dataset([log]).frame
    codes = pd.factorize(frame["run"])[0]
    t0 = time.process_time()
    if method == "reml":
        from drawbar_noise_reml import noise_sds
    else:
        noise_sds = drawbar_eiv.noise_sds
    est = noise_sds(frame, codes)
    return {"replicate": k, "rho": case.rho, "sweep": case.sweep, "seconds": time.process_time() - t0,
            **{f"ratio_{c}": est[c] / real[c] for c in CHANNELS}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicates", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--method", choices=("second-differences", "reml"), default="second-differences")
    ap.add_argument("--out", type=Path, help="append one JSON line per replicate")
    ap.add_argument("--summary", action="store_true", help="only summarise --out (of --method)")
    a = ap.parse_args()
    rows = []
    if a.summary:
        rows = [r for r in map(json.loads, a.out.read_text().splitlines()) if r["method"] == a.method]
    for k in range(0 if a.summary else a.replicates):
        rows.append(replicate(k, a.seed, a.method))
        if a.out:
            with a.out.open("a") as fh:
                fh.write(json.dumps({"method": a.method, **rows[-1]}) + "\n")
    groups = {"white": [r for r in rows if r["rho"] == 0], "rho < 0.8": [r for r in rows if 0 < r["rho"] < 0.8],
              "rho >= 0.8": [r for r in rows if r["rho"] >= 0.8], "steps": [r for r in rows if r["sweep"] == "steps"],
              "all": rows}
    print(f"{a.method}: estimate / realised sd, median [10 %, 90 %] of {len(rows)} nulls "
          f"({np.mean([r['seconds'] for r in rows]):.3f} s CPU each); then the ratios to DP's "
          "(what the orthogonal-distance fit uses) over the realised ones")
    for g, rs in groups.items():
        if rs:
            print(f"{g:<11} n {len(rs):3d} " + "  ".join(
                f"{c} {np.median(v):.3f} [{np.quantile(v, 0.1):.2f}, {np.quantile(v, 0.9):.2f}]"
                for c in CHANNELS for v in [[r[f'ratio_{c}'] for r in rs]]))
            print(" " * 18 + "  ".join(
                f"{c}/DP {np.median(v):.3f} [{np.quantile(v, 0.1):.2f}, {np.quantile(v, 0.9):.2f}]"
                for c in ("T", "z", "W") for v in [[r[f'ratio_{c}'] / r['ratio_DP'] for r in rs]]))


if __name__ == "__main__":
    main()
