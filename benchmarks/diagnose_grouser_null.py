"""Is a grouser candidate's held-out gain on a log beyond what speed-sensor noise alone gives
on that log? (docs/diagnose.md, "Grouser and the slip errors (stop 23)".)

For replicates of benchmarks/diagnose_rates.py (``SEED:REPLICATE:NULLS:EFFECTS[:ONLY]``, the
plan that run used, ``speeds`` campaign) it prints the grouser candidate's held-out gain on
the log and two null distributions of that gain (the grouser screened alone, fitted and
cross-validated whatever its score test):
- ``boot``: a parametric bootstrap from diagnose's own fitted base: the base prediction at the
  logged slip as the truth, the logged speeds as the true speeds, and AR(1) noise on z, T, DP,
  w and V of the simulator's true sd and rho (an oracle: the most a per-log bootstrap could
  know; a real log would have to estimate them);
- ``redraw``: the true data-generating process: the same drawn case simulated again with new
  noise seeds (what the bootstrap tries to reproduce).
One JSON line per replicate to OUT.
Run: nice -n 10 python benchmarks/diagnose_grouser_null.py OUT B SPEC [SPEC...]
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def replicate(spec: str):
    """(case, log, planted) of one replicate of diagnose_rates.py's plan."""
    from tests.diagnose.independent_wheel import (
        EFFECTS,
        draw_case,
        simulate_case,
        with_design,
    )
    seed, k, n_null, n_eff, *rest = spec.split(":")
    only = tuple(rest[0].split(",")) if rest else EFFECTS
    plan = [(0.0, "none")] * int(n_null) + [(0.10, e) for e in only for _ in range(int(n_eff))]
    rng = np.random.default_rng([int(seed), int(k)])
    case = with_design(draw_case(rng), "speeds")
    size, planted = plan[int(k)]
    log, _ = simulate_case(case, seed=int(rng.integers(2**31)), effect_size=size, duration=10.0,
                           effect=planted if size > 0 else "bulldozing")
    return case, log, planted


def grouser_gain(log) -> float:
    """The grouser candidate's held-out gain, screened alone against the base of ``log``."""
    from terrainctl.diagnose.adapters import SoilAdapter
    from terrainctl.diagnose.effects import builtin_registry
    from terrainctl.diagnose.engine import build_state, output_weights, screen
    from terrainctl.diagnose.terms import rescale
    from terrainctl.threads import single_thread
    ad = SoilAdapter()
    ds = ad.dataset([log])
    ad = ad.bound(ds)
    eff = rescale(builtin_registry().get("soil", "grouser"), ds)
    with single_thread():
        w, first = output_weights(ad, ds)
        st = build_state(ad, ds, [], w, first.x)
        c = screen(ad, ds, st, [eff], folds_for_all=True).candidates[0]
    return float(c.heldout_gain) if math.isfinite(c.heldout_gain) else float("nan")


def bootstrap_log(case, res, rng: np.random.Generator):
    """A log made from diagnose's fitted base (the prediction at the logged slip) with oracle
    AR(1) noise of the simulator's sd and rho on the outputs and the speed sensors."""
    from terrainctl.log import Log
    from tests.diagnose.independent_wheel import NOISE_SD, _ar1
    f, pred = res.dataset.frame, res.selection.base.pred
    t, runs = f["t"].to_numpy(float), f["run"].to_numpy()
    clean = {"normal_load": f["W"].to_numpy(float), "wheel_omega": f["omega"].to_numpy(float),
             "carriage_speed": f["V"].to_numpy(float), "sinkage": pred["z"],
             "wheel_torque": pred["T"], "drawbar_pull": pred["DP"]}
    log = Log(channels={}, format="simulated", paths=[], meta={})
    for name, v in clean.items():
        e = np.zeros(v.size)
        if name != "normal_load":     # the logged load already carries its noise once
            for lab in dict.fromkeys(runs):
                m = runs == lab
                e[m] = _ar1(rng, int(m.sum()), NOISE_SD[name] * case.noise, case.rho)
        log.add(name, t, v + e)
    log.add("motor_temperature", t, f["motor_temperature"].to_numpy(float))
    log.add("run", t, runs.astype(object))
    log.meta["geometry"] = {"wheel_radius": case.radius, "wheel_width": case.width}
    log.run = "bootstrap"
    return log


def main() -> None:
    from terrainctl.diagnose import diagnose
    from tests.diagnose.independent_wheel import simulate_case
    out, B = Path(sys.argv[1]), int(sys.argv[2])
    with out.open("a") as fh:
        for spec in sys.argv[3:]:
            case, log, planted = replicate(spec)
            t0 = time.process_time()
            res = diagnose([log], "soil", max_steps=1)
            g = next(c for c in res.candidates if c.name == "grouser")
            t1 = time.process_time()
            rng = np.random.default_rng([int(spec.split(":")[0]), int(spec.split(":")[1]), 99])
            boot = [grouser_gain(bootstrap_log(case, res, rng)) for _ in range(B)]
            t2 = time.process_time()
            redraw = [grouser_gain(simulate_case(case, seed=10_000 + b, duration=10.0)[0]) for b in range(B)]
            row = {"spec": spec, "planted": planted, "verdict": res.verdict, "effect": res.effect,
                   "rho": case.rho, "noise": case.noise, "gain": g.heldout_gain, "p_adj": g.p_adj,
                   "folds": f"{g.folds_improved_active}/{g.folds_active}", "boot": boot,
                   "redraw": redraw, "cpu_diagnose": t1 - t0, "cpu_boot": t2 - t1}
            fh.write(json.dumps(row) + "\n")
            fh.flush()
            fmt = lambda v: " ".join(f"{100 * x:.1f}" for x in sorted(v))
            print(f"{spec} planted {planted} -> {res.effect or res.verdict}: rho {case.rho:.2f}, "
                  f"gain {100 * g.heldout_gain:.1f} % ({row['folds']} folds)\n  boot   {fmt(boot)}\n"
                  f"  redraw {fmt(redraw)}\n  CPU {t1 - t0:.1f} s diagnose, {t2 - t1:.1f} s for B = {B}",
                  flush=True)


if __name__ == "__main__":
    main()
