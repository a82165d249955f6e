#!/usr/bin/env bash
# Fuzzes the TIFF loader with libFuzzer (clang, AddressSanitizer, UBSan) for a bounded time.
#   tools/fuzz-tiff.sh [SECONDS]     (default 60)
# Builds into build-fuzz/, seeds a corpus with TIFFs written by ct-dic, and exits non-zero on a finding
# (the crashing input is left as build-fuzz/crash-*).
set -euo pipefail
seconds="${1:-60}"
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/tools/setup.sh"   # the regular build: its ct-dic writes the seed corpus
"$root/tools/setup.sh" --deps-only clang libclang-rt-14-dev libomp-14-dev
ctdic="${BUILD_DIR:-$root/build}/bin/ct-dic"
build="$root/build-fuzz"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCTDIC_FUZZ=ON \
  -DCTDIC_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" --target fuzz_tiff_loader -j "$(nproc)"

corpus="$build/corpus-tiff"
mkdir -p "$corpus"
if [ -z "$(ls -A "$corpus")" ]; then
  tmp="$(mktemp -d)"
  trap 'rm -rf "$tmp"' EXIT
  "$ctdic" phantom "$tmp/p.tif" --size 24 20 8 --seed 5 >/dev/null
  for type in uint8 uint16 float32; do
    for compression in none deflate lzw; do
      "$ctdic" convert --type "$type" --compression "$compression" "$tmp/p.tif" \
        "$corpus/seed-$type-$compression.tif" >/dev/null
    done
  done
fi
cd "$build"
export ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1
"$build/bin/fuzz_tiff_loader" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 \
  -max_len=65536 "$corpus"
