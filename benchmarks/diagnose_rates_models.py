"""False-alarm and recovery rates of `diagnose --model mcr` and `--model drawbar` on the
INDEPENDENT simulators (tests/diagnose/independent_mcr.py: skid-steer friction model;
tests/diagnose/independent_drawbar.py: triangular-stress wheel), drawn from their families.
Each replicate draws one case and diagnoses it once with nothing hidden and once per built-in
effect planted at 10 % of the primary output (current / the DP the form does not predict).
``--amplitude-kw X`` (mcr) sets the manoeuvre's rate amplitude to X K_w, the design question for
viscous (benchmarks/diagnose_power_mcr.py); its rows are labelled ``mcr@XK_w``.
``--model drawbar-wr`` runs nulls only on the full Wong–Reece wheel (independent_wheel.py),
where the drawbar form's own approximation error is all there is to find.

One JSON line per diagnosis, appended and flushed (an interrupted run resumes: replicates
already in the file are skipped); a summary with Wilson 95 % intervals at the end, or
python benchmarks/diagnose_rates_models.py --summary FILE.

Run: nice -n 10 python benchmarks/diagnose_rates_models.py OUT.jsonl --model mcr --replicates 200
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
EFFECT_SIZE = 0.10


def _rate(k: int, n: int) -> str:
    from terrainctl.diagnose.selftest import wilson
    lo, hi = wilson(k, n)
    return f"{k}/{n} = {100 * k / max(n, 1):.1f} % [95 % {100 * lo:.1f}, {100 * hi:.1f}]"


def summary(rows: list[dict]) -> str:
    out = []
    for model in sorted({r["model"] for r in rows}):
        mine = [r for r in rows if r["model"] == model]
        nulls = [r for r in mine if r["effect"] is None]
        fa = sum(r["verdict"] != "no-missing-effect" for r in nulls)
        named = sorted({str(r["named"]) for r in nulls if r["verdict"] != "no-missing-effect"})
        out.append(f"{model}: null false alarms {_rate(fa, len(nulls))} (target <= 5 %)"
                   + (f"; named {', '.join(named)}" if named else ""))
        for eff in sorted({r["effect"] for r in mine if r["effect"]}):
            got = [r for r in mine if r["effect"] == eff]
            rec = [r for r in got if r["verdict"] == "missing-effect"]
            right = sum(r["named"] == eff for r in rec)
            wrong = sorted({str(r["named"]) for r in rec if r["named"] != eff})
            out.append(f"  {eff:<19} recovered {_rate(len(rec), len(got))} (>= 90 %); named right "
                       f"{_rate(right, len(rec))} (>= 95 %)" + (f"; else {', '.join(wrong)}" if wrong else ""))
        secs = [r["seconds"] for r in mine]
        out.append(f"  {len(mine)} diagnoses, median {np.median(secs):.2f} CPU s each")
    return "\n".join(out)


def _cases(model: str, k: int, seed: int, amplitude_kw: float | None = None):
    """(effect, log list, truth) of replicate k: the null first, then each planted effect."""
    rng = np.random.default_rng([seed, k])
    if model == "mcr":
        from dataclasses import replace

        from tests.diagnose.independent_mcr import EFFECTS, draw_case, simulate_case
        case, s = draw_case(rng), int(rng.integers(2**31))
        if amplitude_kw is not None:
            case = replace(case, amplitude=amplitude_kw * case.k_w)
        for eff in (None, *EFFECTS):
            logs, truth = simulate_case(case, seed=s, effect=eff, effect_size=EFFECT_SIZE if eff else 0.0)
            yield eff, logs, {"value": truth["value"], "i_max": truth["i_max"], "k": truth["k"],
                              "manoeuvre": case.manoeuvre, "rho": case.rho}
    elif model == "drawbar":
        from tests.diagnose.independent_drawbar import EFFECTS, draw_case, simulate_case
        case, s = draw_case(rng), int(rng.integers(2**31))
        for eff in (None, *EFFECTS):
            log, truth = simulate_case(case, seed=s, effect=eff, effect_size=EFFECT_SIZE if eff else 0.0)
            yield eff, [log], {"value": truth["value"], "n": case.n, "c": case.c, "rho": case.rho}
    else:
        from tests.diagnose.independent_wheel import draw_case, simulate_case
        case = draw_case(rng)
        log, _ = simulate_case(case, seed=int(rng.integers(2**31)), duration=10.0)
        yield None, [log], {"n": case.n, "c": case.c, "rho": case.rho}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", type=Path)
    ap.add_argument("--model", choices=("mcr", "drawbar", "drawbar-wr"), default="mcr")
    ap.add_argument("--replicates", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--summary", type=Path)
    ap.add_argument("--amplitude-kw", type=float, default=None, help="mcr: rate amplitude in K_w")
    a = ap.parse_args()
    if a.summary:
        print(summary([json.loads(x) for x in a.summary.read_text().splitlines() if x]))
        return
    from terrainctl.diagnose import diagnose
    done = set()
    if a.out.exists():
        done = {(r["model"], r["replicate"]) for r in map(json.loads, a.out.read_text().splitlines()) if r}
    diag_model = "mcr" if a.model == "mcr" else "drawbar"
    label = a.model + (f"@{a.amplitude_kw:g}K_w" if a.model == "mcr" and a.amplitude_kw else "")
    with a.out.open("a") as fh:
        for k in range(a.replicates):
            if (label, k) in done:
                continue
            rows = []
            for eff, logs, info in _cases(a.model, k, a.seed, a.amplitude_kw):
                t0 = time.process_time()
                res = diagnose(logs, diag_model, max_steps=1)
                rows.append({"model": label, "replicate": k, "effect": eff, "verdict": res.verdict,
                             "named": res.effect, "seconds": time.process_time() - t0,
                             "baseline": res.baseline["params"], **info})
            fh.write("".join(json.dumps(r) + "\n" for r in rows))   # a replicate is written whole
            fh.flush()
    print(summary([json.loads(x) for x in a.out.read_text().splitlines() if x]))


if __name__ == "__main__":
    main()
