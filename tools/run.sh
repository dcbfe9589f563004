#!/usr/bin/env bash
# The README's run command (make run): a live 4-poster session, then the default Monte Carlo campaign.
#   1. rig + suspension + recorder as three processes over Fast DDS (loopback only), heave step test,
#      recorded to out/session/step_<date> (rosbag2 MCAP), then its one-page summary (analysis.summary);
#   2. the paper's Table 3 campaign (config/campaigns/paper_table3.yaml, N from $N or the YAML)
#      through the batch engine -> one bag per sample -> metrics -> PCC tables, figures, HTML report
#      (linking the live test's summary).
# Each stage's full output goes to out/logs/run_<date>/ (the tables to the report's tables/ folder); the terminal
# gets the stages' progress (a line at least every 10 s) and ends with a short result block naming both pages.
# ARGS="--verbose" (make run ARGS=--verbose) also prints the ranking tables.
# Expects tools/env.sh to be sourced (make run does it).
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
VERBOSE=""
for a in "$@"; do
  case "$a" in
    --verbose|-v) VERBOSE="--verbose" ;;
    *) echo "run.sh: unknown option $a (allowed: --verbose)" >&2; exit 2 ;;
  esac
done
OUT="${OUT:-out}"
stamp=$(date +%Y%m%d_%H%M%S)
logs="$OUT/logs/run_$stamp"
mkdir -p "$OUT" "$logs"
bag="$OUT/session/step_$stamp"
summary="${bag}_summary/summary.html"
t_run=$(date +%s)

# run "$@" with its output in the log $1 and on the terminal; a line every 10 s while it is quiet
staged() {  # $1 log file, $2 label, $3.. command
  local log="$1" label="$2" t0
  shift 2
  t0=$(date +%s)
  ( while sleep 10 </dev/null >/dev/null 2>&1; do
      echo "   ... $label: $(( $(date +%s) - t0 )) s"
    done ) &
  local tick=$!
  set +e
  "$@" 2>&1 | tee "$log"
  local rc=${PIPESTATUS[0]}
  set -e
  kill "$tick" 2>/dev/null || true
  wait "$tick" 2>/dev/null || true
  return $rc
}

echo "== 1/2 live 4-poster session: heave step test (rig + suspension + recorder), then its summary"
rm -rf "$bag"
t1=$(date +%s)
session_rc=0
staged "$logs/session.txt" "live session" install/rig_sim/lib/rig_sim/session --test config/tests/step.yaml \
  --output "$bag" || session_rc=$?
t_session=$(( $(date +%s) - t1 ))

echo "== 2/2 Monte Carlo campaign of the paper's Table 3 parameters -> PCC sensitivity report"
t2=$(date +%s)
campaign_rc=0
staged "$logs/campaign.txt" "campaign" python -m analysis all config/campaigns/paper_table3.yaml -o "$OUT/campaign" \
  ${N:+--n "$N"} $VERBOSE $([ -f "$summary" ] && echo --link-summary "$summary") || campaign_rc=$?
t_campaign=$(( $(date +%s) - t2 ))

# ---- the result block (at most 15 lines)
minsec() { printf '%d min %02d s' $(( $1 / 60 )) $(( $1 % 60 )); }
state="not written"; samples="?"
if [ -f "${bag}_summary/summary.json" ]; then
  state=$(grep -m1 -o '"final_state": "[^"]*"' "${bag}_summary/summary.json" | cut -d'"' -f4)
  samples=$(grep -m1 -o '"samples": [0-9]*' "${bag}_summary/summary.json" | tr -dc '0-9')
fi
runs=$(grep -m1 -o '[0-9]* runs in the design x roads; [0-9]* written, [0-9]* already finished, [0-9]* failed' \
  "$logs/campaign.txt" | sed 's/ in the design x roads//' || true)
echo
setup_s=$(cat build/.setup-seconds 2>/dev/null || echo 0)
run_s=$(( $(date +%s) - t_run ))
echo "======== rig_sim make run: $( [ $session_rc -eq 0 ] && [ $campaign_rc -eq 0 ] && echo done || echo 'done with errors' )" \
  "in $(minsec $(( setup_s + run_s ))) (set-up $(minsec "$setup_s") + session and campaign $(minsec "$run_s")) ========"
echo "live session   heave step (5 s): $state, $samples samples, $(minsec "$t_session") (exit $session_rc)"
if [ -f "$summary" ]; then
  echo "  summary      $summary"
else
  echo "  summary      not written (see $logs/session.txt)"
fi
echo "campaign       paper Table 3: ${runs:-see the log}; $(minsec "$t_campaign") (exit $campaign_rc)"
if [ -f "$OUT/campaign/report/report.html" ]; then
  echo "  report       $OUT/campaign/report/report.html"
  echo "  tables       $OUT/campaign/report/tables/ (--verbose prints the rankings)"
else
  echo "  report       not written (see $logs/campaign.txt)"
fi
echo "logs           $logs/ (session.txt, campaign.txt)"
exit $(( session_rc > campaign_rc ? session_rc : campaign_rc ))
