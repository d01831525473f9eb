"""What does a Husky motor-current sample stand for: the rate of turn at its stamp, the mean over
its reporting period, or a value from some time before? Evidence from the real BorealTC runs
(../shared/data/borealtc), for the profile field `[sensors] current_window` / `current_delay`.

The CSVs cannot answer it from their stamps: both files are on exact grids (`time` = k / 6.5 s
and k / 100 s to 1e-13 s), so the dataset rewrote the stamps and neither header stamps nor
receive times are left to compare (logformats.md, "Time bases"). What is left is the data: for
each pairing (window: instant, the 0.154 s period, 0.3 s; the window's centre shifted by a delay
delay d from -0.4 to +0.4 s, d > 0: the
current stamped after the window's middle) the MCR samples `diagnose --model mcr` uses are paired by
`mcr.samples._rate_at` and the MCR exponential is fitted; the pairing a current sample really
has is the one that leaves the least residual (on one sample set: the samples whose windows stay inside the gyro's span
at every delay). Per terrain: the pooled fit's RMSE and its best
delay; per run (own curve): whether the period mean beats the instant rate at d = 0 and where the
run's best delay lies, counted over runs (a sign test says whether a delay is consistent).
Run: python benchmarks/mcr_current_pairing.py [TERRAIN ...]   (default all five)
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DATA = Path(os.environ.get("TERRAINCTL_SHARED", ROOT.parent / "shared")) / "data" / "borealtc"
TERRAINS = ("SANDY_LOAM", "ASPHALT", "FLOORING", "SNOW", "ICE")
PERIOD = 1.0 / 6.5
WINDOWS = (("instant", "instant"), ("period", "period"), ("0.3 s", 0.3))
DELAYS = np.round(np.arange(-0.40, 0.401, 0.02), 2)


def _runs(terrain: str) -> list[tuple[str, object, np.ndarray, np.ndarray]]:
    """(run, gyro channel, current stamps, mean current of the sides) of each usable run."""
    from terrainctl.errors import NotEnoughDataError
    from terrainctl.io import load_runs
    from terrainctl.log import Channel
    from terrainctl.mcr import mcr_data
    out = []
    for log in load_runs(sorted((DATA / terrain).glob("*.csv")), "borealtc-husky"):
        try:
            md = mcr_data(log)
        except NotEnoughDataError:
            continue
        g = md.samples.groupby("t")["current"].mean()
        gyro = Channel("omega", "rad/s", md.segmentation.t, md.segmentation.rate, "")
        tc = g.index.to_numpy()
        # one sample set for every pairing: each window of every delay inside the gyro's span
        # (a delay that pushed the first samples out, the start-up ones, would score better)
        keep = (tc - DELAYS.max() - 0.3 >= gyro.t[0]) & (tc - DELAYS.min() + 0.3 <= gyro.t[-1])
        out.append((log.run, gyro, tc[keep], g.to_numpy()[keep]))
    return out


def _rmse(runs, window, delay: float, pooled: bool = True) -> float | list[float]:
    from terrainctl.log import Pairing
    from terrainctl.mcr.fit import fit_mcr_exponential
    from terrainctl.mcr.samples import _rate_at
    pairs = [(_rate_at(gyro, tc, Pairing(window, delay)), y) for _, gyro, tc, y in runs]
    if pooled:
        w, y = (np.concatenate(a) for a in zip(*pairs))
        return fit_mcr_exponential(w, y).rmse
    return [fit_mcr_exponential(w, y).rmse for w, y in pairs]


KS = np.exp(np.linspace(np.log(0.01), np.log(3.0), 120))   # rad/s, the search grid of K_w


def _grid_rmse(e_of_k, y: np.ndarray) -> float:
    """Least RMSE of y = i0 + I_max (1 - E(K)) over the K grid, i0 and I_max >= 0 linear."""
    best = math.inf
    for k in KS:
        e = e_of_k(k)
        a = np.column_stack((np.ones_like(e), 1.0 - e))
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
        if coef[1] < 0:
            coef = np.array([float(np.mean(y)), 0.0])
        best = min(best, float(np.sqrt(np.mean((y - a @ coef) ** 2))))
    return best


def _model_rmses(runs, nodes: int = 16) -> dict[str, float]:
    """RMSE of each model of the sample (model_lines) fitted to ``runs`` pooled."""
    w_inst, w_nodes, w_mean, ys = [], [], [], []
    u = (np.arange(nodes) + 0.5) / nodes - 0.5          # midpoint rule across the window
    for _, gyro, tc, y in runs:
        signed = np.interp(tc[:, None] + PERIOD * u[None, :], gyro.t, gyro.v)
        w_nodes.append(np.abs(signed))
        w_inst.append(np.abs(np.interp(tc, gyro.t, gyro.v)))
        w_mean.append(np.abs(signed.mean(axis=1)))
        ys.append(y)
    wi, wn, wm, y = (np.concatenate(a) for a in (w_inst, w_nodes, w_mean, ys))
    return {"curve at the stamp": _grid_rmse(lambda k: np.exp(-wi / k), y),
            "curve averaged over the period": _grid_rmse(lambda k: np.exp(-wn / k).mean(axis=1), y),
            "curve of the period's mean rate": _grid_rmse(lambda k: np.exp(-wm / k), y)}


def model_lines(runs) -> list[str]:
    """Which model of the sample fits: the curve at the stamp (instant), the curve averaged over
    the period centred on the stamp (what a current averaged by the drive over its period is),
    or the curve of the period's mean rate (the pairing `period` fits). Unlike the window's
    length in the pairing, this asks what the current is without smoothing the gyro's noise
    differently: all three read the same gyro interpolant."""
    fits = _model_rmses(runs)
    lines = [f"  model {name:<32} RMSE {r:.3f} A" for name, r in fits.items()]
    per = [_model_rmses([r]) for r in runs]
    avg = sum(p["curve averaged over the period"] < p["curve at the stamp"] for p in per)
    lines.append(f"  per run: the curve averaged over the period beats the curve at the stamp in "
                 f"{avg}/{len(per)} (sign test p {_sign_p(avg, len(per)):.2f})")
    return lines


def _sign_p(k: int, n: int) -> float:
    """Two-sided binomial sign-test p of k successes in n at 1/2."""
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, j) for j in range(min(k, n - k) + 1)) / 2 ** n
    return min(1.0, 2.0 * tail)


def terrain_lines(terrain: str) -> list[str]:
    runs = _runs(terrain)
    lines = [f"{terrain}: {len(runs)} runs, {sum(r[2].size for r in runs)} current samples"]
    for label, window in WINDOWS:
        grid = [_rmse(runs, window, float(d)) for d in DELAYS]
        k = int(np.argmin(grid))
        lines.append(f"  pooled {label:<8} d=0: RMSE {grid[int(np.argmin(abs(DELAYS)))]:.3f} A; "
                     f"best d {DELAYS[k]:+.2f} s: {grid[k]:.3f} A")
    lines.extend(model_lines(runs))
    inst = _rmse(runs, "instant", 0.0, pooled=False)
    per = _rmse(runs, "period", 0.0, pooled=False)
    wins = sum(p < i for p, i in zip(per, inst))
    lines.append(f"  per run, d=0: the period mean beats the instant rate in {wins}/{len(runs)} "
                 f"(sign test p {_sign_p(wins, len(runs)):.2f}); median RMSE change "
                 f"{np.median(np.subtract(per, inst)):+.3f} A")
    best = []
    for r in runs:
        grid = [_rmse([r], "period", float(d)) for d in DELAYS]
        best.append(float(DELAYS[int(np.argmin(grid))]))
    late = sum(b > 0 for b in best)
    lines.append(f"  per run, period window: best delay median {np.median(best):+.2f} s "
                 f"(range {min(best):+.2f} to {max(best):+.2f}); {late} of {len(best)} put the "
                 f"window before the stamp (sign test p {_sign_p(late, len(best)):.2f})")
    return lines


def main(argv: list[str]) -> int:
    if not DATA.is_dir():
        print(f"no BorealTC data at {DATA}", file=sys.stderr)
        return 2
    for terrain in argv or TERRAINS:
        print("\n".join(terrain_lines(terrain)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
