#!/usr/bin/env bash
# checks_fail_on_missing.sh SRC WORK TELEMETRY_DIR: every scripted check that reads a value from a run
# fails when that value is missing, null or not a finite number (and passes on a good one: the
# positive control), so that no check passes on data that is not there.
#   sim_check.cmake     a `msvs sim --json` whose final error is null
#   json_field.py       run_restart.sh's truth read from a run JSON without it
#   pose_at_goal.sh     the systemd driver's pose line empty, garbled or NaN
#   run_accepted.py     run_mcap.sh's acceptance of a JSON without a state, in FAULT, or exit 1 unsignalled
#   check_sim.mjs       the telemetry recording's check against a CSV with a blank value
set -uo pipefail
src=$1 work=$2 tel=$3
mkdir -p "$work"
fails=0
expect() {  # expect PASS|FAIL DESCRIPTION -- COMMAND...
  local want=$1 what=$2
  shift 3
  if "$@" >"$work/out.txt" 2>&1; then got=PASS; else got=FAIL; fi
  if [ "$got" = "$want" ]; then
    echo "ok: $what: $got"
  else
    echo "WRONG: $what: $got, expected $want"; sed 's/^/  | /' "$work/out.txt"; fails=$((fails + 1))
  fi
}

# 1. sim_check.cmake, through a stand-in for msvs that writes a given JSON to --json.
fake="$work/fake_msvs.sh"
cat >"$fake" <<'SH'
#!/usr/bin/env bash
out=""; while [ $# -gt 0 ]; do [ "$1" = --json ] && out=$2; shift; done
cat "$FAKE_JSON" >"$out"
SH
chmod +x "$fake"
good='{"scenario":"default","fusion":"lb","converged":true,"iterations":40,"final_translation_error_m":0.0002,
"final_rotation_error_deg":0.01,"final_photometric_rmse":0.001,"fusion_ms_mean":1,"control_ms_mean":1,
"cycle_ms_mean":2,"stop_reason":"photometric floor: the error below its threshold","stop_rule":"photometric floor",
"phase_iterations":{"register":1,"track":10,"dvs":29},"settle_iteration":20,"truth_within_tolerance":true}'
echo "$good" >"$work/good.json"
echo "$good" | sed 's/"final_translation_error_m":0.0002/"final_translation_error_m":null/' >"$work/null.json"
echo "$good" | sed 's/"stop_rule":"photometric floor"/"stop_rule":"iteration cap"/' >"$work/cap.json"
simcheck() { FAKE_JSON=$1 cmake -DEMU= -DEXPECT_RC=0 -DWORKDIR="$work" -DJSON="$work/sim.json" -DMAX_T_MM=1 \
  -DMAX_R_DEG=0.1 "-DARGS=$fake;sim" -P "$src/tests/cli/sim_check.cmake"; }
expect PASS "sim_check, a good JSON" -- simcheck "$work/good.json"
expect FAIL "sim_check, the final error null (NaN)" -- simcheck "$work/null.json"
expect FAIL "sim_check, converged on the iteration cap" -- simcheck "$work/cap.json"

# 2. run_restart.sh's truth (json_field.py).
echo '{"state":"CONVERGED","truth_translation_error_m":0.002,"truth_rotation_error_deg":0.1}' >"$work/run_ok.json"
echo '{"state":"CONVERGED","truth_rotation_error_deg":0.1}' >"$work/run_not.json"
echo '{"state":"CONVERGED","truth_translation_error_m":null,"truth_rotation_error_deg":0.1}' >"$work/run_null.json"
field="python3 $src/tests/lib/json_field.py"
expect PASS "json_field, the truth there" -- $field "$work/run_ok.json" truth_translation_error_m
expect FAIL "json_field, the truth absent" -- $field "$work/run_not.json" truth_translation_error_m
expect FAIL "json_field, the truth null" -- $field "$work/run_null.json" truth_translation_error_m

# 3. The systemd driver's pose line.
pose="sh $src/tests/systemd/pose_at_goal.sh"
expect PASS "pose_at_goal, at the goal" -- $pose "pose 0.001200 -0.000500 0.001000 0 0 1 0 5 0"
expect FAIL "pose_at_goal, no pose line" -- $pose ""
expect FAIL "pose_at_goal, a bare 'pose'" -- $pose "pose"
expect FAIL "pose_at_goal, NaN" -- $pose "pose nan nan nan"
expect FAIL "pose_at_goal, 2 cm off" -- $pose "pose 0.020000 0.000000 0.000000"

# 4. run_mcap.sh's acceptance.
acc="python3 $src/tests/telemetry/run_accepted.py"
echo '{"state":"SERVOING","signal":"SIGTERM","telemetry":{"record_dropped":0}}' >"$work/term.json"
echo '{"state":"FAULT","signal":"SIGTERM","telemetry":{"record_dropped":0}}' >"$work/fault.json"
echo '{"state":"SERVOING","signal":null,"telemetry":{"record_dropped":0}}' >"$work/nosig.json"
echo '{"signal":"SIGTERM","telemetry":{"record_dropped":0}}' >"$work/nostate.json"
expect PASS "run_accepted, stopped by SIGTERM while servoing" -- $acc "$work/term.json" 1
expect FAIL "run_accepted, FAULT" -- $acc "$work/fault.json" 1
expect FAIL "run_accepted, exit 1 without the signal" -- $acc "$work/nosig.json" 1
expect FAIL "run_accepted, no state" -- $acc "$work/nostate.json" 1
expect FAIL "run_accepted, no JSON" -- $acc "$work/none.json" 1

# 5. check_sim.mjs on telemetry_sim's recording, with its CSV intact and with a value blanked.
if [ -f "$tel/sim.mcap" ] && [ -f "$tel/sim.csv" ]; then
  expect PASS "check_sim, the recording's own CSV" -- node "$src/tests/telemetry/check_sim.mjs" "$tel/sim.mcap" "$tel/sim.csv"
  awk -F, 'BEGIN{OFS=","} NR==1{for(i=1;i<=NF;i++) if($i=="rmse") c=i} NR==3{$c=""} {print}' "$tel/sim.csv" >"$work/blank.csv"
  sed '1s/,rmse,/,rmse_gone,/' "$tel/sim.csv" >"$work/nocol.csv"
  expect FAIL "check_sim, one rmse blank" -- node "$src/tests/telemetry/check_sim.mjs" "$tel/sim.mcap" "$work/blank.csv"
  expect FAIL "check_sim, the rmse column missing (NaN everywhere)" -- node "$src/tests/telemetry/check_sim.mjs" "$tel/sim.mcap" "$work/nocol.csv"
else
  echo "WRONG: no telemetry_sim recording in $tel (the test runs after telemetry_sim)"; fails=$((fails + 1))
fi
[ "$fails" = 0 ] && echo "PASS: every check fails on missing data" || { echo "FAIL: $fails"; exit 1; }
