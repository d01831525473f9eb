"""Score-test level study: the false-alarm and recovery rates of `diagnose --model mcr` or
`--model drawbar` on the independent simulators with the score-test gate at several levels,
from one run that records every candidate's gate figures (benchmarks/diagnose_rates_drawbar.py
``rescore``: Holm over the recorded raw p, every other gate as it passed; the black box is not
re-run). The models' gates are not changed: the verdicts at other levels are re-scored.

Run: nice -n 10 python benchmarks/diagnose_alpha.py OUT.jsonl --model mcr --replicates 50
Summary: python benchmarks/diagnose_alpha.py OUT.jsonl --summary --alphas 0.05,0.01
(a drawbar file of diagnose_rates_drawbar.py re-scores the same way).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from diagnose_rates_drawbar import rescore, run
from diagnose_rates_models import summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--model", choices=("mcr", "drawbar"), default="mcr")
    ap.add_argument("--replicates", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--summary", action="store_true", help="only summarise OUT.jsonl")
    ap.add_argument("--alphas", default="0.05,0.01", help="comma-separated score-test levels")
    a = ap.parse_args()
    if not a.summary:
        run(a.out, a.model, a.replicates, a.seed)
    rows = [json.loads(x) for x in a.out.read_text().splitlines() if x]
    for alpha in (float(x) for x in a.alphas.split(",")):
        print(f"score-test level {alpha:g}:")
        print(summary(rescore(rows, alpha)))


if __name__ == "__main__":
    main()
