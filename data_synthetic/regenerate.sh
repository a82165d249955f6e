#!/usr/bin/env bash
# Regenerates the bundled synthetic scans with ct-dic's granular phantom.
#   data_synthetic/regenerate.sh [CT_DIC_BINARY] [OUT_DIR]
# Defaults: build/bin/ct-dic, data_synthetic/granular-pair. The test BundledData compares a fresh run
# with the committed files (within one grey level), so edit the parameters here only together with them.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
ctdic="${1:-$here/../build/bin/ct-dic}"
out="${2:-$here/granular-pair}"
mkdir -p "$out"
# 96 x 96 x 80 voxels of 0.1 mm (slice pitch 0.12 mm), grains 1.5-2.5 mm across, 20 % tire chips.
common=(--size 96 96 80 --seed 2026 --spacing 0.1,0.1,0.12 --tire-fraction 0.2 --noise 3 --blur 0.7 --force)
"$ctdic" phantom "$out/reference.tif" "${common[@]}" --noise-stream 0
# Deformed: every grain moved rigidly by (1.3, -0.4, 0.25) voxels, new noise.
"$ctdic" phantom "$out/deformed.tif" "${common[@]}" --noise-stream 1 --translate 1.3 -0.4 0.25
