#!/bin/sh
# DEM speed on the study's 20 mm box (sand, about 1,500 clumps / 3,000 spheres): sphere-time-steps per
# second while shearing, with 1 and 2 threads (from summary.json of a 0.5 mm shear).
# Usage: tests/bench/dem_speed.sh [OUT]
set -eu
out=${1:-/tmp/ctdic-dem-speed}
here=$(cd "$(dirname "$0")/../.." && pwd)
for threads in 1 2; do
  "$here/build/bin/ct-dic" --threads "$threads" simulate "$here/data_synthetic/configs/sand.toml" -o "$out/t$threads" \
    --force --set shear.distance_mm=0.5 --set shear.scan_points_mm=0 2>/dev/null
  python3 - "$out/t$threads/summary.json" "$threads" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]} thread(s): {s['spheres']} spheres, {s['sphere_steps_per_second_shear']/1e6:.2f} million "
      f"sphere-steps/s while shearing ({s['verlet_pairs']} neighbour pairs, {s['contacts']} contacts)")
PY
done
