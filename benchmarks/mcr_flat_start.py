"""Does the mean motor current of a skid-steer robot start flat at low rates of turn? The real
BorealTC Husky runs (../shared/data/borealtc), side by side.

Why ask: with rolling resistance R and turning moment M the sides pull R/2 +- M/B, so while
M/B < R/2 the inner side still pulls, the mean of the two |currents| stays at the rolling level
and the MCR curve would start flat up to the rate where the inner side switches to braking
(tests/diagnose/independent_mcr.py has exactly that kink). If the data show it, the MCR model
needs it; if not, it is an artefact of that force balance.

Per terrain: the inner and outer side's current and their mean, binned in octiles of |w| over
the samples `diagnose --model mcr` uses (mcr.samples: increasing-rate segments or all turning
samples), with the mean linear speed; then the residual of the fitted MCR exponential in the
lowest octile (a flat start leaves it positive: the data sit above a curve that starts rising).
Run: python benchmarks/mcr_flat_start.py [TERRAIN ...]   (default SANDY_LOAM ASPHALT ICE SNOW)
"""

from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
# where the tests look for the real data: $TERRAINCTL_SHARED, else ../shared beside the project
DATA = Path(os.environ.get("TERRAINCTL_SHARED", ROOT.parent / "shared")) / "data" / "borealtc"


def terrain_table(terrain: str) -> str:
    from terrainctl.errors import NotEnoughDataError
    from terrainctl.io import load_runs
    from terrainctl.mcr import mcr_samples
    from terrainctl.mcr.fit import fit_mcr_exponential
    frames = []
    for log in load_runs(sorted((DATA / terrain).glob("*.csv"))):
        try:
            frames.append(mcr_samples(log))
        except NotEnoughDataError:
            continue
    df = pd.concat(frames, ignore_index=True)
    p = df.pivot_table(index="t", columns="side", values=["current", "omega", "speed"]).dropna()
    w = p[("omega", "l")].to_numpy()
    il, ir = p[("current", "l")].to_numpy(), p[("current", "r")].to_numpy()
    inner, outer = np.where(w >= 0, il, ir), np.where(w >= 0, ir, il)
    speed = np.abs(p[("speed", "l")].to_numpy())
    aw, mean = np.abs(w), 0.5 * (il + ir)
    fit = fit_mcr_exponential(aw, mean)
    resid = mean - fit.predict(aw)
    q = np.quantile(aw, np.linspace(0.0, 1.0, 9))
    lines = [(f"{terrain}: {aw.size} samples; MCR fit I_max {fit.i_max:.2f} A, K_w {fit.k:.3f} rad/s, "
              f"i0 {fit.i0:.2f} A")]
    for lo, hi in itertools.pairwise(q):
        m = (aw >= lo) & (aw <= hi)
        lines.append(f"  |w| {lo:.3f}-{hi:.3f} rad/s: inner {inner[m].mean():6.2f} A  outer "
                     f"{outer[m].mean():6.2f} A  mean {mean[m].mean():6.2f} A  residual "
                     f"{resid[m].mean():+.2f} A  speed {np.nanmean(speed[m]):.2f} m/s")
    return "\n".join(lines)


def main() -> None:
    for terrain in sys.argv[1:] or ["SANDY_LOAM", "ASPHALT", "ICE", "SNOW"]:
        print(terrain_table(terrain))


if __name__ == "__main__":
    main()
