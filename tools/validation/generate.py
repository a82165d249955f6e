#!/usr/bin/env python3
"""Regenerate docs/validation.md: run the evidence, then write every table from what it measured.

    tools/validation/generate.py [--ct-dic BIN] [--work DIR] [--jobs N] [--reuse] [--steps A,B,...]

Each step runs ct-dic, reads what it wrote and keeps its figures in WORK/<step>/result.json, stamped
with the binary's hash. --reuse takes a step's figures from there when the stamp matches (the same
binary made them), so that a long run interrupted can go on. The document is written only when every
step has succeeded, and atomically; --steps runs some steps and writes nothing. A step that fails
stops the run with its name and the reason. Takes a few hours on two cores; not part of CI.
"""

import argparse
import concurrent.futures
import csv
import hashlib
import json
import math
import os
import platform
import shlex
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data_synthetic"
REAL = Path(os.environ.get("CTDIC_REAL_DATA", ROOT.parent / "shared" / "data" / "real")) / "notched-cylinder"


class StepFailed(Exception):
    pass


class Context:
    def __init__(self, args):
        self.bin = Path(args.ct_dic).resolve()
        self.work = Path(args.work).resolve()
        self.jobs = args.jobs
        self.reuse = args.reuse
        self.stamp = hashlib.sha256(self.bin.read_bytes()).hexdigest()[:16]

    def rel(self, path):
        """A path as the document shows it: relative to the checkout, or WORK/..."""
        p = Path(path)
        try:
            return str(p.resolve().relative_to(ROOT))
        except ValueError:
            pass
        try:
            return "WORK/" + str(p.resolve().relative_to(self.work))
        except ValueError:
            pass
        try:
            return "../" + str(p.resolve().relative_to(ROOT.parent))
        except ValueError:
            return str(p)

    def shown(self, argv):
        words = ["ct-dic" if i == 0 else self.rel(a) if os.path.isabs(str(a)) else str(a)
                 for i, a in enumerate(argv)]
        return " ".join(shlex.quote(w) for w in words)

    def run(self, argv, log, step, env=None, launcher=()):
        """Runs ct-dic with argv (without the binary), under `launcher` (mpirun and its options) if given;
        a non-zero exit fails the step."""
        full = [str(w) for w in launcher] + [str(self.bin)] + [str(a) for a in argv]
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "w") as out:
            rc = subprocess.call(full, stdout=out, stderr=subprocess.STDOUT, env=env)
        if rc != 0:
            tail = log.read_text(errors="replace").strip().splitlines()[-3:]
            shown = " ".join([str(w) for w in launcher] + [self.shown([self.bin] + list(argv))])
            raise StepFailed(f"{step}: `{shown}` exited with {rc}: " + " / ".join(tail))


def parallel(ctx, tasks):
    """Runs the callables `tasks` ctx.jobs at a time; the first failure fails the step."""
    with concurrent.futures.ThreadPoolExecutor(max_workers=ctx.jobs) as pool:
        futures = [pool.submit(t) for t in tasks]
        return [f.result() for f in futures]


def mean_sd(values):
    values = [v for v in values if v is not None]
    if not values:
        return None, None
    return statistics.fmean(values), (statistics.stdev(values) if len(values) > 1 else 0.0)


def pm(values, digits):
    m, s = mean_sd(values)
    if m is None:
        return "–"
    return f"{m:.{digits}f} ± {s:.{digits}f}"


# ---------------------------------------------------------------------------------------------------
# Build


def step_build(ctx):
    def out(cmd):
        try:
            return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return "unknown"

    version = out([str(ctx.bin), "--version"])
    commit = out(["git", "describe", "--always", "--dirty", "--abbrev=12"])
    cache = {}
    cache_file = ROOT / "build" / "CMakeCache.txt"
    if cache_file.exists():
        for line in cache_file.read_text().splitlines():
            if ":" in line and "=" in line and not line.startswith(("//", "#")):
                key, value = line.split("=", 1)
                cache[key.split(":")[0]] = value
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "version": version,
        "commit": commit,
        "binary_sha256": ctx.stamp,
        "build_type": cache.get("CMAKE_BUILD_TYPE", "unknown"),
        "compiler": out([cache.get("CMAKE_CXX_COMPILER", "c++"), "--version"]).splitlines()[0],
        "cpu": cpu,
        "cores": os.cpu_count(),
        "system": platform.platform(),
    }


def render_build(r):
    return (f"Generated by `tools/validation/generate.py` with {r['version']} built from {r['commit']} "
            f"({r['build_type']}, {r['compiler']}; binary {r['binary_sha256']}), on {r['cores']} cores of "
            f"{r['cpu']} ({r['system']}).\n")


# ---------------------------------------------------------------------------------------------------
# DVC accuracy


def read_points(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def quantile(values, q):
    values = sorted(values)
    if not values:
        return None
    return values[min(len(values) - 1, int(q * len(values)))]


# Manufactured pairs: phantoms rendered anew in each state (never resampled), so the truth is exact.
# Each: (key, description, phantom options, deformed-only options, correlate options, truth).
# truth(x, y, z) gives the displacement of the grains at a point, or None where it is not one number
# (inside a shear band).
def translation_truth(shift):
    return lambda x, y, z: shift


def box_truth(shift, shear, plane, half_band):
    def truth(x, y, z):
        if z > plane + half_band:
            return shift
        if z < plane - half_band:
            return (shift[0] + shear, shift[1], shift[2])
        return None
    return truth


BOX_SIZE = (128, 96, 128)
MANUFACTURED = [
    ("translation", "rigid sub-voxel translation (1.3, −0.4, 0.25), 112³, noise σ 3",
     ["--size", "112", "112", "112", "--seed", "5", "--noise", "3"],
     ["--translate", "1.3", "-0.4", "0.25"], ["--step", "8", "--box-motion", "off"],
     translation_truth((1.3, -0.4, 0.25))),
    ("noisy", "the same at noise σ 8",
     ["--size", "112", "112", "112", "--seed", "5", "--noise", "8"],
     ["--translate", "1.3", "-0.4", "0.25"], ["--step", "8", "--box-motion", "off"],
     translation_truth((1.3, -0.4, 0.25))),
    ("float", "32-bit float scan, anisotropic voxels (0.1 × 0.1 × 0.09 mm), 30 % tire chips",
     ["--size", "112", "112", "96", "--seed", "8", "--type", "float32", "--spacing", "0.1,0.1,0.09",
      "--tire-fraction", "0.3"],
     ["--translate", "-0.6", "0.85", "0.4"], ["--step", "8", "--box-motion", "off"],
     translation_truth((-0.6, 0.85, 0.4))),
    ("box", "shear box with walls: lower half 6 voxels along x, band 16 voxels, both halves moved "
     "(0.4, 0.3, −0.2); box motion removed from the walls (points more than a grain from the band)",
     ["--size", *map(str, BOX_SIZE), "--seed", "9", "--box-walls"],
     ["--translate", "0.4", "0.3", "-0.2", "--shear", "6", "--band", "16"], ["--step", "8"],
     box_truth((0.4, 0.3, -0.2), 6.0, BOX_SIZE[2] / 2.0, 8 + 7 + 12.5)),
]


def point_errors(points, truth):
    errors, scaled = [], []
    counted = 0
    for p in points:
        if p["status"] in ("outside_specimen", "out_of_bounds"):
            continue
        x, y, z = float(p["x"]), float(p["y"]), float(p["z"])
        t = truth(x, y, z)
        if t is None:
            continue
        counted += 1
        if p["ok"] != "1":
            continue
        e = math.sqrt(sum((float(p[c]) - t[i]) ** 2 for i, c in enumerate(("ux", "uy", "uz"))))
        errors.append(e)
        sigma = float(p["sigma_u"])
        if sigma > 0:
            scaled.append(e / (math.sqrt(3) * sigma))
    return counted, errors, scaled


def phantom_pair(ctx, folder, key, common, moved, step):
    """A reference phantom and its deformed state (`moved` added), each with its own noise; returns
    their paths and the two commands."""
    ref, dfm = folder / f"{key}-ref.tif", folder / f"{key}-def.tif"
    cmds = [["phantom", ref, *common, "--noise-stream", "0", "--force"],
            ["phantom", dfm, *common, *moved, "--noise-stream", "1", "--force"]]
    for i, argv in enumerate(cmds):
        ctx.run(argv, folder / f"{key}-phantom{i}.log", step)
    return ref, dfm, cmds


def step_dvc_manufactured(ctx):
    base = ctx.work / "dvc_manufactured"
    cases = []
    for key, label, common, moved, correlate, truth in MANUFACTURED:
        ref, dfm, cmds = phantom_pair(ctx, base, key, common, moved, "dvc_manufactured")
        out = base / f"{key}-dvc"
        cmds.append(["correlate", ref, dfm, "-o", out, "--force", *correlate])
        ctx.run(cmds[-1], base / f"{key}-correlate.log", "dvc_manufactured")
        points = read_points(out / "points.csv")
        counted, errors, scaled = point_errors(points, truth)
        summary = json.loads((out / "summary.json").read_text())
        case = {
            "key": key, "label": label, "points": counted, "ok": len(errors),
            "rms": math.sqrt(statistics.fmean(e * e for e in errors)) if errors else None,
            "p99": quantile(errors, 0.99), "worst": max(errors) if errors else None,
            "past_0_1": sum(e > 0.1 for e in errors),
            "scaled_rms": math.sqrt(statistics.fmean(s * s for s in scaled)) if scaled else None,
            "statuses": summary["status_counts"],
            "commands": [ctx.shown([ctx.bin] + c) for c in cmds],
        }
        if key == "box":
            bm = summary["box_motion"]
            case["box_method"] = bm.get("method", "")
            case["box_error"] = max(
                max(abs(a - b) for a, b in zip(bm["lower"]["translation_voxels"], (6.4, 0.3, -0.2))),
                max(abs(a - b) for a, b in zip(bm["upper"]["translation_voxels"], (0.4, 0.3, -0.2))))
        cases.append(case)
    return {"cases": cases}


def render_dvc_manufactured(r):
    lines = [
        "Pairs of phantoms (`ct-dic phantom`), each state rendered anew from the moved grains, correlated "
        "with the defaults (15³ subsets) at a step of 8 voxels. Error: the length of the error vector of a "
        "point marked ok, in voxels. z-score: the RMS of error / (√3 σ_u), near 1 where σ_u, the predicted "
        "error, is honest.",
        "",
        "| scene | specimen points | ok | RMS error | 99th percentile | worst | ok past 0.1 voxel | z-score |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in r["cases"]:
        lines.append(f"| {c['label']} | {c['points']} | {c['ok']} | {c['rms']:.4f} | {c['p99']:.4f} | "
                     f"{c['worst']:.4f} | {c['past_0_1']} | {c['scaled_rms']:.2f} |")
    box = next((c for c in r["cases"] if c["key"] == "box"), None)
    if box:
        lines += ["", f"The box case's rigid motions, found by {box['box_method']}, are within "
                      f"{box['box_error']:.4f} voxel of the truth in every component."]
    lines += ["", "Commands:", ""]
    for c in r["cases"]:
        lines += [f"- {c['key']}: " + "; ".join(f"`{x}`" for x in c["commands"])]
    return "\n".join(lines) + "\n"


def grid_lookup(points):
    field = {}
    for p in points:
        field[(int(p["x"]), int(p["y"]), int(p["z"]))] = p
    xs = sorted({k[0] for k in field})
    ys = sorted({k[1] for k in field})
    zs = sorted({k[2] for k in field})
    return field, (xs, ys, zs)


def trilinear(field, axes, at):
    corner, weights, step = [], [], []
    for a in range(3):
        ax = axes[a]
        if len(ax) < 2 or not ax[0] <= at[a] <= ax[-1]:
            return None
        step.append(ax[1] - ax[0])
        i = min(int((at[a] - ax[0]) // step[a]), len(ax) - 2)
        corner.append(ax[i])
        weights.append((at[a] - ax[i]) / step[a])
    u = [0.0, 0.0, 0.0]
    for c in range(8):
        key = tuple(corner[a] + (step[a] if c >> a & 1 else 0) for a in range(3))
        p = field.get(key)
        if p is None or p["ok"] != "1":
            return None
        w = 1.0
        for a in range(3):
            w *= weights[a] if c >> a & 1 else 1 - weights[a]
        for a, col in enumerate(("ux", "uy", "uz")):
            u[a] += w * float(p[col])
    return u


def step_dvc_real(ctx):
    intact, deformed = REAL / "intact.tif", REAL / "deformed.tif"
    if not intact.exists():
        raise StepFailed(f"dvc_real: the real pair is not at {intact}")
    base = ctx.work / "dvc_real"
    options = ["--step", "10", "--smooth", "0.8", "--box-motion", "off", "--force"]
    fwd_cmd = ["correlate", intact, deformed, "-o", base / "forward", *options]
    bwd_cmd = ["correlate", deformed, intact, "-o", base / "backward", *options]
    ctx.run(fwd_cmd, base / "forward.log", "dvc_real")
    ctx.run(bwd_cmd, base / "backward.log", "dvc_real")
    forward = read_points(base / "forward" / "points.csv")
    backward, axes = grid_lookup(read_points(base / "backward" / "points.csv"))
    inside = [p for p in forward if p["status"] not in ("outside_specimen", "out_of_bounds")]
    good = [p for p in inside if p["ok"] == "1" and float(p["zncc"]) > 0.9]
    ffield, faxes = grid_lookup(forward)
    along_x = faxes[0][1] - faxes[0][0]
    jumps = []
    for (x, y, z), p in ffield.items():
        q = ffield.get((x + along_x, y, z))
        if q is None or p["ok"] != "1" or q["ok"] != "1":
            continue
        jumps.append(math.sqrt(sum((float(p[c]) - float(q[c])) ** 2 for c in ("ux", "uy", "uz"))))
    closure = []
    for p in forward:
        if p["ok"] != "1":
            continue
        u = [float(p[c]) for c in ("ux", "uy", "uz")]
        back = trilinear(backward, axes, [float(p[c]) + u[i] for i, c in enumerate(("x", "y", "z"))])
        if back is not None:
            closure.append(math.sqrt(sum((u[a] + back[a]) ** 2 for a in range(3))))
    if not closure or not jumps:
        raise StepFailed("dvc_real: no converged neighbours to compare")
    return {
        "inside": len(inside), "good": len(good), "ok": sum(p["ok"] == "1" for p in inside),
        "jump_median": quantile(jumps, 0.5), "jump_p999": quantile(jumps, 0.999),
        "closure_median": quantile(closure, 0.5), "closure_p90": quantile(closure, 0.9),
        "closure_points": len(closure),
        "commands": [ctx.shown([ctx.bin] + fwd_cmd), ctx.shown([ctx.bin] + bwd_cmd)],
    }


def render_dvc_real(r):
    return "\n".join([
        "The real pair in `../shared/data/real/notched-cylinder/` (a notched rock-like cylinder before and "
        "after fracture, 288 × 288 × 256 voxels, from TomoWarp2's example; its grey levels drop by half "
        "between the scans). It has no truth, so it is judged by the correlation's own consistency: the "
        "forward field (intact → deformed) against the backward one, and the crack as a jump between "
        "neighbours far above that closure.",
        "",
        "| specimen points | ok | ok with ZNCC > 0.9 | forward–backward closure, median / 90th percentile "
        "(voxels) | jump between neighbours along x, median / 99.9th percentile (voxels) |",
        "|---|---|---|---|---|",
        f"| {r['inside']} | {r['ok']} ({100 * r['ok'] / r['inside']:.1f} %) | {r['good']} "
        f"({100 * r['good'] / r['inside']:.1f} %) | {r['closure_median']:.4f} / {r['closure_p90']:.4f} over "
        f"{r['closure_points']} points | {r['jump_median']:.4f} / {r['jump_p999']:.3f} |",
        "",
        "Commands: " + "; ".join(f"`{c}`" for c in r["commands"]),
        "",
    ])


# ---------------------------------------------------------------------------------------------------
# Validate: the measurement chain against the DEM's exact motion


def step_validate(ctx):
    series = DATA / "shear-series"
    out = ctx.work / "validate" / "out"
    argv = ["validate", DATA / "configs" / "small-series.toml", "--simulation", series / "simulation",
            "--imaging", series / "imaging.toml", "-o", out, "--force"]
    ctx.run(argv, ctx.work / "validate" / "validate.log", "validate")
    v = json.loads((out / "validation.json").read_text())
    rows = []
    for inc in v["increments"]:
        e, b, bm = inc["errors"], inc["band"], inc["box_motion"]
        rows.append({
            "increment": inc["increment"],
            "outside_median": e["outside_band"]["median_voxels"], "outside_p95": e["outside_band"]["p95_voxels"],
            "outside_points": e["outside_band"]["points"],
            "inside_median": e["inside_band"]["median_voxels"], "inside_p95": e["inside_band"]["p95_voxels"],
            "inside_points": e["inside_band"]["points"],
            "band_measured": b["measured"]["centre_z_voxels"], "band_truth": b["truth"]["centre_z_voxels"],
            "box_error": bm["largest_error_voxels"],
            "pass": inc["checks"]["band_ok"] and inc["checks"]["median_outside_band_ok"],
        })
    return {"rows": rows, "dims": v["imaging"]["dims"], "voxel_mm": v["imaging"]["voxel_mm"],
            "command": ctx.shown([ctx.bin] + argv)}


def render_validate(r):
    lines = [
        "`ct-dic validate` renders the bundled DEM shear test (`data_synthetic/shear-series/`) as CT "
        f"({' × '.join(map(str, r['dims']))} voxels of {' × '.join(f'{v:g}' for v in r['voxel_mm'])} mm), "
        "correlates each increment as a user's scans would be, and compares the displacements with the "
        "grains' exact motion. Errors in voxels; the band is the run of heights where γ_xz is half its "
        "peak or more.",
        "",
        "| increment | outside the band: median | 95th percentile | points | inside: median | 95th percentile "
        "| points | band centre, DVC / truth (voxels) | box motion, largest error (voxels) | pass |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for x in r["rows"]:
        lines.append(f"| {x['increment']} | {x['outside_median']:.4f} | {x['outside_p95']:.4f} | "
                     f"{x['outside_points']} | {x['inside_median']:.4f} | {x['inside_p95']:.4f} | "
                     f"{x['inside_points']} | {x['band_measured']:.1f} / {x['band_truth']:.1f} | "
                     f"{x['box_error']:.3f} | {'yes' if x['pass'] else 'no'} |")
    lines += ["", f"Command: `{r['command']}`", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------
# Speed: ratios to a baseline run beside them


def step_speed(ctx):
    # Alone on the machine, OpenMP's default (spinning) wait policy is the one users get.
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    base = ctx.work / "speed"
    ref, dfm, _ = phantom_pair(ctx, base, "pair", ["--size", "160", "160", "160", "--seed", "12", "--noise", "3"],
                               ["--translate", "1.3", "-0.4", "0.25"], "speed")
    dvc = {}
    for threads in (1, 2):
        argv = ["--threads", threads, "correlate", ref, dfm, "-o", base / f"dvc-t{threads}", "--step", "6",
                "--box-motion", "off", "--force"]
        ctx.run(argv, base / f"dvc-t{threads}.log", "speed", env)
        s = json.loads((base / f"dvc-t{threads}" / "summary.json").read_text())
        dvc[str(threads)] = {"points_per_second": s["points_per_second"], "command": ctx.shown([ctx.bin] + argv),
                        "points": sum(s["status_counts"].values())}
    # The same pair on the baseline path and on the path chosen at run time, two threads each.
    simd = {}
    for path in ("baseline", "auto"):
        argv = ["--threads", 2, "--simd", path, "correlate", ref, dfm, "-o", base / f"dvc-{path}", "--step", "6",
                "--box-motion", "off", "--force"]
        ctx.run(argv, base / f"dvc-{path}.log", "speed", env)
        s = json.loads((base / f"dvc-{path}" / "summary.json").read_text())
        simd[path] = {"points_per_second": s["points_per_second"], "path": s["settings"]["simd"],
                      "command": ctx.shown([ctx.bin] + argv)}
    dem = {}
    for threads in (1, 2):
        argv = ["--threads", threads, "simulate", DATA / "configs" / "sand.toml", "-o", base / f"dem-t{threads}",
                "--force", "--set", "shear.distance_mm=0.5", "--set", "shear.scan_points_mm=[0.0]"]
        ctx.run(argv, base / f"dem-t{threads}.log", "speed", env)
        s = json.loads((base / f"dem-t{threads}" / "summary.json").read_text())
        dem[str(threads)] = {"rate": s["sphere_steps_per_second_shear"], "spheres": s["spheres"],
                        "command": ctx.shown([ctx.bin] + argv)}
    return {"dvc": dvc, "simd": simd, "dem": dem}


def render_speed(r):
    d, m, v = r["dvc"], r["dem"], r["simd"]
    return "\n".join([
        "Measured one after the other in this run, nothing else running; each figure is a ratio to the "
        "single-thread run beside it (absolute rates depend on the machine and its load).",
        "",
        "| work | baseline: 1 thread | 2 threads | ratio |",
        "|---|---|---|---|",
        f"| DVC, {d['1']['points']} points of a 160³ pair (points/s) | {d['1']['points_per_second']:.0f} | "
        f"{d['2']['points_per_second']:.0f} | {d['2']['points_per_second'] / d['1']['points_per_second']:.2f} |",
        f"| DEM, the sand case's {m['1']['spheres']} spheres shearing (million sphere-steps/s) | "
        f"{m['1']['rate'] / 1e6:.2f} | {m['2']['rate'] / 1e6:.2f} | {m['2']['rate'] / m['1']['rate']:.2f} |",
        "",
        "| DVC's inner loop, 2 threads (points/s) | baseline path | path chosen at run time | ratio |",
        "|---|---|---|---|",
        f"| the same pair | {v['baseline']['points_per_second']:.0f} | {v['auto']['points_per_second']:.0f} "
        f"({v['auto']['path']}) | {v['auto']['points_per_second'] / v['baseline']['points_per_second']:.2f} |",
        "",
        "Commands: " + "; ".join(f"`{x['command']}`" for x in (d["1"], d["2"], v["baseline"], v["auto"], m["1"],
                                                                 m["2"])),
        "",
    ])


# ---------------------------------------------------------------------------------------------------
# Explain over MPI ranks

RANKS_CASE = "physics.platen_tilt.stiffness_nm_per_rad=5"


def step_ranks(ctx):
    """One concealed recording of the small model explained afresh on 1, 2 and 3 ranks of this machine,
    each in a work folder of its own: the wall time of each and whether explain.json is the same."""
    base = ctx.work / "ranks"
    mpiexec = shutil.which("mpirun")
    if mpiexec is None:
        return {"skipped": "mpirun is not installed (openmpi-bin)"}
    env = dict(os.environ, OMP_WAIT_POLICY="passive")
    if os.geteuid() == 0:
        env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    model = DATA / "concealed" / "model.toml"
    recording = base / "recording"
    conceal = ["conceal", model, "--hide", RANKS_CASE, "--set", "seed=11", "-o", recording, "--force"]
    if not (recording / "concealed.json").exists():
        ctx.run(conceal, base / "conceal.log", "ranks", env)
    cores = os.cpu_count() or 1
    runs = []
    for n in (1, 2, 3):
        threads = max(1, cores // n)
        out = base / f"ranks-{n}"
        shutil.rmtree(out, ignore_errors=True)
        argv = ["--threads", threads, "explain", "--recording", recording, "--model", model, "-o", out]
        launcher = [] if n == 1 else [mpiexec, "--oversubscribe", "--bind-to", "none", "-np", n]
        start = time.monotonic()
        ctx.run(argv, base / f"ranks-{n}.log", "ranks", env, launcher)
        wall = time.monotonic() - start
        j = json.loads((out / "explain.json").read_text())
        t = j.pop("time_s")
        j.pop("seconds")
        if t.get("ranks", 1) != n:
            return {"skipped": f"this build of ct-dic has no MPI (explain.json says {t.get('ranks', 1)} rank)"}
        batches = [int(line.split()[1]) for line in (base / f"ranks-{n}.log").read_text(errors="replace").splitlines()
                   if line.startswith("explain: ") and " dealt over " in line]
        runs.append({"ranks": n, "threads": threads, "wall_s": wall, "simulated": t["runs_simulated"],
                     "verdict": j["verdict"], "account": json.dumps(j, sort_keys=True), "batches": batches,
                     "command": ("mpirun --oversubscribe --bind-to none -np %d " % n if n > 1 else "") +
                                ctx.shown([ctx.bin] + argv)})
    first = runs[0]["account"]
    for x in runs:
        x["same"] = x.pop("account") == first
    return {"cores": cores, "case": RANKS_CASE, "runs": runs, "conceal": ctx.shown([ctx.bin] + conceal)}


def render_ranks(r):
    if "skipped" in r:
        return f"Not measured: {r['skipped']}.\n"
    runs, cores = r["runs"], r["cores"]
    base = runs[0]["wall_s"]
    lines = [
        f"A recording of the small model with `{r['case']}` concealed (`{r['conceal']}`), explained afresh "
        f"on 1, 2 and 3 MPI ranks of this machine ({cores} cores), one after the other, each with a work "
        "folder of its own. Ranks times threads beyond the cores are oversubscribed: they share the same "
        "cores, so they show the cost of dealing the runs, not a speed-up.",
        "",
        "| ranks | threads each | wall (s) | against 1 rank | runs simulated | explain.json as 1 rank's |",
        "|---|---|---|---|---|---|",
    ]
    for x in runs:
        over = " (oversubscribed)" if x["ranks"] * x["threads"] > cores else ""
        lines.append(f"| {x['ranks']}{over} | {x['threads']} | {x['wall_s']:.0f} | {base / x['wall_s']:.2f}× | "
                     f"{x['simulated']} | {'the same' if x['same'] else 'differs'} |")
    dealt = runs[1]["batches"] if len(runs) > 1 else []
    lines += ["", f"Verdict: {runs[0]['verdict']}. The batches the runs were dealt in, in order: "
                  f"{', '.join(str(b) for b in dealt)} runs ({sum(dealt)} in all; a batch of 1 is one of the fit's "
                  "runs, each depending on the last).", "",
              "Commands: " + "; ".join(f"`{x['command']}`" for x in runs), ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------
# The concealed explain cases

CONCEALED_CASES = ["rolling_resistance", "wall_friction", "pause_relaxation", "asperity_wear",
                   "hertz_compliance", "platen_tilt", "control"]


def step_concealed(ctx):
    base = ctx.work / "concealed"
    cases = base / "cases"
    stamp = base / ".stamp"
    kept = (ctx.reuse and stamp.exists() and stamp.read_text().strip() == ctx.stamp
            and (base / "rc").exists() and (base / "rc").read_text().strip() == "0")
    script = DATA / "concealed" / "run-cases.sh"
    if not kept:
        shutil.rmtree(cases, ignore_errors=True)
        base.mkdir(parents=True, exist_ok=True)
        stamp.write_text(ctx.stamp + "\n")
        with open(base / "log.txt", "w") as log:
            rc = subprocess.call(["sh", str(script), str(ctx.bin), str(cases), *CONCEALED_CASES],
                                 env=dict(os.environ, OMP_WAIT_POLICY="passive"),
                                 stdout=log, stderr=subprocess.STDOUT)
        (base / "rc").write_text(f"{rc}\n")
        if rc != 0:
            raise StepFailed(f"concealed: {ctx.rel(script)} exited with {rc}; see {base / 'log.txt'}")
    rows = []
    for line in (cases / "summary.md").read_text().splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 10:
            rows.append(dict(zip(("case", "hidden", "verdict", "named_first", "fitted", "error", "misfit",
                                  "pass", "seconds", "answer_misfit"), cells)))
    # Why a case was not concealed: conceal's own message, from the cases' log.
    current = None
    for line in (base / "log.txt").read_text(errors="replace").splitlines():
        if line.startswith("== "):
            current = line[3:].split(":", 1)[0]
        elif line.startswith("ct-dic: error: conceal:") and current:
            for row in rows:
                if row["case"] == current:
                    row["why"] = line[len("ct-dic: error: conceal: "):].replace(str(ctx.work), "WORK")
    if len(rows) != len(CONCEALED_CASES):
        raise StepFailed(f"concealed: {len(rows)} rows in {cases / 'summary.md'}, {len(CONCEALED_CASES)} cases")
    # Each case's interval and whether it holds the hidden value (explain.json's answer).
    for row in rows:
        explained = cases / row["case"] / "explain" / "explain.json"
        if not explained.exists():
            continue
        j = json.loads(explained.read_text())
        interval = (j.get("fit") or {}).get("interval")
        if interval:
            row["interval"] = interval
            row["holds"] = (j.get("answer") or {}).get("hidden_in_interval")
    return {"rows": rows, "command": f"data_synthetic/concealed/run-cases.sh ct-dic WORK/concealed/cases "
                                     f"{' '.join(CONCEALED_CASES)}"}


def render_concealed(r):
    lines = [
        "For each module of the physics catalogue, `ct-dic conceal` makes a recording of the model "
        "(`data_synthetic/concealed/model.toml`, a small box) on another packing with the module on at a "
        "value explain is not told, the grains' friction moved until the mean shear stress matches the "
        "model's; the control hides a wider grading, outside the catalogue. Each is explained against the "
        "model and scored against the answer.",
        "",
        "| case | hidden | verdict | named first | fitted | error | interval (68 %) | holds it | "
        "misfit before → after | pass |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    def number(text, form="{:.3g}"):
        try:
            return form.format(float(text))
        except ValueError:
            return text or "–"

    def yes(text):
        return {"true": "yes", "false": "no"}.get(text, text or "–")

    def interval(x):
        return f"{x['interval'][0]:.3g}–{x['interval'][1]:.3g}" if x.get("interval") else "–"

    for x in r["rows"]:
        misfit = " → ".join(number(v.strip()) for v in x["misfit"].split("->")) if x["misfit"] else "–"
        lines.append(f"| {x['case']} | `{x['hidden']}` | {x['verdict']} | {yes(x['named_first'])} | "
                     f"{number(x['fitted'])} | {number(x['error'].strip(), '{:+.0%}') if x['error'] else '–'} | "
                     f"{interval(x)} | {yes(str(x['holds']).lower()) if x.get('holds') is not None else '–'} | "
                     f"{misfit} | {yes(x['pass'])} |")
    passed = sum(x["pass"] == "true" for x in r["rows"])
    lines += ["", f"{passed} of {len(r['rows'])} cases pass. A case passes when the hidden module is named "
                  "first, fitted within 25 % of its value, and the mean runs' misfit is at least halved; the "
                  "control passes when it is not explained. The small box keeps the cases quick; its packings' "
                  "own scatter hides effects that a full-size box shows (`CONCEALED_MODEL=data_synthetic/"
                  "concealed/full.toml` runs the full-size cases, for hours on two cores)."]
    for x in r["rows"]:
        if x.get("why"):
            lines += ["", f"{x['case']}: {x['why']}"]
    lines += ["", f"Command: `{r['command']}`", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------
# How often explain's intervals hold the hidden value

COVERAGE_CASES = 40  # per scene and module


def step_coverage(ctx):
    harness = ctx.bin.parent / "ctdic_explain_coverage"
    if not harness.is_file():
        raise StepFailed(f"coverage: no {harness} (built with CTDIC_BUILD_BENCH)")
    base = ctx.work / "coverage"
    cases = base / "cases.jsonl"
    with open(base / "log.txt", "w") as log:
        rc = subprocess.call([str(harness), str(COVERAGE_CASES), str(cases)], stdout=log, stderr=subprocess.STDOUT)
    if rc != 0:
        raise StepFailed(f"coverage: {harness.name} exited with {rc}; see {base / 'log.txt'}")
    rows = [json.loads(line) for line in cases.read_text().splitlines() if line.strip()]
    result = coverage_result(rows)
    result["command"] = f"ctdic_explain_coverage {COVERAGE_CASES} WORK/coverage/cases.jsonl"
    return result


def coverage_result(rows):
    """The coverage tables from the harness's cases: an interval counts where the hidden module was
    named (the verdict); the truth's weight is over every case."""

    def tally(subset):
        named = [x for x in subset if x["verdict"] == x["module"]]
        held = [x for x in named if "interval" in x]
        return {"cases": len(subset), "named": len(named), "intervals": len(held),
                "within": sum(x["within"] for x in held), "within_wide": sum(x["within_wide"] for x in held),
                "truth_weight": statistics.fmean(x.get("weight", 0.0) for x in subset)}

    modules = sorted({x["module"] for x in rows})
    scenes = list(dict.fromkeys(x["scene"] for x in rows))
    return {"per_module": {m: tally([x for x in rows if x["module"] == m]) for m in modules},
            "per_scene": {s: tally([x for x in rows if x["scene"] == s]) for s in scenes},
            "all": tally(rows), "level": rows[0]["level"], "per_scene_and_module": len(rows) // max(1, len(modules) * len(scenes))}


def render_coverage(r):
    def share(a, b):
        return f"{100.0 * a / b:.0f} %" if b else "–"

    def table(title, groups):
        out = [f"| {title} | cases | named | intervals | hold the value | twice as wide hold it | "
               "the truth's weight |", "|---|---|---|---|---|---|---|"]
        for name, t in groups:
            out.append(f"| {name} | {t['cases']} | {t['named']} | {t['intervals']} | "
                       f"{share(t['within'], t['intervals'])} | {share(t['within_wide'], t['intervals'])} | "
                       f"{t['truth_weight']:.3f} |")
        return out

    level = 100.0 * r["level"]
    lines = [
        f"Explain's interval is meant to hold the value the recording's physics has with probability "
        f"{level:.1f} % (one standard deviation either side of a normal estimate); twice as wide it should "
        f"hold it 95.4 % of the time. The harness (`tests/bench/explain_coverage.cpp`) manufactures "
        f"recordings whose hidden value is known: each module of the catalogue hidden at a value drawn "
        f"between 35 % and 80 % of the way from its default to its strong end, the friction moved by up to "
        f"4°, on a packing of its own, against a model whose four packings are drawn afresh for each case. "
        f"{r['per_scene_and_module']} cases per module in each of five scenes: *independent* (each "
        f"observable scatters on its own between packings), *correlated* (the scatter in three smooth modes "
        f"along the observables), *trade-off* (the module's effect grows with the friction), *chaotic* (each "
        f"run's chaos half the packings' scatter) and *look-alike* (modules in pairs whose patterns have a "
        f"cosine of 0.99). The truth's weight is the mean over the cases of the weight explain gives the "
        f"hidden module; where the runs tell the modules apart it is 1.",
        "",
        *table("module", r["per_module"].items()),
        "",
        *table("scene", r["per_scene"].items()),
        "",
        *table("all", [("all", r["all"])]),
        "",
        f"Command: `{r['command']}`",
        "",
    ]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------
# The DEM against the study


STUDY_CASES = [("sand", "No. 3 silica sand"), ("mix20", "20 % tire chips"),
               ("mix50", "50 % tire chips"), ("tire", "tire chips")]
RUNNING_MEAN_MM = 0.5


def read_curve(path):
    """The moving rows of curves.csv (pauses for the scans left out): displacement, stress, rise."""
    rows = []
    with open(path) as f:
        for row in csv.DictReader(f):
            if row.get("paused", "0") == "1":
                continue
            rows.append((float(row["shear_disp_mm"]), float(row["shear_stress_kpa"]),
                         float(row["vertical_disp_mm"])))
    if len(rows) < 3:
        raise StepFailed(f"{path}: fewer than three rows of shearing")
    return rows


def running_mean(rows, window):
    """(displacement, mean stress over the rows within window/2) where the window fits in the test."""
    end = rows[-1][0]
    out = []
    for d, _, _ in rows:
        if d - window / 2 < -1e-9 or d + window / 2 > end + 1e-9:
            continue
        near = [s for e, s, _ in rows if abs(e - d) <= window / 2 + 1e-9]
        out.append((d, statistics.fmean(near)))
    return out


def at(rows, d, column):
    """Linear interpolation of a column (1 stress, 2 vertical) at displacement d."""
    for (d0, *v0), (d1, *v1) in zip(rows, rows[1:]):
        if d0 <= d <= d1:
            t = 0.0 if d1 == d0 else (d - d0) / (d1 - d0)
            return v0[column - 1] + t * (v1[column - 1] - v0[column - 1])
    return None


def curve_figures(sim):
    rows = read_curve(sim / "curves.csv")
    smooth = running_mean(rows, RUNNING_MEAN_MM)
    peak_d, peak = max(smooth, key=lambda p: p[1])
    end_d, end_stress = smooth[-1]
    # Where a broad peak is first nearly reached: steadier between packings than the maximum itself.
    reach = next(d for d, m in smooth if m >= 0.95 * peak)
    summary = json.loads((sim / "summary.json").read_text())
    return {
        "peak_kpa": peak,
        "peak_at_mm": peak_d,
        "reach_95_mm": reach,
        "smooth": [(round(d, 4), round(m, 3)) for d, m in smooth],
        "end_mm": end_d,
        "stress_end_kpa": end_stress,
        "vertical_2_5_mm": at(rows, 2.5, 2),
        "vertical_8_mm": at(rows, 8.0, 2) if rows[-1][0] >= 8.0 - 1e-9 else None,
        "void_ratio": summary["void_ratio_consolidated"],
        "clumps": summary["clumps"],
        "wall_s": summary["wall_seconds"],
        "energy_error": summary["energy_j"]["balance_relative_error"],
    }


ENSEMBLE = 3       # packings that must complete for each case
MAX_SEEDS = 6      # seeds tried at most, in order, until that many complete


def run_argv(config, out, seed, sets):
    argv = ["--threads", "1", "simulate", config, "-o", out, "--force", "--set", f"seed={seed}"]
    for s in sets:
        argv += ["--set", s]
    return argv


def simulate_ensemble(ctx, step, cases):
    """cases: (name, config, [--set ...]). Each case runs on seeds 1, 2, ... until ENSEMBLE runs have
    completed (MAX_SEEDS at most), single-threaded, ctx.jobs at once. A run that stops (a summary.json
    with complete false) is kept as a failure, with its message, and the next seed is tried."""
    base = ctx.work / step

    def one(name, config, seed, sets):
        out = base / f"{name}-seed{seed}"
        argv = run_argv(config, out, seed, sets)
        # A run this binary made with these arguments is kept: an interrupted step goes on.
        stamp = out / "validation-stamp.txt"
        made = f"{ctx.stamp} {' '.join(map(str, argv))}"
        log = base / f"{name}-seed{seed}.log"
        if not (ctx.reuse and stamp.exists() and stamp.read_text() == made):
            try:
                ctx.run(argv, log, step)
            except StepFailed:
                summary = out / "summary.json"
                if not summary.exists() or json.loads(summary.read_text()).get("complete", True):
                    raise  # not a simulation that stopped: the step fails
            stamp.write_text(made)
        summary = json.loads((out / "summary.json").read_text())
        if not summary.get("complete", False):
            rows = read_curve(out / "curves.csv")
            message = log.read_text(errors="replace").strip().splitlines()[-1] if log.exists() else ""
            return {"name": name, "seed": seed, "failed": message.replace("ct-dic: error: ", ""),
                    "stopped_at_mm": rows[-1][0]}
        figures = curve_figures(out)
        figures.update({"name": name, "seed": seed})
        return figures

    done = {name: [] for name, _, _ in cases}
    failed = []
    next_seed = {name: 1 for name, _, _ in cases}
    while True:
        batch = []
        for name, config, sets in cases:
            missing = ENSEMBLE - len(done[name])
            for _ in range(max(missing, 0)):
                if next_seed[name] > MAX_SEEDS:
                    break
                batch.append((name, config, next_seed[name], sets))
                next_seed[name] += 1
        if not batch:
            break
        for r in parallel(ctx, [lambda b=b: one(*b) for b in batch]):
            (failed if "failed" in r else done[r["name"]]).append(r)
    short = [n for n, runs in done.items() if len(runs) < ENSEMBLE]
    if short:
        raise StepFailed(f"{step}: fewer than {ENSEMBLE} packings completed for {', '.join(short)} "
                         f"in {MAX_SEEDS} seeds; see {ctx.rel(base)}")
    commands = {name: ctx.shown([ctx.bin] + run_argv(config, base / f"{name}-seedS", "S", sets)[2:])
                for name, config, sets in cases}
    return {"runs": [r for runs in done.values() for r in runs], "failed": failed, "commands": commands}


def step_dem_study(ctx):
    cases = [(case, DATA / "configs" / f"{case}.toml", []) for case, _ in STUDY_CASES]
    return simulate_ensemble(ctx, "dem_study", cases)


# The variants of the sand case that might move its peak, sheared 5 mm (the study's peak is at 2.5).
PEAK_DISTANCE_MM = 5.0
PEAK_VARIANTS = [
    ("as shipped (e = 0.70)", "base", []),
    ("denser: e = 0.60", "e060", ["packing.void_ratio=0.6"]),
    ("looser: e = 0.80", "e080", ["packing.void_ratio=0.8"]),
    ("contacts 10× softer (E = 2.24·10⁸ Pa)", "k01", ["sand.stiffness_modulus_pa=2.24e8"]),
    ("contacts 100× softer (E = 2.24·10⁷ Pa)", "k001", ["sand.stiffness_modulus_pa=2.24e7"]),
    ("box 30 × 30 mm", "box30", ["box.width_mm=30", "box.depth_mm=30"]),
]


def step_dem_peak(ctx):
    distance = [f"shear.distance_mm={PEAK_DISTANCE_MM}", "shear.scan_points_mm=[0.0, 1.0, 2.5, 5.0]"]
    cases = [(key, DATA / "configs" / "sand.toml", sets + distance) for _, key, sets in PEAK_VARIANTS]
    return simulate_ensemble(ctx, "dem_peak", cases)


def mean_curve_peak(runs):
    """The peak of the packings' mean running-mean curve and where it is: the model's curve, its
    packings' chaos averaged out, where a single run's peak moves by millimetres."""
    curves = [dict((round(d, 3), m) for d, m in x["smooth"]) for x in runs]
    common = sorted(set.intersection(*(set(c) for c in curves)))
    mean = [(d, statistics.fmean(c[d] for c in curves)) for d in common]
    d, m = max(mean, key=lambda p: p[1])
    return m, d


def render_failures(r):
    if not r.get("failed"):
        return []
    lines = ["", "Runs that stopped, and were replaced by the next seed:", ""]
    for f in sorted(r["failed"], key=lambda x: (x["name"], x["seed"])):
        lines.append(f"- {f['name']}, seed {f['seed']}: stopped at {f['stopped_at_mm']:.2f} mm of shear: "
                     f"{f['failed']}")
    return lines


def by_name(result):
    groups = {}
    for r in result["runs"]:
        groups.setdefault(r["name"], []).append(r)
    return groups


def render_dem_study(r):
    g = by_name(r)
    lines = [
        "Each case of the study's Table 2 through the full 8 mm test, as shipped, on "
        f"{ENSEMBLE} packings: seeds 1, 2, … (`--set seed=S`) until {ENSEMBLE} runs have completed. Peak: "
        f"the largest running mean of the shear stress over {RUNNING_MEAN_MM} mm of shear (the pauses for the "
        "scans left out); vertical displacement up positive. Mean ± SD over the packings.",
        "",
        "| case | void ratio | peak (kPa) | at (mm) | 95 % of the peak first at (mm) | the mean curve's peak "
        "(kPa) at (mm) | stress at the end (kPa) | vertical at 2.5 mm (mm) | vertical at 8 mm (mm) | energy "
        "balance error | wall time of a run (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for case, label in STUDY_CASES:
        runs = g.get(case, [])
        lines.append(
            f"| {label} | {pm([x['void_ratio'] for x in runs], 3)} | {pm([x['peak_kpa'] for x in runs], 1)} | "
            f"{pm([x['peak_at_mm'] for x in runs], 2)} | {pm([x['reach_95_mm'] for x in runs], 2)} | "
            "{:.1f} at {:.2f} | ".format(*mean_curve_peak(runs)) +
            f"{pm([x['stress_end_kpa'] for x in runs], 1)} | "
            f"{pm([x['vertical_2_5_mm'] for x in runs], 3)} | {pm([x['vertical_8_mm'] for x in runs], 3)} | "
            f"{max(abs(x['energy_error']) for x in runs):.1e} at most | {pm([x['wall_s'] for x in runs], 0)} |")
    lines.append("")
    for case, label in STUDY_CASES:
        runs = sorted(g.get(case, []), key=lambda x: x["seed"])
        lines.append(f"- {label}, packing by packing: peaks of " + ", ".join(
            f"{x['peak_kpa']:.0f} kPa at {x['peak_at_mm']:.2f} mm (seed {x['seed']})" for x in runs) + ".")
    lines += render_failures(r)
    lines += ["", "Commands (S the seed):", ""]
    lines += [f"- `{c}`" for c in r["commands"].values()]
    return "\n".join(lines) + "\n"


def study_findings(r):
    """The study's findings, each with what the ensemble shows and whether it holds."""
    g = by_name(r)
    m = {case: {k: mean_sd([x[k] for x in g[case]])[0] for k, v in g[case][0].items()
                if isinstance(v, (int, float))}
         for case, _ in STUDY_CASES}
    sand, mix20, mix50, tire = m["sand"], m["mix20"], m["mix50"], m["tire"]
    sand_range = (min(x["peak_at_mm"] for x in g["sand"]), max(x["peak_at_mm"] for x in g["sand"]))
    rows = []
    rows.append(("Sand peaks at 140 kPa at 2.5 mm",
                 f"{sand['peak_kpa']:.0f} kPa at {sand['peak_at_mm']:.2f} mm",
                 ("the stress, within 15 %" if abs(sand['peak_kpa'] / 140 - 1) <= 0.15 else "not the stress")
                 + ("; the displacement within 0.5 mm" if abs(sand['peak_at_mm'] - 2.5) <= 0.5 else
                    "; 2.5 mm lies among the packings' peaks ({:.2f}–{:.2f} mm), not at their mean".format(
                        *sand_range) if sand_range[0] <= 2.5 <= sand_range[1] else
                    "; not the displacement at peak")))
    rows.append(("Sand dilates",
                 f"{sand['vertical_2_5_mm']:+.2f} mm at 2.5 mm, {sand['vertical_8_mm']:+.2f} mm at 8 mm",
                 "yes" if sand['vertical_8_mm'] > 0 else "no"))
    hardening = tire['peak_at_mm'] >= tire['end_mm'] - 1.0 or tire['stress_end_kpa'] >= 0.95 * tire['peak_kpa']
    rows.append(("Tire chips harden monotonically, without a peak",
                 f"largest running mean {tire['peak_kpa']:.0f} kPa at {tire['peak_at_mm']:.1f} mm, "
                 f"{tire['stress_end_kpa']:.0f} kPa at the end",
                 "yes" if hardening else
                 f"no: the largest running mean at {tire['peak_at_mm']:.1f} mm, then "
                 f"{tire['stress_end_kpa'] / tire['peak_kpa']:.0%} of it at the end"))
    rows.append(("Tire chips contract", f"{tire['vertical_8_mm']:+.2f} mm at 8 mm",
                 "yes" if tire['vertical_8_mm'] < 0 else "no"))
    between = all(min(sand[k], tire[k]) <= mix20[k] <= max(sand[k], tire[k])
                  for k in ("peak_kpa", "vertical_8_mm"))
    rows.append(("20 % lies between sand and tire chips",
                 f"peak {mix20['peak_kpa']:.0f} kPa, {mix20['vertical_8_mm']:+.2f} mm at 8 mm",
                 "yes, in peak and in dilatancy" if between else "not in both peak and dilatancy"))

    early = mix20['vertical_2_5_mm'] / mix20['vertical_8_mm'] if mix20['vertical_8_mm'] > 0 else None
    rows.append(("20 % expands once the shear passes 2.5 mm",
                 f"{mix20['vertical_2_5_mm']:+.2f} mm at 2.5 mm, {mix20['vertical_8_mm']:+.2f} mm at 8 mm",
                 "no: it does not expand" if early is None else
                 "yes" if early <= 0.25 else f"no: {early:.0%} of its rise by 8 mm comes before 2.5 mm"))

    def nearer_tire(k):
        return abs(mix50[k] - tire[k]) < abs(mix50[k] - sand[k])

    near = [n for k, n in (("peak_kpa", "peak"), ("peak_at_mm", "the displacement at peak"),
                           ("vertical_8_mm", "dilatancy")) if nearer_tire(k)]
    rows.append(("50 % is close to tire chips",
                 f"peak {mix50['peak_kpa']:.0f} kPa at {mix50['peak_at_mm']:.1f} mm, "
                 f"{mix50['vertical_8_mm']:+.2f} mm at 8 mm",
                 "nearer tire chips than sand in " + (", ".join(near) if near else "nothing")))
    rows.append(("The study's DEM over-estimated the sand's dilatancy against its experiment",
                 f"this DEM's sand rises {sand['vertical_8_mm']:+.2f} mm by 8 mm",
                 "cannot be told from the study's text: its curves are in figures only"))
    return rows


def render_findings(r):
    lines = ["Each finding beside the ensemble's means. The criteria are the generator's: a peak within 15 % "
             "and 0.5 mm, or among the packings' peaks; \"between\" in both the peak and the vertical "
             "displacement at 8 mm; \"hardening\", the largest running mean in the last millimetre or a final "
             "stress within 5 % of it; \"expands once past 2.5 mm\", at most a quarter of the rise by 8 mm "
             "before 2.5 mm.", "",
             "| the study found | the ensemble's means | reproduced |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in study_findings(r)]
    return "\n".join(lines) + "\n"


def shift(base_runs, runs, key):
    """The shift of the mean of `key` from the base's, its standard error, and whether it is beyond 2 SE."""
    (mb, sb), (mv, sv) = mean_sd([x[key] for x in base_runs]), mean_sd([x[key] for x in runs])
    se = math.sqrt(sb * sb / len(base_runs) + sv * sv / len(runs))
    return mv - mb, se, abs(mv - mb) > 2 * se


def peak_shifts(r):
    g = by_name(r)
    out = []
    for label, key, _ in PEAK_VARIANTS[1:]:
        d, se, beyond = shift(g["base"], g[key], "peak_at_mm")
        dp, sep, beyond_p = shift(g["base"], g[key], "peak_kpa")
        out.append(f"{label}: the peak {d:+.2f} mm (SE {se:.2f}; "
                   f"{'beyond' if beyond else 'within'} the scatter), {dp:+.1f} kPa (SE {sep:.1f}; "
                   f"{'beyond' if beyond_p else 'within'} the scatter)")
    return out


def render_dem_peak(r):
    g = by_name(r)
    lines = [
        f"The sand case sheared {PEAK_DISTANCE_MM} mm on {ENSEMBLE} packings (seeds as above), one thing "
        "changed at a time. Mean ± SD over the packings.",
        "",
        "| variant | clumps | void ratio | peak (kPa) | at (mm) | 95 % of the peak first at (mm) | "
        "the mean curve's peak (kPa) at (mm) | shift of the peak (mm) | vertical at 2.5 mm (mm) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, key, _ in PEAK_VARIANTS:
        runs = g[key]
        lines.append(f"| {label} | {round(mean_sd([x['clumps'] for x in runs])[0])} | "
                     f"{pm([x['void_ratio'] for x in runs], 3)} | {pm([x['peak_kpa'] for x in runs], 1)} | "
                     f"{pm([x['peak_at_mm'] for x in runs], 2)} | {pm([x['reach_95_mm'] for x in runs], 2)} | "
                     "{:.1f} at {:.2f} | ".format(*mean_curve_peak(runs)) +
                     f"{shift(g['base'], runs, 'peak_at_mm')[0]:+.2f} | "
                     f"{pm([x['vertical_2_5_mm'] for x in runs], 3)} |")
    lines += ["", "Each variant against the shipped config: the shift of the mean displacement at peak, and "
                  "whether it stands beyond twice its standard error from the packings' scatter.", ""]
    lines += [f"- {text}" for text in peak_shifts(r)]
    lines += render_failures(r)
    lines += ["", "Commands (S the seed):", ""]
    lines += [f"- `{c}`" for c in r["commands"].values()]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------------
# Driver

STEPS = {
    "build": step_build,
    "dvc_manufactured": step_dvc_manufactured,
    "dvc_real": step_dvc_real,
    "validate": step_validate,
    "dem_study": step_dem_study,
    "dem_peak": step_dem_peak,
    "concealed": step_concealed,
    "coverage": step_coverage,
    "ranks": step_ranks,
    "speed": step_speed,  # last: nothing else running
}


def run_step(ctx, name):
    folder = ctx.work / name
    saved = folder / "result.json"
    if ctx.reuse and saved.exists() and name != "build":  # the build is read anew every time
        kept = json.loads(saved.read_text())
        if kept.get("stamp") == ctx.stamp:
            print(f"validation: {name}: figures kept from {ctx.rel(saved)}", file=sys.stderr)
            return kept["result"]
    print(f"validation: {name}: running", file=sys.stderr)
    start = time.monotonic()
    folder.mkdir(parents=True, exist_ok=True)
    try:
        result = STEPS[name](ctx)
    except StepFailed:
        raise
    except Exception as e:  # a figure missing from what ct-dic wrote, a file not there
        raise StepFailed(f"{name}: {type(e).__name__}: {e}") from e
    tmp = saved.with_suffix(".tmp")
    tmp.write_text(json.dumps({"stamp": ctx.stamp, "result": result}, indent=1))
    os.replace(tmp, saved)
    print(f"validation: {name}: done in {time.monotonic() - start:.0f} s", file=sys.stderr)
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ct-dic", default=str(ROOT / "build" / "bin" / "ct-dic"))
    parser.add_argument("--work", default=str(ROOT / "build" / "validation"))
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="simulations at once")
    parser.add_argument("--reuse", action="store_true", help="keep the figures of steps the same binary ran")
    parser.add_argument("--steps", help="run only these steps (comma-separated); the document is not written")
    parser.add_argument("--out", default=str(ROOT / "docs" / "validation.md"))
    args = parser.parse_args()
    names = list(STEPS)
    if args.steps:
        names = args.steps.split(",")
        unknown = [n for n in names if n not in STEPS]
        if unknown:
            parser.error(f"unknown step(s) {', '.join(unknown)}; the steps: {', '.join(STEPS)}")
    # Jobs side by side: OpenMP's waiting threads must sleep, or each takes the others' cores.
    os.environ["OMP_WAIT_POLICY"] = "passive"
    if not Path(args.ct_dic).is_file():
        parser.error(f"no ct-dic at {args.ct_dic}: build it first (tools/setup.sh), or pass --ct-dic")
    ctx = Context(args)
    results = {}
    try:
        for name in names:
            results[name] = run_step(ctx, name)
    except StepFailed as e:
        print(f"validation: step {e}", file=sys.stderr)
        print(f"validation: {args.out} left as it was", file=sys.stderr)
        return 1
    if args.steps:
        print("validation: some steps only: the document is not written", file=sys.stderr)
        return 0
    try:
        text = render(results)
    except StepFailed as e:
        print(f"validation: {e}", file=sys.stderr)
        print(f"validation: {args.out} left as it was", file=sys.stderr)
        return 1
    out = Path(args.out)
    tmp = out.with_suffix(".md.tmp")
    tmp.write_text(text)
    os.replace(tmp, out)
    print(f"validation: wrote {out}", file=sys.stderr)
    return 0


def render(results):
    parts = [
        "# Validation",
        "",
        "<!-- Written by tools/validation/generate.py; edit the script, not this file. -->",
        "",
        "Every figure on this page was measured by `tools/validation/generate.py`, which runs the "
        "commands shown under each table and writes this page only when all of them have succeeded. "
        "WORK is its work folder (`--work`, default `build/validation`). Run it again after a change "
        "that may move a figure; it takes a few hours on two cores.",
        "",
        render_build(results["build"]),
        "## DVC accuracy on manufactured scans",
        "",
        render_dvc_manufactured(results["dvc_manufactured"]),
        "## DVC on a real pair",
        "",
        render_dvc_real(results["dvc_real"]),
        "## The measurement chain against a DEM's exact motion (`ct-dic validate`)",
        "",
        render_validate(results["validate"]),
        "## The DEM against the study",
        "",
        "### The four cases as an ensemble",
        "",
        render_dem_study(results["dem_study"]),
        "### The study's findings",
        "",
        render_findings(results["dem_study"]),
        "### What moves the sand's peak",
        "",
        render_dem_peak(results["dem_peak"]),
        render_peak_discussion(results["dem_study"], results["dem_peak"]),
        "## Explain on concealed recordings",
        "",
        render_concealed(results["concealed"]),
        "## How often explain's intervals hold the hidden value",
        "",
        render_coverage(results["coverage"]),
        "## Explain over MPI ranks",
        "",
        render_ranks(results["ranks"]),
        "## Speed",
        "",
        render_speed(results["speed"]),
    ]
    return "\n".join(parts)


def render_peak_discussion(study, peak):
    """The reading of the tables above. Each sentence comes with the condition on the figures that
    makes it true; a run whose figures no longer meet one fails, so the page never says what its
    tables do not show."""
    sand = by_name(study)["sand"]
    g = by_name(peak)

    def mean(key, name):
        return mean_sd([x[key] for x in g[name]])[0]

    at = {name: mean("peak_at_mm", name) for name in g}
    kpa = {name: mean("peak_kpa", name) for name in g}
    spread = max(x["peak_at_mm"] for x in sand) - min(x["peak_at_mm"] for x in sand)
    claims = [
        ("A single run's peak says little about the model. The shipped sand's packings peak millimetres "
         "apart, and the mean of their curves peaks lower than any one of them: in a box ten grains wide "
         "the band forms, slips and re-forms differently in each packing.",
         spread > 1.0 and mean_curve_peak(sand)[0] < min(x["peak_kpa"] for x in sand)),
        ("Density moves the peak: the denser packing peaks earlier and higher, beyond the packings' "
         "scatter; the looser one peaks later and lower on average, within it, and dilates far less "
         "before 2.5 mm.",
         at["e060"] < at["base"] < at["e080"] and kpa["e060"] > kpa["base"] > kpa["e080"]
         and shift(g["base"], g["e060"], "peak_at_mm")[2] and shift(g["base"], g["e060"], "peak_kpa")[2]
         and not shift(g["base"], g["e080"], "peak_at_mm")[2]
         and mean("vertical_2_5_mm", "e080") < 0.5 * mean("vertical_2_5_mm", "base")),
        ("The study's own density cannot be reached in this box (radius expansion jams between void ratios "
         "of about 0.55 and 0.6), and the density nearest it peaks earlier, not later, and far above the "
         "study's 140 kPa, which its experiment measured on an 80 mm specimen.",
         at["e060"] < at["base"] and kpa["e060"] > 1.3 * 140),
        ("A wider box lowers the peak and narrows the packings' scatter (more grains across the band), "
         "but does not move the peak later.",
         kpa["box30"] < kpa["base"]
         and mean_sd([x["peak_at_mm"] for x in g["box30"]])[1] < mean_sd([x["peak_at_mm"] for x in g["base"]])[1]
         and at["box30"] <= at["base"] + 2 * shift(g["base"], g["box30"], "peak_at_mm")[1]),
        ("Softer contacts lower the peak and make the packings agree, without moving the peak beyond "
         "their scatter. Table 4 prints the moduli in \"N/mm³\"; read as a modulus in Pa (used here) the "
         "sand's contacts are stiff enough that the elastic part of the displacement to peak is small. "
         "Read as N/m³ times R², the tire chips' contacts would be so soft that the normal stress alone "
         "would press them through one another, so that reading cannot be the study's.",
         kpa["k001"] < kpa["base"] and not shift(g["base"], g["k001"], "peak_at_mm")[2]
         and mean_sd([x["peak_at_mm"] for x in g["k001"]])[1] < mean_sd([x["peak_at_mm"] for x in g["base"]])[1]),
    ]
    claims.append((
        "So the sand's peak stress and its dilation are the study's, and the study's peak displacement lies "
        "among the shipped packings' peaks; the change tried that brings their mean nearest to it is a "
        "looser packing, which costs the sand most of its dilation before the peak. The displacement at "
        "peak is a limit of a box this size and of its packing, not a defect found in the model"
        + ("; the runs that stopped, above, are one (not yet fixed)." if study.get("failed") else "."),
        max(at, key=lambda n: -abs(at[n] - 2.5)) == "e080"
        and mean("vertical_2_5_mm", "e080") < 0.5 * mean("vertical_2_5_mm", "base")
        and min(x["peak_at_mm"] for x in sand) <= 2.5 <= max(x["peak_at_mm"] for x in sand)
        and abs(mean_sd([x["peak_kpa"] for x in sand])[0] / 140 - 1) <= 0.15))
    broken = [text for text, holds in claims if not holds]
    if broken:
        raise StepFailed("render: a sentence of the peak's discussion no longer holds: " + broken[0][:120])
    return "\n".join(["", *(text + "\n" for text, _ in claims)])


if __name__ == "__main__":
    sys.exit(main())
