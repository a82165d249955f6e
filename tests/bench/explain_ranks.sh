#!/bin/sh
# Explain on 1, 2 and 3 MPI ranks of this machine: one concealed recording of the small model
# (data_synthetic/concealed/model.toml; rolling resistance hidden, seed 11) explained afresh each time,
# each in a work folder of its own. Prints the wall time of each, its ratio to one process, the runs
# simulated, and whether explain.json (timings aside) is the same as one process's. Ranks beyond the
# cores are oversubscribed, and the table says so.
#
#   tests/bench/explain_ranks.sh [OUT] [CASE]
#
# Environment: CT_DIC (default build/bin/ct-dic), MPIEXEC (default mpirun), RANKS (default "1 2 3"),
# THREADS (per rank; default: the cores shared between the ranks, at least 1).
set -eu
here=$(cd "$(dirname "$0")/../.." && pwd)
out=${1:-/tmp/ctdic-explain-ranks}
case_hide=${2:-physics.rolling_resistance.mu_r=0.2}
ct_dic=${CT_DIC:-$here/build/bin/ct-dic}
mpiexec=${MPIEXEC:-mpirun}
model=$here/data_synthetic/concealed/model.toml
cores=$(nproc)
export OMP_WAIT_POLICY=PASSIVE
if [ "$(id -u)" -eq 0 ]; then export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1; fi
mkdir -p "$out"
if [ ! -f "$out/recording/concealed.json" ]; then
  "$ct_dic" conceal "$model" --hide "$case_hide" --set seed=11 -o "$out/recording" --force 2> "$out/conceal.log"
fi
rows=""
for n in ${RANKS:-1 2 3}; do
  threads=${THREADS:-$(( cores / n > 0 ? cores / n : 1 ))}
  rm -rf "$out/ranks-$n"
  start=$(date +%s)
  args="--threads $threads explain --recording $out/recording --model $model -o $out/ranks-$n"
  if [ "$n" -eq 1 ]; then
    # shellcheck disable=SC2086
    "$ct_dic" $args 2> "$out/ranks-$n.log"
  else
    # shellcheck disable=SC2086
    "$mpiexec" --oversubscribe --bind-to none -np "$n" "$ct_dic" $args 2> "$out/ranks-$n.log"
  fi
  end=$(date +%s)
  rows="$rows $n:$threads:$((end - start))"
done
python3 - "$out" "$cores" $rows <<'PY'
import json, sys
out, cores, rows = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
def account(n):
    j = json.load(open(f"{out}/ranks-{n}/explain.json"))
    t = j.pop("time_s"); j.pop("seconds")
    return j, t
base_json, base_s = None, None
print(f"| ranks | threads each | wall (s) | against 1 rank | runs simulated | explain.json as 1 rank's |")
print("|---|---|---|---|---|---|")
for r in rows:
    n, threads, wall = r.split(":")
    n, threads, wall = int(n), int(threads), float(wall)
    j, t = account(n)
    if base_json is None:
        base_json, base_s = j, wall
    over = " (oversubscribed)" if n * threads > cores else ""
    print(f"| {n}{over} | {threads} | {wall:.0f} | {base_s / wall:.2f}x | {t['runs_simulated']} | "
          f"{'same' if j == base_json else 'DIFFERS'} |")
print(f"\n{cores} cores; verdict: {base_json['verdict']}")
PY
