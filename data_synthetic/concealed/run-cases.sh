#!/bin/sh
# The concealed cases of `ct-dic explain`: for each module of the physics catalogue, a recording of
# the model (model.toml) on another packing with that module switched on at a value explain is not
# told, the grains' friction moved until the mean shear stress matches the model's (`ct-dic conceal`),
# rendered with noise; and a negative control whose hidden effect (a wider grading) is outside the
# catalogue. A second control, control_stiffness (run only when named: the sand's contact modulus
# halved), serves EXPLAIN_ARGS=--packing-from-scan, whose grains carry the first control's grading.
# Each is explained against the model, the model's runs shared between the cases, and scored against
# the answer. Results: OUT/<case>/{recording,explain}, OUT/summary.md.
#
#   data_synthetic/concealed/run-cases.sh [CT_DIC] [OUT] [CASE...]
#
# A CASE is a module's name (or control, control_stiffness), or NAME=VALUE to hide the module's
# parameter at another value (results in OUT/NAME-VALUE). Rows are added to OUT/summary.md.
#
# The better part of an hour on two cores for all seven: the model's runs are shared between the cases.
# docs/validation.md gives the results (tools/validation/generate.py runs this script).
# CONCEALED_MODEL=data_synthetic/concealed/full.toml runs the full-size cases (a 20 x 15 mm box of about
# 1,550 clumps, five scans over 1.2 mm), each measurement several times longer. EXPLAIN_ARGS adds
# options to every explain: EXPLAIN_ARGS=--packing-from-scan starts the model from each recording's
# own grains (found in its scan A) instead of a packing of its own; its runs are then each case's own.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
ct_dic=${1:-$here/../../build/bin/ct-dic}
out=${2:-concealed-cases}
[ $# -gt 2 ] && shift 2 || set --
cases=${*:-"rolling_resistance wall_friction pause_relaxation asperity_wear hertz_compliance platen_tilt control"}
model=${CONCEALED_MODEL:-$here/model.toml}
seed=${CONCEALED_SEED:-11}
mkdir -p "$out"
summary="$out/summary.md"
[ -f "$summary" ] ||
  printf '| case | hidden | verdict | named first | fitted | error | misfit before -> after (the mean runs over the packings) | pass | time (s) | the answer'"'"'s own misfit |\n|---|---|---|---|---|---|---|---|---|---|\n' > "$summary"
for spec in $cases; do
  c=${spec%%=*}
  case $c in
    rolling_resistance) hide=physics.rolling_resistance.mu_r=0.2 ;;
    wall_friction) hide=physics.wall_friction.mu_w=0.4 ;;
    pause_relaxation) hide=physics.pause_relaxation.tau_ms=0.5 ;;
    asperity_wear) hide=physics.asperity_wear.softening=0.5 ;;
    hertz_compliance) hide=physics.hertz_compliance.overlap_ref=0.03 ;;
    # At 5 N m/rad the platen turns about half as far as when nearly free (0.2-2 N m/rad), where the
    # soil's own tilt stiffness holds it and its stiffness hardly shows.
    platen_tilt) hide=physics.platen_tilt.stiffness_nm_per_rad=5 ;;
    control) hide=sand.grading=0.3 ;;
    # A control for --packing-from-scan, whose grains carry the grading: the sand's contact half as stiff.
    control_stiffness) hide=sand.stiffness_modulus_pa=1.12e8 ;;
    *) echo "run-cases.sh: unknown case '$c'" >&2; exit 2 ;;
  esac
  if [ "$spec" != "$c" ]; then
    case $c in control*) echo "run-cases.sh: a control has no value to set" >&2; exit 2 ;; esac
    hide=${hide%%=*}=${spec#*=}
    c=$c-${spec#*=}
  fi
  echo "== $c: hiding $hide" >&2
  start=$(date +%s)
  # A recording made before (its answer written last) is kept; REDO=1 makes it again.
  if [ "${REDO:-0}" = 1 ] || [ ! -f "$out/$c/recording/concealed.json" ]; then
    # A recording conceal cannot match to the model's mean stress is not written: the case gets a row
    # that says so, and the next case runs.
    if ! "$ct_dic" conceal "$model" --hide "$hide" --set seed="$seed" -o "$out/$c/recording" --force; then
      printf '| %s | %s | not concealed (see conceal'"'"'s message) | | | | | no | %s | |\n' "$c" "$hide" \
        "$(($(date +%s) - start))" >> "$summary"
      continue
    fi
  fi
  # shellcheck disable=SC2086 # EXPLAIN_ARGS is a list of options
  "$ct_dic" explain --recording "$out/$c/recording" --model "$model" --work "$out/model-runs" ${EXPLAIN_ARGS:-} \
    --answer "$out/$c/recording/concealed.json" -o "$out/$c/explain" --force 2> "$out/$c/explain.log" ||
    { tail -5 "$out/$c/explain.log" >&2; exit 1; }
  grep '^explain: ' "$out/$c/explain.log" | tail -2 >&2
  end=$(date +%s)
  j="$out/$c/explain/explain.json"
  field() { grep -o "\"$1\": [^,}]*" "$j" | head -1 | sed 's/^[^:]*: //; s/"//g'; }
  # The verdict compares the mean runs over the packings (when a fit ran to the end), else single runs.
  before=$(field mean_run_misfit_before) after=$(field mean_run_misfit_after)
  case $before in '' | 0 | 0.0) before=$(field misfit_before) after=$(field misfit_after) ;; esac
  printf '| %s | %s | %s | %s | %s | %s | %s -> %s | %s | %s | %s |\n' "$c" "$hide" "$(field verdict)" \
    "$(field named_first)" "$(field fitted_value)" "$(field error)" "$before" "$after" \
    "$(field pass)" "$((end - start))" "$(field misfit_of_answer)" >> "$summary"
done
cat "$summary"
