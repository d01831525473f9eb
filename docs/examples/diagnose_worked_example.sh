#!/usr/bin/env bash
# Regenerate every output and figure shown in docs/diagnose.md.
#
#   docs/examples/diagnose_worked_example.sh [OUT_DIR] [--update-docs]
#
# Run from anywhere inside the repository. Deterministic: the shipped sample logs plus simulated
# logs with fixed seeds, so the printed numbers and the figures come out the same every time.
# Writes OUT_DIR (default: diagnose_example/) with one .txt (human output) or .json per step and
# a folder of figures per diagnosed step; --update-docs also copies the figures the page shows to
# docs/img/diagnose_*.png. About 5 minutes on 2 cores.
set -euo pipefail

cd "$(dirname "$0")/../.."
OUT=diagnose_example
UPDATE_DOCS=0
for arg in "$@"; do
  case "$arg" in
    --update-docs) UPDATE_DOCS=1 ;;
    -*) echo "unknown option $arg" >&2; exit 2 ;;
    *) OUT=$arg ;;
  esac
done
TERRAINCTL=${TERRAINCTL:-terrainctl}
PYTHON=${PYTHON:-python3}   # the interpreter terrainctl is installed in
export MPLBACKEND=Agg
mkdir -p "$OUT"

run() {  # run NAME ARGS...: print the command, keep its stdout in OUT/NAME
  local name=$1; shift
  echo "\$ terrainctl $*" >&2
  "$TERRAINCTL" "$@" > "$OUT/$name"
}

# The effect registry (the page's table comes from the JSON)
run effects.txt effects
run effects.json effects --json

# 1. Worked example: hidden bulldozing in a testbed log, diagnosed with the soil model
BULL=sample_logs/testbed_bulldozing.csv
run step1_diagnose.txt diagnose "$BULL" --model soil --plot "$OUT/step1"
run step1_diagnose.json diagnose "$BULL" --model soil --json
# every forward-selection step from the JSON (the human table shows each candidate's last one)
"$PYTHON" -c 'import json, sys
for k, step in enumerate(json.load(sys.stdin)["steps"]):
    for c in step:
        why = "ACCEPTED" if c["accepted"] else ("passes" if c["passes_gates"] else c["reason"].split("; ")[0])
        print("step %d  %-19s gain %+5.1f %%  p_adj %-8.2g dBIC %7.1f  %s" % (k + 1, c["name"], 100 * c["heldout_gain"], c["p_adj"], c["delta_bic"], why))' \
  < "$OUT/step1_diagnose.json" > "$OUT/steps.txt"
run step2_with_bulldozing.txt diagnose "$BULL" --model soil --with bulldozing --plot "$OUT/step2"

# 2. Nothing missing: dry sand, no hidden effect
run dry_sand.txt diagnose sample_logs/testbed_dry_sand.csv --model soil

# 3. MCR model: six VFR runs on grass at different speeds, speed-dependent turning current
mkdir -p "$OUT/vfr"
seed=1
for v in 0.1 0.15 0.2 0.25 0.3 0.4; do
  "$TERRAINCTL" simulate vfr --speed "$v" --effect speed-dependence --seed "$seed" \
    -o "$OUT/vfr/vfr_$v.csv" 2>/dev/null
  seed=$((seed + 1))
done
run mcr_diagnose.txt diagnose "$OUT"/vfr/vfr_*.csv --model mcr --plot "$OUT/mcr"
run mcr_diagnose.json diagnose "$OUT"/vfr/vfr_*.csv --model mcr --json
run mcr_with_speed.txt diagnose "$OUT"/vfr/vfr_*.csv --model mcr --with speed-dependence

# 4. An effect outside the registry (battery sag) and a user effects file for it.
#    The battery-sag logs come from the self-test's scenario (no simulate option makes them).
mkdir -p "$OUT/battery"
"$PYTHON" - "$OUT/battery" <<'PY'
import sys
from terrainctl.diagnose.selftest import battery_sag_logs
from terrainctl.io import write_log
for k, log in enumerate(battery_sag_logs(1)):
    write_log(log, f"{sys.argv[1]}/battery_{k + 1:02d}.csv", "csv")
PY
EFF=docs/examples/battery_sag_effect.py
run battery_diagnose.txt diagnose "$OUT"/battery/battery_*.csv --model mcr
run battery_effects.txt effects --model mcr --effects-file "$EFF"
run battery_with_file.txt diagnose "$OUT"/battery/battery_*.csv --model mcr --effects-file "$EFF"
run battery_with_sag.txt diagnose "$OUT"/battery/battery_*.csv --model mcr --effects-file "$EFF" --with battery-sag

# 5. Effects as expressions: term proposal, --with-term, a TOML effects file (off-registry
#    battery sag of the drawbar pull, proportional to the load)
TB="$OUT/battery_tb.csv"
"$TERRAINCTL" simulate testbed --soil sandy_loam --duration 15 --effect battery-sag --seed 7 \
  -o "$TB" 2>/dev/null
run terms_diagnose.txt diagnose "$TB" --model soil
run terms_propose.txt diagnose "$TB" --model soil --propose
run terms_propose.json diagnose "$TB" --model soil --propose --json
run terms_with_proposed.txt diagnose "$TB" --model soil --with-term 'DP += a1*(smooth(battery_voltage) - 23.93)*W'
run terms_with_true.txt diagnose "$TB" --model soil --with-term 'DP -= a*(battery_voltage - 24)*W'
run terms_effects.txt effects --model soil --effects-file docs/examples/battery_sag_terms.toml
for bad in 'DP -= a*(battery_voltage - 24)*W + __import__("os")' 'DP -= a*(batery_voltage - 24)*W'; do
  echo "\$ terrainctl diagnose $TB --with-term '$bad'" >&2
  "$TERRAINCTL" diagnose "$TB" --with-term "$bad" 2>> "$OUT/terms_errors.txt" && exit 1 || true
done

if [ "$UPDATE_DOCS" = 1 ]; then
  cp "$OUT/step1/overlay.png"            docs/img/diagnose_overlay.png
  cp "$OUT/step1/binned_residuals.png"   docs/img/diagnose_binned_before.png
  cp "$OUT/step1/cross_correlation.png"  docs/img/diagnose_xcorr.png
  cp "$OUT/step1/candidates.png"         docs/img/diagnose_candidates.png
  cp "$OUT/step2/binned_residuals.png"   docs/img/diagnose_binned_after.png
  cp "$OUT/step2/residuals.png"          docs/img/diagnose_residuals_after.png
  cp "$OUT/mcr/binned_residuals.png"     docs/img/diagnose_mcr_binned.png
  echo "copied 7 figures to docs/img/" >&2
fi
echo "outputs in $OUT/" >&2
