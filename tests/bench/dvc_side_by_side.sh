#!/bin/sh
# DVC side by side, whole process (load, correlate, write), on a 200^3 granular pair moved by a known
# sub-voxel translation: 4,096 points (15^3 subsets, step 10, centres 20..170), 2 threads by default.
# Each contender runs RUNS times (default 6), the contenders alternating; the table gives the median
# wall time, the points ok and their RMS error against the translation, and each time's ratio.
#
#   tests/bench/dvc_side_by_side.sh [OUT]
#
# Contenders: ct-dic with its SIMD paths chosen at run time ("auto"), and the same binary forced onto
# the baseline path. With PEER set to the executable of tests/bench/peer/opencorr_dvc.cpp built
# against OpenCorr, OpenCorr (FFTCC3D + ICGN3D1) runs too and the ratios are to it; otherwise they
# are to the baseline path. To build the peer (outside this repository):
#   g++ -O3 -march=native -DNDEBUG -fopenmp -std=c++17 -I OPENCORR/src -I/usr/include/eigen3 \
#     -I/usr/include/eigen3/Eigen -I/usr/include/opencv4 OPENCORR/src/oc_{fftcc,icgn,image,subset,\
#     cubic_bspline,gradient,dic,deformation}.cpp tests/bench/peer/opencorr_dvc.cpp -o opencorr_dvc \
#     -lopencv_imgcodecs -lopencv_core -lfftw3f -lfftw3
#
# Environment: CT_DIC (default build/bin/ct-dic), PEER, THREADS (default 2), RUNS (default 6).
set -eu
here=$(cd "$(dirname "$0")/../.." && pwd)
out=${1:-/tmp/ctdic-dvc-side-by-side}
ct_dic=${CT_DIC:-$here/build/bin/ct-dic}
threads=${THREADS:-2}
runs=${RUNS:-6}
peer=${PEER:-}
shift_x=0.37 shift_y=-0.21 shift_z=0.52
mkdir -p "$out"
if [ ! -f "$out/reference.tif" ] || [ ! -f "$out/deformed.tif" ]; then
  common="--size 200 200 200 --seed 5 --noise 2.5 --compression none --force"
  # shellcheck disable=SC2086
  "$ct_dic" phantom "$out/reference.tif" $common --noise-stream 0 >/dev/null 2>&1
  # shellcheck disable=SC2086
  "$ct_dic" phantom "$out/deformed.tif" $common --noise-stream 1 --translate $shift_x $shift_y $shift_z >/dev/null 2>&1
fi
python3 - "$out" "$ct_dic" "$threads" "$runs" "$peer" $shift_x $shift_y $shift_z <<'PY'
import csv, json, math, os, statistics, subprocess, sys, time
out, ct_dic, threads, runs, peer = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5]
truth = [float(v) for v in sys.argv[6:9]]
ref, dfm = os.path.join(out, "reference.tif"), os.path.join(out, "deformed.tif")

def ct_dic_run(path):
    folder = os.path.join(out, "ct-dic-" + path)
    cmd = [ct_dic, "--threads", threads, "--simd", path, "correlate", ref, dfm, "-o", folder, "--step", "10",
           "--roi", "20:170,20:170,20:170", "--box-motion", "off", "--force"]
    def result():
        rows = list(csv.DictReader(open(os.path.join(folder, "points.csv"))))
        ok = [(float(r["ux"]), float(r["uy"]), float(r["uz"])) for r in rows if r["ok"] == "1"]
        simd = json.load(open(os.path.join(folder, "summary.json")))["settings"]["simd"]
        return len(rows), ok, simd
    return cmd, result

def peer_run():
    table = os.path.join(out, "opencorr.csv")
    cmd = [peer, ref, dfm, table, "20", "170", "10", "7", threads]
    def result():
        rows = list(csv.DictReader(open(table)))
        ok = [(float(r["ux"]), float(r["uy"]), float(r["uz"])) for r in rows if r["converged"] == "1"]
        return len(rows), ok, "-march=native"
    return cmd, result

contenders = [("ct-dic (auto)", ct_dic_run("auto")), ("ct-dic (baseline)", ct_dic_run("baseline"))]
if peer:
    contenders.append(("OpenCorr", peer_run()))
times = {name: [] for name, _ in contenders}
# The order turns each round, so that each contender follows each other one as often: a run after a
# program that held much memory pays more for its first touches of fresh pages.
for r in range(runs):
    for name, (cmd, _) in contenders[r % len(contenders):] + contenders[:r % len(contenders)]:
        start = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       env=dict(os.environ, OMP_NUM_THREADS=threads))
        times[name].append(time.perf_counter() - start)
against = "OpenCorr" if peer else "ct-dic (baseline)"
base = statistics.median(times[against])
print(f"{threads} threads, medians of {runs} alternating runs; ratios to {against}")
print("| contender | path | wall (s) | points ok | RMS error (voxel) | speed against " + against + " |")
print("|---|---|---|---|---|---|")
for name, (_, result) in contenders:
    total, ok, path = result()
    rms = math.sqrt(sum(sum((u[a] - truth[a]) ** 2 for a in range(3)) for u in ok) / max(1, len(ok)))
    median = statistics.median(times[name])
    print(f"| {name} | {path} | {median:.3f} | {len(ok):,} of {total:,} | {rms:.4f} | {base / median:.2f}x |")
print()
for name, seconds in times.items():
    print(f"{name}, each run in order (s): " + ", ".join(f"{t:.3f}" for t in seconds))
PY
