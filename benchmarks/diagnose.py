"""Speed of `diagnose`: one full screening of every registry candidate on ~10k samples.

Goal (issue 11): with n free (the soil baseline is the fit --model soil estimator, all seven
parameters free) the soil diagnosis of 10k testbed samples takes < 5 s of one core. CPU seconds
are printed next to wall seconds: on the shared machine the wall time says more about the
neighbours. Prints the figures; not a timed test.
Run: /work/venv/bin/python benchmarks/diagnose.py [--bootstrap B]
     /work/venv/bin/python benchmarks/diagnose.py --terms   (term proposal only)
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np


def main() -> None:
    from terrainctl.diagnose import diagnose
    from terrainctl.diagnose.selftest import robot_logs
    from terrainctl.simulate.testbed import simulate_testbed

    B = int(sys.argv[sys.argv.index("--bootstrap") + 1]) if "--bootstrap" in sys.argv else 0
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    # soil: 8 runs x 125 s at 10 Hz = 10 000 samples, each sample 3 outputs (z, T, DP)
    log, _ = simulate_testbed(seed=1, effects=[("bulldozing", {})], duration=125.0)
    from terrainctl.diagnose.adapters import SoilAdapter
    from terrainctl.diagnose.effects import builtin_registry
    from terrainctl.diagnose.engine import forward_select
    ad = SoilAdapter()
    t0, c0 = time.perf_counter(), time.process_time()
    ds = ad.dataset([log])
    print(f"soil: dataset and its baseline estimate (fit --model soil, n free) on {ds.n} samples: "
          f"{time.perf_counter() - t0:.1f} s, {time.process_time() - c0:.1f} s CPU")
    # CPU seconds too: on a shared machine the wall time says more about the neighbours.
    t0, c0 = time.perf_counter(), time.process_time()
    forward_select(ad, ds, builtin_registry().for_model("soil"), max_steps=1)
    print(f"soil: base fit + screening of all 6 candidates on {ds.n} samples: "
          f"{time.perf_counter() - t0:.1f} s, {time.process_time() - c0:.1f} s CPU")
    t0, c0 = time.perf_counter(), time.process_time()
    res = diagnose([log], "soil", max_steps=1, bootstrap=B)
    dt = time.perf_counter() - t0
    dc = time.process_time() - c0
    n_c = sum(c.test_kind != "not-testable" for c in res.candidates)
    n_f = sum(c.folds_computed and c.test_kind != "not-testable" for c in res.candidates)
    print(f"soil: {res.data['n_samples']} samples x {len(res.data['outputs'])} outputs, "
          f"{n_c} candidates screened (score test; the {n_f} with p < 0.05 fitted, "
          f"leave-one-run-out, BIC), black box, views: "
          f"{dt:.1f} s, {dc:.1f} s CPU (goal < 5 s CPU) -> {res.verdict} {res.effect}"
          + (f" (bootstrap B={B})" if B else ""))
    # mcr: 6 VFR runs, ~6000 increasing-rate samples; repeat twice for ~12k
    logs = robot_logs(1, effects=[("speed-dependence", {})]) + robot_logs(2, effects=[("speed-dependence", {})])
    t0 = time.perf_counter()
    res = diagnose(logs, "mcr", max_steps=1, bootstrap=B)
    dt = time.perf_counter() - t0
    print(f"mcr: {res.data['n_samples']} samples, {len(res.candidates)} candidates: {dt:.1f} s "
          f"-> {res.verdict} {res.effect}")
    log, _ = simulate_testbed(seed=2, duration=125.0)
    t0 = time.perf_counter()
    res = diagnose([log], "drawbar", max_steps=1)
    print(f"drawbar: {res.data['n_samples']} samples: {time.perf_counter() - t0:.1f} s")
    _ = np


def term_proposal() -> None:
    """Term proposal on 10 000 testbed samples with an off-registry battery sag (goal < 10 s on
    one core): the library pre-screen, the engine's screen of the finalists, the joint refit."""
    from terrainctl.diagnose.adapters import SoilAdapter
    from terrainctl.diagnose.effects import builtin_registry
    from terrainctl.diagnose.engine import forward_select
    from terrainctl.diagnose.terms import propose_terms
    from terrainctl.simulate.testbed import simulate_testbed

    log, _ = simulate_testbed(seed=1, effects=[("battery-sag", {})], duration=125.0)
    ad = SoilAdapter()
    ds = ad.dataset([log])
    sel = forward_select(ad, ds, builtin_registry().for_model("soil"), max_steps=1)
    t0, c0 = time.perf_counter(), time.process_time()
    prop = propose_terms(ad, ds, sel.final, unit="N")
    n_screened = sum(1 for s in prop.steps for r in s if np.isfinite(r["heldout_gain"]))
    print(f"soil: term proposal on {ds.n} samples ({prop.library_size} library terms "
          f"score-tested per step, {len(prop.steps)} step(s), {n_screened} fitted and "
          f"cross-validated by the screen): "
          f"{time.perf_counter() - t0:.1f} s, {time.process_time() - c0:.1f} s CPU (goal < 10 s) "
          f"-> {'; '.join(t.expression for t in prop.terms) or 'nothing'}")
    from terrainctl.diagnose import diagnose
    t0, c0 = time.perf_counter(), time.process_time()
    res = diagnose([log], "soil", max_steps=1, propose=True)
    print(f"soil: diagnose --propose on {res.data['n_samples']} samples (screen, black box, views, "
          f"proposal): {time.perf_counter() - t0:.1f} s, {time.process_time() - c0:.1f} s CPU "
          f"-> {res.verdict}, {len(res.proposal.terms)} term(s)")


if __name__ == "__main__":
    if "--terms" in sys.argv:
        term_proposal()
    else:
        main()
