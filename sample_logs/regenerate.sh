#!/usr/bin/env bash
# Regenerates every sample log in this folder from the simulator (deterministic: same seeds,
# same bytes). Run from anywhere: sample_logs/regenerate.sh
set -euo pipefail
cd "$(dirname "$0")"
T="${TERRAINCTL:-terrainctl}"
rm -rf vfr_grass.csv* vfr_sand.mcap* fsp_gravel.bag* spiral_pavement.mcap* testbed_*.csv* \
       testbed_clay_ros2* vibration_*
"$T" simulate vfr      -t grass    --seed 1 -f csv       -o vfr_grass.csv
"$T" simulate vfr      -t sand     --seed 2 -f mcap      -o vfr_sand.mcap
"$T" simulate fsp      -t gravel   --seed 3 -f bag       -o fsp_gravel.bag --rate 25
"$T" simulate spiral   -t pavement --seed 4 -f mcap-json -o spiral_pavement.mcap --rate 20
"$T" simulate testbed  --soil dry_sand   --seed 5 -f csv -o testbed_dry_sand.csv
"$T" simulate testbed  --soil sandy_loam --seed 6 -f csv -o testbed_bulldozing.csv -e bulldozing
"$T" simulate testbed  --soil clayey_soil --seed 7 -f ros2 -o testbed_clay_ros2 -w 30 -w 80 --duration 20
"$T" simulate vibration -t sand,gravel,grass,asphalt --duration 40 --seed 8 -f mcap -o vibration_mixed.mcap
"$T" simulate vibration --left asphalt --right grass --duration 20 --seed 9 -f csv -o vibration_split.csv
