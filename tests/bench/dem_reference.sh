#!/bin/sh
# The four cases of the reference study (Table 2) through the full 8 mm test, one after the other,
# with the figures the issue asks for (peak, displacement at peak, final vertical displacement, wall
# time). Slow: minutes per case. Usage: tests/bench/dem_reference.sh OUT [extra ct-dic simulate args]
set -eu
out=${1:?usage: dem_reference.sh OUT}
shift
here=$(cd "$(dirname "$0")/../.." && pwd)
bin="$here/build/bin/ct-dic"
mkdir -p "$out"
for case in ${CASES:-sand mix20 mix50 tire}; do
  "$bin" simulate "$here/data_synthetic/configs/$case.toml" -o "$out/$case" --force "$@" 2>"$out/$case.log" || {
    echo "$case: failed, see $out/$case.log"; continue; }
  python3 - "$out/$case/summary.json" "$case" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]:6s} clumps {s['clumps']:5d}  e {s['void_ratio_consolidated']:.3f}  peak {s['peak_shear_stress_kpa']:6.1f} kPa "
      f"at {s['peak_at_mm']:.2f} mm  final vertical {s['final_vertical_disp_mm']:+.3f} mm  "
      f"wall {s['wall_seconds']:.0f} s  {s['sphere_steps_per_second_shear']/1e6:.2f} M sphere-steps/s  "
      f"upper walls carry up to {100*s['largest_upper_wall_vertical_share']:.1f} % of the normal force  "
      f"I = {s['largest_inertial_number']:.2g}  energy error {s['energy_j']['balance_relative_error']:.2g}")
PY
done
