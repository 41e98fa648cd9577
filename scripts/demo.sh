#!/usr/bin/env bash
# The main job: set up, run the live graph on the simulated plant (recorded and replayed),
# then the discrepancy analysis on the bundled recordings.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
source scripts/env.sh
out=${OUT:-out}
rm -rf "$out/live" "$out/report"
mkdir -p "$out"
echo "== live graph on the simulated plant (ROS_DOMAIN_ID=$ROS_DOMAIN_ID, LOCALHOST) =="
.venv/bin/vss graph --duration 15 --record "$out/live"
echo
echo "== what the simulation gets wrong: vss analyze on the bundled recordings (data/) =="
.venv/bin/vss analyze data/backlash_kvsa200 data/backlash_kvsa400 data/backlash_kvsa800 \
  --wall-stiffness 1000 --json "$out/analysis.json" --report "$out/report"
echo "open $out/report/index.html for the plots"
