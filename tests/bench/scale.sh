#!/usr/bin/env bash
# End to end at the reference study's scan size: two 950 x 950 x 740 8-bit granular phantoms (the
# second moved by (3.3, -1.7, 0.6) voxels), correlated at the default step of 15 voxels (~190k points).
#   tests/bench/scale.sh [CT_DIC] [WORK_DIR]      (about 5 minutes to make the scans, once)
# Prints /usr/bin/time's wall time and peak memory for `ct-dic correlate`, loading included.
set -euo pipefail
ctdic="${1:-build/bin/ct-dic}"
work="${2:-${TMPDIR:-/tmp}/ctdic-scale}"
mkdir -p "$work"
common=(--size 950 950 740 --seed 21 --noise 2.5 --compression none)
[ -f "$work/reference.tif" ] || "$ctdic" phantom "$work/reference.tif" "${common[@]}" --noise-stream 0
[ -f "$work/deformed.tif" ] || "$ctdic" phantom "$work/deformed.tif" "${common[@]}" --noise-stream 1 --translate 3.3 -1.7 0.6
/usr/bin/time -v "$ctdic" correlate "$work/reference.tif" "$work/deformed.tif" -o "$work/dvc" --force 2>"$work/time.txt"
grep -E "correlated|Elapsed|Maximum resident" "$work/time.txt"
grep -A12 '"timing_seconds"' "$work/dvc/summary.json"
