// ct-dic explain refuses a bad recording before it writes anything: a missing scan, a spacing that
// disagrees with the experiment file, curves whose displacement goes back, an unknown frame. ct-dic
// conceal hides a module in the stress curve by the friction; explain finds the model on another
// packing of itself no significant mismatch, and runs an answer it is given; a platen free to tilt is
// named and its stiffness fitted from the scans' tilt.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "dem/explain.hpp"
#include "dem/grains.hpp"
#include "dem/state_io.hpp"
#include "golden.hpp"
#include "test_support.hpp"

namespace {

namespace fs = std::filesystem;
using ctdic_test::RunCtDic;

const std::string kSeries = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/shear-series";
const std::string kConfig = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/configs/small-series.toml";

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

TEST(CtDicExplain, RefusesABadRecordingNamingWhatIsWrongAndWritesNothing) {
  ctdic_test::TempDir tmp;
  const std::string rec = tmp.file("rec");
  ASSERT_EQ(RunCtDic("render '" + kSeries + "/simulation' -o '" + rec + "' --imaging '" + kSeries + "/imaging.toml'")
                .exit_code,
            0);
  const std::string experiment = Slurp(rec + "/experiment.toml");
  const auto explain = [&](const std::string& recording) {
    return RunCtDic("explain --recording '" + recording + "' --model '" + kConfig + "' -o '" + tmp.file("out") + "'");
  };
  // A scan that is not there.
  fs::rename(rec + "/D", rec + "/D.moved");
  auto r = explain(rec);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("scan D"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("out")));
  fs::rename(rec + "/D.moved", rec + "/D");
  // A spacing the scans do not have.
  std::string wrong = experiment;
  wrong.replace(wrong.find("spacing_mm = [0.1, 0.1, 0.09]"), 29, "spacing_mm = [0.1, 0.1, 0.12]");
  std::ofstream(rec + "/wrong.toml") << wrong;
  r = explain(rec + "/wrong.toml");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("voxel spacing"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("scan A"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("out")));
  // Curves whose shear displacement goes back.
  std::ofstream(rec + "/back.csv") << "shear_disp_mm,shear_stress_kpa,vertical_disp_mm\n0,0,0\n0.2,40,0.01\n0.1,45,0.02\n";
  std::string back = experiment;
  back.replace(back.find("curves = \"curves.csv\""), 21, "curves = \"back.csv\"");
  std::ofstream(rec + "/back.toml") << back;
  r = explain(rec + "/back.toml");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("back.csv: line 4"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("out")));
  // Scans whose place in the model's frame is unknown (no imaging.json, no origin_mm).
  fs::remove(rec + "/imaging.json");
  r = explain(rec);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("origin_mm"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("out")));
  // A module that is not in the catalogue.
  r = RunCtDic("explain --recording '" + rec + "' --model '" + kConfig + "' -o '" + tmp.file("out") +
               "' --modules rolling_resistance,grain_crushing");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("grain_crushing"), std::string::npos) << r.err;
  // A probe outside its module's plausible range, of no module, or without a value.
  const auto probe = [&](const std::string& given) {
    return RunCtDic("explain --recording '" + rec + "' --model '" + kConfig + "' -o '" + tmp.file("out") +
                    "' --probe " + given);
  };
  r = probe("asperity_wear=0.9");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("softening outside its plausible range (0-0.8)"), std::string::npos) << r.err;
  r = probe("grain_crushing=1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("'grain_crushing' is not in the physics catalogue"), std::string::npos) << r.err;
  r = probe("wall_friction=");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("expected wall_friction=VALUE (its mu_w)"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("out")));
}

TEST(CtDicGrains, FindsTheBundledSeriesClumpsInItsScanAAndRefusesAScanWithoutAFrame) {
  ctdic_test::TempDir tmp;
  const std::string rec = tmp.file("rec");
  ASSERT_EQ(RunCtDic("render '" + kSeries + "/simulation' -o '" + rec + "' --imaging '" + kSeries + "/imaging.toml'")
                .exit_code,
            0);
  auto r = RunCtDic("grains '" + rec + "' --model '" + kConfig + "' -o '" + tmp.file("grains.csv") + "' --truth '" +
                    kSeries + "/simulation/states/A.csv'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // 586 clumps, each found once, their centres within a fifth of a voxel.
  EXPECT_NE(r.err.find("586 clumps (1172 sphere centres, 0 unpaired)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("586 of 586 true clumps matched (586 found)"), std::string::npos) << r.err;
  const auto at = r.err.find("centre error RMS ");
  ASSERT_NE(at, std::string::npos) << r.err;
  EXPECT_LT(std::stod(r.err.substr(at + 17)), 0.02) << r.err;
  EXPECT_TRUE(fs::exists(tmp.file("grains.csv")));
  // No frame: refused, naming what is missing, nothing written.
  fs::remove(rec + "/imaging.json");
  r = RunCtDic("grains '" + rec + "' --model '" + kConfig + "' -o '" + tmp.file("none.csv") + "'");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("origin_mm"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("none.csv")));
}

TEST(CtDicGrains, FindsTheClumpsOfEveryScanAsTheBoxShearsAndHowFarTheyTurn) {
  // The bundled series sheared 0.6 mm in steps of 0.15: in each scan the lower box has moved, and the
  // soil risen; every clump is found in each, and the rotations measured from them follow the truth's.
  ctdic_test::TempDir tmp;
  const std::string rec = tmp.file("rec");
  ASSERT_EQ(RunCtDic("render '" + kSeries + "/simulation' -o '" + rec + "' --imaging '" + kSeries +
                     "/imaging.toml'")
                .exit_code,
            0);
  const std::string names = "ABCDE";
  std::vector<std::vector<dem::ParticleState>> found, truth;
  for (char n : names) {
    const std::string scan(1, n);
    const auto r =
        RunCtDic("grains '" + rec + "' --model '" + kConfig + "' --scan " + scan + " -o '" +
                 tmp.file(scan + ".csv") + "' --truth '" + kSeries + "/simulation/states/" + scan + ".csv'");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("586 of 586 true clumps matched (586 found)"), std::string::npos)
        << scan << ": " << r.err;
    const auto at = r.err.find("centre error RMS ");
    ASSERT_NE(at, std::string::npos) << r.err;
    EXPECT_LT(std::stod(r.err.substr(at + 17)), 0.02) << scan << ": " << r.err;
    found.push_back(dem::ReadStatesCsv(tmp.file(scan + ".csv")));
    truth.push_back(dem::ReadStatesCsv(kSeries + "/simulation/states/" + scan + ".csv"));
  }
  dem::FieldFrame frame;  // the 12 x 9 mm box's shear area, a grain from its walls, bins of half a grain
  frame.x_mm = {1.2, 10.8};
  frame.y_mm = {1.2, 7.8};
  for (double z = 0.0; z <= 14.2 + 1e-9; z += 0.6) frame.z_edges_mm.push_back(z);
  frame.wall_strip_mm = 1.2;
  const double plane = 7.1;
  int bins = 0;
  double worst = 0.0, band_found = 0.0, band_truth = 0.0;
  for (std::size_t k = 1; k < names.size(); ++k) {
    const std::string inc = std::string(1, names[k - 1]) + "-" + names[k];
    const dem::GrainTracking f = dem::GrainRotations(found[k - 1], found[k], 0.15, plane, 1.26, frame, inc);
    const dem::GrainTracking t = dem::GrainRotations(truth[k - 1], truth[k], 0.15, plane, 1.26, frame, inc);
    EXPECT_EQ(f.paired, 586) << inc;  // every clump tracked
    EXPECT_EQ(t.paired, 586) << inc;
    ASSERT_EQ(f.observables.size(), t.observables.size()) << inc;
    for (std::size_t b = 0; b < f.observables.size(); ++b) {
      const dem::Observable& a = f.observables[b];
      const dem::Observable& e = t.observables[b];
      ASSERT_EQ(a.region, e.region);
      ++bins;
      worst = std::max(worst, std::abs(a.value - e.value));
      if (std::abs(a.at - plane) < 1.2) {
        band_found += a.value;
        band_truth += e.value;
      }
      // The finder's error (about 1 degree in an axis, much of it the same in both scans) within the
      // bin's own standard error of the truth, or a third of a degree.
      EXPECT_NEAR(a.value, e.value, std::max(0.35, 2.0 * e.sigma)) << inc << " " << a.region;
    }
  }
  EXPECT_GE(bins, 4 * 8);
  // The grains turn most in the band: there, the truth's rotations are several degrees, and found so.
  EXPECT_GT(band_truth, 4.0);
  EXPECT_NEAR(band_found, band_truth, 0.1 * band_truth);
}

}  // namespace

namespace {

// The concealed cases' model: 586 clumps of 1.2 mm sand in a 12 x 9 mm box, 0.6 mm of shear, scans at
// 0, 0.3 and 0.6 mm; about 13 s a run on two cores. The tests below run ct-dic on one thread: two of
// them side by side with two threads each (ctest -j2 on two cores) ran five times slower.
const std::string kCaseModel = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/concealed/model.toml";
// The fits and the golden file below are the baseline path's numbers (docs/correlate.md): another
// path's DVC sums the same terms in another order, a few parts in 1e7 of an observable, and explain's
// fit, chaotic in its runs, can then settle elsewhere; the baseline is the same on every machine.
const std::string kGoldenArithmetic = "--simd baseline ";

double Number(const std::string& json, const std::string& key) {
  const std::size_t at = json.find("\"" + key + "\":");
  if (at == std::string::npos) return NAN;
  return std::stod(json.substr(at + key.size() + 3));
}

TEST(CtDicConceal, HidesAModuleInTheStressCurveByTheFrictionAndWritesTheAnswer) {
  ctdic_test::TempDir tmp;
  const std::string model = kCaseModel;
  const std::string rec = tmp.file("rec");
  // One try, to within 0.1 %: not concealed, an error naming the tries, and no recording. Its two
  // simulations (the target and the first try) stay in the work folder, and the run below reuses them.
  const auto miss = RunCtDic("--threads 1 conceal '" + model +
                             "' --hide physics.rolling_resistance.mu_r=0.1 --set seed=4 "
                             "--tolerance 0.001 --iterations 1 -o '" +
                             rec + "'");
  EXPECT_EQ(miss.exit_code, 2);
  EXPECT_NE(miss.err.find("not concealed"), std::string::npos) << miss.err;
  EXPECT_NE(miss.err.find("+0.00 deg"), std::string::npos) << miss.err;
  EXPECT_FALSE(fs::exists(rec));
  EXPECT_TRUE(fs::exists(rec + ".conceal-work/hidden_+0.000"));
  const auto c = RunCtDic("--threads 1 conceal '" + model + "' --hide physics.rolling_resistance.mu_r=0.1 --set seed=4 --tolerance 0.05 "
                          "--iterations 4 -o '" + rec + "'");
  ASSERT_EQ(c.exit_code, 0) << c.err;
  const std::string answer = Slurp(rec + "/concealed.json");
  EXPECT_NE(answer.find("physics.rolling_resistance.mu_r=0.1"), std::string::npos) << answer;
  const double target = Number(answer, "target"), concealed = Number(answer, "concealed");
  EXPECT_NEAR(concealed, target, 0.05 * target);
  // Rolling resistance makes the sand stronger: hiding it takes less friction.
  EXPECT_LT(Number(answer, "friction_moved_deg"), -1.0);
  for (const char* f :
       {"experiment.toml", "imaging.json", "curves.csv", "concealed_curves.png", "concealed_curves.svg", "A", "B", "C"}) {
    EXPECT_TRUE(fs::exists(rec + "/" + f)) << f;
  }
  EXPECT_FALSE(fs::exists(rec + ".conceal-work"));
  // A key that is not a config key is refused before anything runs.
  const auto bad = RunCtDic("--threads 1 conceal '" + model + "' --hide physics.grain_crushing.rate=1 -o '" + tmp.file("bad") + "'");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("grain_crushing"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(tmp.file("bad")));
}

TEST(CtDicExplain, APlatenFreeToTiltIsNamedAndItsStiffnessFittedFromTheScansTilt) {
  // The model with its platen on a spring of 5 N m/rad, on another packing (seed 10), explained with
  // platen tilt and asperity wear to choose between, on two packings (the model's seeds 3 and 4). The
  // scans show the platen's tilt (3.8 mrad at 0.6 mm), which no other module moves: platen tilt is
  // named and fitted within 30 %, and the mean runs' misfit falls by more than half. The fitted value
  // moves with the chaos of the runs: a change in the recording's observables at their fourth digit
  // moves a fit point's run, and with it the value, by several per cent.
  // It is the demo's recording (data_synthetic/explain-demo): the bundled simulation must be what the
  // recipe makes today (else data_synthetic/regenerate.sh ... explain-demo), and the bundled one is
  // rendered and explained.
  ctdic_test::TempDir tmp;
  const std::string model = kCaseModel;
  const std::string bundled = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/explain-demo/simulation";
  ASSERT_EQ(RunCtDic("--threads 1 simulate '" + model +
                     "' --set seed=10 --set physics.platen_tilt.stiffness_nm_per_rad=5 -o '" +
                     tmp.file("sim") + "'")
                .exit_code,
            0);
  for (const char* file : {"curves.csv", "states/A.bin", "states/C.bin", "states/C.apparatus.csv"}) {
    EXPECT_EQ(Slurp(tmp.file("sim") + "/" + file), Slurp(bundled + "/" + file))
        << file << " of data_synthetic/explain-demo is not what its recipe makes: regenerate it";
  }
  ASSERT_EQ(RunCtDic("--threads 1 render '" + bundled + "' -o '" + tmp.file("rec") + "'").exit_code, 0);
  const auto r =
      RunCtDic(kGoldenArithmetic + "--threads 1 explain --recording '" + tmp.file("rec") + "' --model '" + model + "' -o '" +
               tmp.file("out") + "' --modules platen_tilt,asperity_wear --no-ordinary --realisations 2 " +
               "--fit-evaluations 3 --no-grain-rotations");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string j = Slurp(tmp.file("out") + "/explain.json");
  EXPECT_NE(j.find("\"verdict\": \"platen_tilt\""), std::string::npos) << j.substr(0, 600);
  const nlohmann::json parsed = nlohmann::json::parse(j);
  ASSERT_TRUE(parsed.contains("fit")) << j.substr(0, 600);
  const nlohmann::json& fit = parsed["fit"];
  const double k = fit["value"].get<double>();
  const double before = Number(j, "mean_run_misfit_before"), after = Number(j, "mean_run_misfit_after");
  EXPECT_NEAR(k, 5.0, 1.5);
  EXPECT_LT(after, 0.5 * before);
  EXPECT_NE(j.find("\"measured\": true"), std::string::npos);
  EXPECT_TRUE(fs::exists(tmp.file("out") + "/figures/platen_tilt.png"));
  EXPECT_TRUE(fs::exists(tmp.file("out") + "/figures/platen_tilt.svg"));
  // The interval states its level, and report.md what it is made of; each module has its weight.
  EXPECT_DOUBLE_EQ(fit["interval_level"].get<double>(), dem::kIntervalLevel);
  ASSERT_TRUE(fit["interval"].is_array());
  EXPECT_LE(fit["interval"][0].get<double>(), k);
  EXPECT_GE(fit["interval"][1].get<double>(), k);
  double weights = 0.0;
  for (const auto& m : parsed["ranked"]) weights += m["weight"].get<double>();
  EXPECT_NEAR(weights, 1.0, 1e-9);
  const std::string report = Slurp(tmp.file("out") + "/report.md");
  EXPECT_NE(report.find("| module | explains | weight |"), std::string::npos);
  EXPECT_NE(report.find("with probability 68 %"), std::string::npos) << report;
}

TEST(CtDicExplain, AnotherPackingOfTheModelIsNoSignificantMismatch) {
  // The recording is the model itself on another packing (seed 10; the model's runs are on seeds 3, 4
  // and 5). Its fields and curves differ far beyond the DVC's noise; with the model's own scatter
  // between packings in the uncertainty, they are "no significant mismatch". (Seed 9's packing, since
  // the clumps are added in slab order, has its peak 3.5 sigma above the model's three: one name past
  // chi^2's quantile, so it was "no significant mismatch" only by the friction's run, after the probes,
  // 11 runs. With three packings their scatter is itself uncertain, and such a packing is not rare: the
  // per-name quantile is now drawn for it.)
  ctdic_test::TempDir tmp;
  const std::string model = kCaseModel;
  ASSERT_EQ(
      RunCtDic("--threads 1 simulate '" + model + "' --set seed=10 -o '" + tmp.file("sim") + "'").exit_code,
      0);
  ASSERT_EQ(RunCtDic("--threads 1 render '" + tmp.file("sim") + "' -o '" + tmp.file("rec") + "'").exit_code, 0);
  const auto r = RunCtDic(kGoldenArithmetic + "--threads 1 explain --recording '" + tmp.file("rec") + "' --model '" + model + "' -o '" + tmp.file("out") + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string j = Slurp(tmp.file("out") + "/explain.json");
  // The whole account, field by field (timings aside), against the one written before: a change to the
  // measurement of the recording or the model, to their cache or to the report fails here.
  const std::set<std::string> timings = {"seconds", "time_s"};
  ctdic_test::ExpectGolden("explain/cli_another_packing", nlohmann::json::parse(j), timings);
  EXPECT_NE(j.find("\"verdict\": \"no significant mismatch\""), std::string::npos) << j.substr(0, 400);
  EXPECT_EQ(Number(j, "realisations"), 3.0);
  EXPECT_LT(Number(j, "misfit_before"), 2.0);
  // Three runs are too few to say what none of them reached.
  EXPECT_EQ(Number(j, "runs_made"), 3.0);
  EXPECT_NE(j.find("\"unreached\": []"), std::string::npos);
  // Where the time went: the three baselines simulated, none reused.
  EXPECT_EQ(Number(j, "runs_simulated"), 3.0);
  EXPECT_EQ(Number(j, "runs_reused"), 0.0);
  EXPECT_TRUE(fs::exists(tmp.file("out") + "/report.md"));
  EXPECT_TRUE(fs::exists(tmp.file("out") + "/figures/located.png"));
  EXPECT_TRUE(fs::exists(tmp.file("out") + "/figures/residuals.png"));
  const std::string report = Slurp(tmp.file("out") + "/report.md");
  EXPECT_NE(report.find("model between packings"), std::string::npos);
  EXPECT_NE(report.find("Time: "), std::string::npos);
  // Every observable's residual, before and (nothing fitted) after.
  EXPECT_NE(report.find("## Before and after, by observable"), std::string::npos);
  EXPECT_NE(report.find("| gamma_xz, A-B | "), std::string::npos);
  // Explained again into a work folder of its own, on two threads with two runs at once (the first two
  // baselines on one thread each, the third on both): the same runs, to the bit.
  const auto at_once = RunCtDic(kGoldenArithmetic + "--threads 2 explain --recording '" + tmp.file("rec") + "' --model '" +
                                model + "' --runs-at-once 2 --work '" + tmp.file("at-once-work") + "' -o '" +
                                tmp.file("at-once") + "'");
  ASSERT_EQ(at_once.exit_code, 0) << at_once.err;
  const std::string j0 = Slurp(tmp.file("at-once") + "/explain.json");
  ctdic_test::ExpectGolden("explain/cli_another_packing", nlohmann::json::parse(j0), timings);
  EXPECT_EQ(Number(j0, "runs_simulated"), 3.0);
  EXPECT_EQ(Number(j0, "runs_at_once"), 2.0);
  EXPECT_EQ(Number(j0, "misfit_before"), Number(j, "misfit_before"));
  EXPECT_EQ(Number(j0, "baseline_mean_run_misfit"), Number(j, "baseline_mean_run_misfit"));
  // Explained again from the same work folder: every run, its rendering and its fields are reused (kept
  // per way of measuring), and the numbers are the same. With an answer that hides nothing, the answer's
  // own run is the model as configured on its packing: it scores what the baseline scored, to the bit.
  {
    std::ofstream answer(tmp.file("answer.json"));
    answer << R"({"hidden": [], "friction_sets": []})";
  }
  const auto again = RunCtDic(kGoldenArithmetic + "--threads 1 explain --recording '" + tmp.file("rec") + "' --model '" + model +
                              "' --work '" + tmp.file("out") + "/work' --answer '" + tmp.file("answer.json") +
                              "' -o '" + tmp.file("again") + "'");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  const std::string j2 = Slurp(tmp.file("again") + "/explain.json");
  // From the cached runs: the same account, the answer's score beside it.
  std::set<std::string> timings_and_answer = timings;
  timings_and_answer.insert("answer");
  ctdic_test::ExpectGolden("explain/cli_another_packing", nlohmann::json::parse(j2), timings_and_answer);
  EXPECT_EQ(Number(j2, "misfit_of_answer"), Number(j, "misfit_before"))
      << j2.substr(j2.find("\"answer\""), 300);
  // And on the baseline's other packings, its mean run is the baseline's (each run on its own packing).
  EXPECT_EQ(Number(j2, "mean_run_misfit_of_answer"), Number(j, "baseline_mean_run_misfit"))
      << j2.substr(j2.find("\"answer\""), 300);
  EXPECT_NE(Slurp(tmp.file("again") + "/report.md").find("The answer itself"), std::string::npos);
  EXPECT_EQ(Number(j2, "runs_reused"), 3.0);
  EXPECT_EQ(Number(j2, "runs_simulated"), 0.0);
  EXPECT_LT(Number(j2, "render"), 0.5);  // seconds: nothing rendered
  EXPECT_EQ(Number(j2, "misfit_before"), Number(j, "misfit_before"));
  // Measured otherwise (another ZNCC threshold), into the same output: the recording's fields are made
  // again, and the model's runs get a second measurement beside the first. This packing's B-C asymmetry
  // is then at z 3.8: past chi^2's quantile for that name, it made the mismatch significant (with every
  // module, 13 runs, 370 s, and "not explained"). With the quantile drawn for a scatter from three
  // packings, it is "no significant mismatch". One module and three fit runs at most, so that a false
  // alarm stays short.
  const auto other =
      RunCtDic("--threads 1 explain --recording '" + tmp.file("rec") + "' --model '" + model + "' --work '" +
               tmp.file("out") + "/work' --min-zncc 0.75 --modules pause_relaxation " +
               "--no-ordinary --fit-evaluations 3 --force -o '" + tmp.file("again") + "'");
  ASSERT_EQ(other.exit_code, 0) << other.err;
  EXPECT_NE(Slurp(tmp.file("again") + "/recording/measurement.key").find("\"min_zncc\":0.75"),
            std::string::npos);
  const std::string j3 = Slurp(tmp.file("again") + "/explain.json");
  EXPECT_NE(j3.find("\"verdict\": \"no significant mismatch\""), std::string::npos) << j3.substr(0, 600);
  int measured = 0;
  for (const auto& e : fs::directory_iterator(tmp.file("out") + "/work/runs/baseline")) {
    measured += e.path().filename().string().rfind("measured-", 0) == 0;
  }
  EXPECT_EQ(measured, 2);
  // On the recording's own grains, into two output folders (each gets its grains.csv) with one work
  // folder: the second reuses every run of the first, which started from the same clumps.
  const auto grains = [&](const std::string& to) {
    return RunCtDic("--threads 1 explain --recording '" + tmp.file("rec") + "' --model '" + model +
                    "' --work '" + tmp.file("out") + "/work' --packing-from-scan -o '" + tmp.file(to) + "'");
  };
  const auto first = grains("grains1");
  ASSERT_EQ(first.exit_code, 0) << first.err;
  const auto second = grains("grains2");
  ASSERT_EQ(second.exit_code, 0) << second.err;
  const std::string g1 = Slurp(tmp.file("grains1") + "/explain.json");
  const std::string g2 = Slurp(tmp.file("grains2") + "/explain.json");
  EXPECT_GE(Number(g1, "runs_simulated"), 3.0);
  EXPECT_EQ(Number(g2, "runs_simulated"), 0.0) << g2.substr(g2.find("\"time_s\""), 300);
  EXPECT_EQ(Number(g2, "runs_reused"), Number(g1, "runs_simulated") + Number(g1, "runs_reused"));
  EXPECT_EQ(Number(g2, "misfit_before"), Number(g1, "misfit_before"));
}

}  // namespace
