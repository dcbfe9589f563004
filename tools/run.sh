#!/usr/bin/env bash
# The README's run command (make run): a live 4-poster session, then the default Monte Carlo campaign.
#   1. rig + suspension + recorder as three processes over Fast DDS (loopback only), heave step test,
#      recorded to out/session/step.bag (rosbag2 MCAP);
#   2. the paper's Table 3 campaign (config/campaigns/paper_table3.yaml, N from $N or the YAML)
#      through the batch engine -> one bag per sample -> metrics -> PCC tables, figures, HTML report.
# Expects tools/env.sh to be sourced (make run does it).
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
OUT="${OUT:-out}"
stamp=$(date +%Y%m%d_%H%M%S)
mkdir -p "$OUT"
echo "== 1/2 live 4-poster session: heave step test (rig + suspension + recorder)"
rm -rf "$OUT/session/step_$stamp"
install/rig_sim/lib/rig_sim/session --test config/tests/step.yaml --output "$OUT/session/step_$stamp"
echo "== 2/2 Monte Carlo campaign of the paper's Table 3 parameters -> PCC sensitivity report"
python -m analysis all config/campaigns/paper_table3.yaml -o "$OUT/campaign" ${N:+--n "$N"}
