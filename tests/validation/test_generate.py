"""Checks of tools/validation/generate.py's reading of DEM curves, on curves these tests make."""

import csv
import json
import sys
import tempfile
import unittest
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "validation"))
import generate  # noqa: E402


def write_run(folder, rows, void_ratio=0.7):
    """A simulate output folder: curves.csv from (displacement, stress, vertical, paused) rows."""
    folder.mkdir(parents=True)
    with open(folder / "curves.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "shear_disp_mm", "shear_stress_kpa", "normal_stress_kpa", "vertical_disp_mm",
                    "upper_wall_vertical_kn", "lower_box_force_kn", "upper_box_rise_mm", "paused",
                    "platen_tilt_rad"])
        for i, (d, s, v, p) in enumerate(rows):
            w.writerow([i * 1e-3, d, s, 100.0, v, 0, 0, 0, p, 0])
    (folder / "summary.json").write_text(json.dumps({
        "void_ratio_consolidated": void_ratio, "clumps": 100, "wall_seconds": 1.0,
        "energy_j": {"balance_relative_error": 1e-3}, "lost_clumps": 0}))


def tent(apex, peak=140.0, slope=40.0, end=8.0, step=0.05):
    n = int(round(end / step))
    return [(i * step, peak - slope * abs(i * step - apex), 0.1 * i * step, 0) for i in range(n + 1)]


def triangle(peak_at, peak=140.0, end=8.0, step=0.05):
    rows = []
    n = int(round(end / step))
    for i in range(n + 1):
        d = i * step
        s = peak * d / peak_at if d <= peak_at else peak - 40.0 * (d - peak_at) / (end - peak_at)
        rows.append((d, s, 0.1 * d, 0))
    return rows


class CurveFigures(unittest.TestCase):
    def test_peak_of_the_running_mean_and_where_it_is(self):
        with tempfile.TemporaryDirectory() as tmp:
            run = Path(tmp) / "run"
            write_run(run, tent(2.5))
            f = generate.curve_figures(run)
        # The running mean over 0.5 mm of a symmetric tent peaks at its apex, below it by the slope
        # times the rows' mean distance from the apex (11 rows 0.05 mm apart).
        self.assertAlmostEqual(f["peak_at_mm"], 2.5, places=6)
        self.assertAlmostEqual(f["peak_kpa"], 140.0 - 40.0 * 1.5 / 11, places=6)
        self.assertAlmostEqual(f["vertical_2_5_mm"], 0.25, places=6)
        self.assertAlmostEqual(f["vertical_8_mm"], 0.8, places=6)
        self.assertLess(f["reach_95_mm"], 2.5)

    def test_the_pauses_are_left_out(self):
        rows = triangle(2.5)
        # A scan pause at 1 mm whose stress relaxes to nothing: it must not move the peak nor the mean.
        at = next(i for i, r in enumerate(rows) if abs(r[0] - 1.0) < 1e-9)
        rows[at + 1:at + 1] = [(1.0, 0.0, 0.1, 1)] * 20
        with tempfile.TemporaryDirectory() as tmp:
            write_run(Path(tmp) / "a", rows)
            write_run(Path(tmp) / "b", triangle(2.5))
            paused = generate.curve_figures(Path(tmp) / "a")
            plain = generate.curve_figures(Path(tmp) / "b")
        self.assertEqual(paused["peak_kpa"], plain["peak_kpa"])

    def test_the_mean_curve_peaks_where_the_packings_agree(self):
        with tempfile.TemporaryDirectory() as tmp:
            runs = []
            for k, apex in enumerate((1.5, 2.5, 3.5)):
                write_run(Path(tmp) / str(k), triangle(apex))
                runs.append(generate.curve_figures(Path(tmp) / str(k)))
        peak, at = generate.mean_curve_peak(runs)
        self.assertGreaterEqual(at, 1.5)
        self.assertLessEqual(at, 3.5)
        self.assertLess(peak, min(r["peak_kpa"] for r in runs))


class Findings(unittest.TestCase):
    def test_a_hardening_curve_without_a_peak_is_called_so(self):
        rise = [(i * 0.05, 20.0 + 4.0 * i * 0.05, -0.05 * i * 0.05, 0) for i in range(161)]
        with tempfile.TemporaryDirectory() as tmp:
            runs = []
            for case, rows in (("sand", triangle(1.0, 150.0)), ("mix20", triangle(2.0, 120.0)),
                               ("mix50", triangle(5.0, 80.0)), ("tire", rise)):
                for seed in (1, 2):
                    write_run(Path(tmp) / f"{case}{seed}", rows)
                    f = generate.curve_figures(Path(tmp) / f"{case}{seed}")
                    f.update({"name": case, "seed": seed})
                    runs.append(f)
        rows = {a: c for a, _, c in generate.study_findings({"runs": runs, "commands": {}})}
        self.assertEqual(rows["Tire chips harden monotonically, without a peak"], "yes")
        self.assertEqual(rows["Tire chips contract"], "yes")
        self.assertEqual(rows["Sand dilates"], "yes")
        self.assertIn("not the displacement", rows["Sand peaks at 140 kPa at 2.5 mm"])
        self.assertTrue(rows["20 % lies between sand and tire chips"].startswith("yes"))

    def test_the_ranks_table_labels_oversubscribed_runs_and_a_differing_account(self):
        run = {"threads": 1, "simulated": 28, "verdict": "platen_tilt", "command": "ct-dic explain", "same": True,
               "batches": [3, 9, 1]}
        r = {"cores": 2, "case": "physics.platen_tilt.stiffness_nm_per_rad=5", "conceal": "ct-dic conceal",
             "runs": [dict(run, ranks=1, threads=2, wall_s=200.0), dict(run, ranks=2, wall_s=100.0),
                      dict(run, ranks=3, wall_s=250.0, same=False)]}
        text = generate.render_ranks(r)
        rows = [line for line in text.splitlines() if line.startswith("| ")][1:]
        self.assertEqual(len(rows), 3)
        self.assertTrue(rows[0].startswith("| 1 | 2 | 200 | 1.00× |"), rows[0])
        self.assertTrue(rows[1].startswith("| 2 | 1 | 100 | 2.00× |"), rows[1])
        self.assertIn("| 3 (oversubscribed) | 1 | 250 | 0.80× |", rows[2])
        self.assertTrue(rows[2].endswith("differs |"), rows[2])
        self.assertIn("3, 9, 1 runs (13 in all", text)
        self.assertEqual(generate.render_ranks({"skipped": "mpirun is not installed"}),
                         "Not measured: mpirun is not installed.\n")



class Coverage(unittest.TestCase):
    def test_intervals_count_only_where_the_module_was_named(self):
        def case(scene, module, verdict, within, wide, weight=1.0, interval=True):
            x = {"scene": scene, "module": module, "verdict": verdict, "weight": weight, "level": 0.6827}
            if interval:
                x.update({"interval": [0, 1], "within": within, "within_wide": wide})
            return x

        rows = [case("a", "m", "m", True, True), case("a", "m", "m", False, True),
                case("a", "m", "other", True, True, weight=0.2), case("b", "m", "m", True, True, interval=False),
                case("a", "n", "n", False, False), case("b", "n", "n", True, True)]
        r = generate.coverage_result(rows)
        self.assertEqual(r["per_module"]["m"], {"cases": 4, "named": 3, "intervals": 2, "within": 1,
                                                "within_wide": 2, "truth_weight": 0.8})
        self.assertEqual(r["per_scene"]["b"]["intervals"], 1)
        self.assertEqual(r["all"]["within"], 2)
        self.assertEqual(r["per_scene_and_module"], 1)
        self.assertEqual(r["level"], 0.6827)
        text = generate.render_coverage(dict(r, command="x"))
        self.assertIn("| m | 4 | 3 | 2 | 50 % | 100 % | 0.800 |", text)


if __name__ == "__main__":
    unittest.main()
