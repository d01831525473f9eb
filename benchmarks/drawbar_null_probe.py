"""Why a `diagnose --model drawbar` null false-alarms: the same drawn case (the family of
benchmarks/diagnose_rates_models.py --model drawbar, seed 0) re-simulated or re-fitted with one
thing changed, one line per variant with the verdict and the two largest held-out gains.

Variants: base; white (the case's AR(1) noise made white, same marginal sd); off-CHANNEL (that
sensor's noise off: wheel_torque, drawbar_pull, sinkage, normal_load); realised (the noise sds
the fit assumes replaced by those the simulator realised: this reads the simulator's answer and
is a probe of the estimator, never what diagnose does); declared (the case's nominal sds
declared in the log's metadata, sensors.noise_sd, as a testbed owner would from a datasheet).

Run: nice -n 10 python benchmarks/drawbar_null_probe.py 2,3,18 --variants base,white,off-wheel_torque,realised
     nice -n 10 python benchmarks/drawbar_null_probe.py 2,3,18 --variants base,declared,realised
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

CHANNELS = {"DP": "drawbar_pull", "T": "wheel_torque", "z": "sinkage", "W": "normal_load"}


def variant(k: int, name: str, seed: int = 0) -> str:
    import terrainctl.diagnose.drawbar_eiv as eiv
    import tests.diagnose.independent_drawbar as idb
    from terrainctl.diagnose import diagnose
    rng = np.random.default_rng([seed, k])
    case, s = idb.draw_case(rng), int(rng.integers(2**31))
    if name == "white":
        case = replace(case, rho=0.0)
    saved_sd, saved_est = dict(idb.NOISE_SD), eiv.noise_sds
    try:
        if name.startswith("off-"):
            idb.NOISE_SD[name[4:]] = 0.0
        log, _ = idb.simulate_case(case, seed=s)
        if name == "declared":
            idb.declare_noise(log, case)
        if name == "realised":
            ch = idb._channels(case, idb.programme(case, s), None, 0.0)
            real = {c: float(np.std(log[n].v - ch[n])) for c, n in CHANNELS.items()}
            eiv.noise_sds = lambda frame, codes: real
        res = diagnose([log], "drawbar", max_steps=1)
    finally:
        idb.NOISE_SD.update(saved_sd)
        eiv.noise_sds = saved_est
    top = sorted((c for c in res.candidates if np.isfinite(c.heldout_gain)),
                 key=lambda c: -c.heldout_gain)[:2]
    return (f"replicate {k:3d} rho {case.rho:.2f} {name:<18} {res.verdict:<18} {res.effect or '-':<18} "
            + " | ".join(f"{c.name} p {c.p_raw:.1g} gain {100 * c.heldout_gain:+.1f} % "
                         f"folds {c.folds_improved_active}/{c.folds_active}" for c in top))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("replicates", help="comma-separated replicate numbers")
    ap.add_argument("--variants", default="base,white,off-wheel_torque,realised")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    for k in (int(x) for x in a.replicates.split(",")):
        for v in a.variants.split(","):
            print(variant(k, v, a.seed), flush=True)


if __name__ == "__main__":
    main()
