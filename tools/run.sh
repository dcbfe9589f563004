#!/usr/bin/env bash
# The README's run command (make run): a live 4-poster session, then the default Monte Carlo campaign.
#   1. rig + suspension + recorder as three processes over Fast DDS (loopback only), heave step test,
#      recorded to out/session/step_<date> (rosbag2 MCAP), then its one-page summary (analysis.summary);
#   2. the paper's Table 3 campaign (config/campaigns/paper_table3.yaml, N from $N or the YAML)
#      through the batch engine -> one bag per sample -> metrics -> PCC tables, figures, HTML report
#      (linking the live test's summary).
# Ends by printing the paths of the campaign report and of the live test's summary.
# Expects tools/env.sh to be sourced (make run does it).
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
OUT="${OUT:-out}"
stamp=$(date +%Y%m%d_%H%M%S)
mkdir -p "$OUT"
bag="$OUT/session/step_$stamp"
summary="${bag}_summary/summary.html"
echo "== 1/2 live 4-poster session: heave step test (rig + suspension + recorder), then its summary"
rm -rf "$bag"
install/rig_sim/lib/rig_sim/session --test config/tests/step.yaml --output "$bag"
echo "== 2/2 Monte Carlo campaign of the paper's Table 3 parameters -> PCC sensitivity report"
python -m analysis all config/campaigns/paper_table3.yaml -o "$OUT/campaign" ${N:+--n "$N"} \
  $([ -f "$summary" ] && echo --link-summary "$summary")
echo
echo "campaign report:   $OUT/campaign/report/report.html"
if [ -f "$summary" ]; then
  echo "live test summary: $summary"
else
  echo "live test summary: not written (see the session output above)"
fi
