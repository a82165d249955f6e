// Jobs whose runs are dealt over MPI ranks give what one process gives: a series of a scene made
// otherwise than the project's phantoms (ellipsoidal grains sheared in a band), byte for byte; an
// explain, field by field against the one-process golden file, made afresh and from its work folder; a
// validation; a conceal's recording. A run that fails is named with its rank, and so is a rank that dies. Skipped
// where the build has no MPI.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "dic/field_io.hpp"
#include "dic/volume_io.hpp"
#include "foreign_scenes.hpp"
#include "golden.hpp"
#include "test_support.hpp"

namespace {

namespace fs = std::filesystem;
using ctdic_test::CommandResult;

#if defined(CTDIC_MPIEXEC)
#define SKIP_WITHOUT_MPI()
#else
#define SKIP_WITHOUT_MPI() \
  GTEST_SKIP() << "this build has no MPI: install libopenmpi-dev and openmpi-bin (tools/setup.sh does) and configure again"
#endif

#if defined(CTDIC_MPIEXEC)
// `command` on `ranks` ranks of this machine, more ranks than cores allowed, each free to use every core.
CommandResult MpiRun(int ranks, const std::string& command) {
  std::string env;
  if (geteuid() == 0) env = "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 ";
  return ctdic_test::RunCommand(env + "'" + CTDIC_MPIEXEC + "' --oversubscribe --bind-to none -np " +
                                std::to_string(ranks) + " " + command);
}
#else
CommandResult MpiRun(int, const std::string&) { return {}; }
#endif

std::string CtDic() { return std::string("'") + CTDIC_BINARY + "'"; }

std::string Slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

// `text` with every `folder` written as OUT, so that two outputs' files compare.
std::string WithoutFolder(std::string text, const std::string& folder) {
  for (std::size_t at; (at = text.find(folder)) != std::string::npos;) text.replace(at, folder.size(), "OUT");
  return text;
}

// The lower half slides along x by `shear` voxels against the upper, through a band some 20 voxels thick.
double ShearProfile(double z, double shear) { return 0.5 * shear * (1.0 - std::tanh((z - 40.0) / 10.0)); }

TEST(CtDicMpi, ASeriesOnThreeRanksIsTheSeriesOfOneProcess) {
  SKIP_WITHOUT_MPI();
  ctdic_test::TempDir tmp;
  ctdic_test::EllipsoidSoilOptions o;
  o.lo = {-10, -10, -10};
  o.hi = {90, 90, 90};
  o.seed = 5;
  const ctdic_test::EllipsoidSoil soil(o);
  const double shear[4] = {0.0, 0.6, 1.5, 2.1};
  std::ofstream exp(tmp.file("experiment.toml"));
  exp << "[experiment]\nname = \"ellipsoids\"\nspacing_mm = [0.05, 0.05, 0.05]\n";
  for (int k = 0; k < 4; ++k) {
    const double s = shear[k];
    // The moved state sampled exactly: the point at x came from x - u(z).
    const dic::Volume v = ctdic_test::SampleScene(
        {80, 80, 80}, [&](double x, double y, double z) { return soil(x - ShearProfile(z, s), y, z); }, 2.0,
        static_cast<uint64_t>(k + 1));
    const std::string name(1, static_cast<char>('A' + k));
    dic::SaveOptions save;
    save.sample_type = dic::SampleType::kUInt8;
    dic::SaveVolume(v, tmp.file(name + ".tif"), save);
    exp << "\n[[scan]]\nname = \"" << name << "\"\npath = \"" << name << ".tif\"\nshear_displacement_mm = "
        << 0.05 * s << "\n";
  }
  exp.close();
  const std::string args = " --threads 1 series --experiment '" + tmp.file("experiment.toml") + "' --step 8 -o ";
  const auto one = ctdic_test::RunCtDic(args.substr(1) + "'" + tmp.file("one") + "'");
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const auto three = MpiRun(3, CtDic() + args + "'" + tmp.file("three") + "'");
  ASSERT_EQ(three.exit_code, 0) << three.err;
  EXPECT_NE(three.err.find("series: pairs: 5 dealt over 3 ranks"), std::string::npos) << three.err;
  EXPECT_NE(three.err.find("increment B-C on rank 1 of 3"), std::string::npos) << three.err;

  // Every pair's points, byte for byte; the measured shear right.
  int pairs = 0;
  for (const char* kind : {"increments", "cumulative"}) {
    for (const auto& entry : fs::directory_iterator(tmp.file("one") + "/" + kind)) {
      const fs::path pair = fs::path(kind) / entry.path().filename();
      const std::string a = Slurp(fs::path(tmp.file("one")) / pair / "points.csv");
      ASSERT_FALSE(a.empty()) << pair;
      EXPECT_TRUE(a == Slurp(fs::path(tmp.file("three")) / pair / "points.csv")) << pair << " differs on three ranks";
      ++pairs;
    }
  }
  EXPECT_EQ(pairs, 6);  // A-B, B-C, C-D, and A-B (copied), A-C, A-D
  // Ranks told to take another SIMD path than rank 0's (as on nodes of another kind) take rank 0's:
  // the pairs they make are still the one process's, byte for byte.
  const std::string command = CtDic() + args + "'" + tmp.file("mixed") + "'";
  const auto mixed = MpiRun(1, "-x CTDIC_SIMD=auto " + command + " : -np 2 -x CTDIC_SIMD=baseline " + command);
  ASSERT_EQ(mixed.exit_code, 0) << mixed.err;
  for (const char* pair : {"increments/B-C", "increments/C-D", "cumulative/A-C"}) {
    EXPECT_TRUE(Slurp(fs::path(tmp.file("one")) / pair / "points.csv") ==
                Slurp(fs::path(tmp.file("mixed")) / pair / "points.csv"))
        << pair << " differs where ranks were told another path";
  }
  const dic::DisplacementField f = dic::ReadPointsCsv(tmp.file("three") + "/cumulative/A-D/points.csv");
  double sum2 = 0.0;
  int ok = 0;
  for (const dic::PointResult& p : f.points) {
    if (p.status != dic::PointStatus::kConverged) continue;
    const double e = p.displacement[0] - ShearProfile(p.position[2], shear[3]);
    sum2 += e * e;
    ++ok;
  }
  ASSERT_GT(ok, 200);
  EXPECT_LT(std::sqrt(sum2 / ok), 0.05);
  // series.json, but for the output folder's name in the pairs' paths.
  auto series = [&](const std::string& out) {
    return WithoutFolder(Slurp(tmp.file(out) + "/series.json"), tmp.file(out));
  };
  EXPECT_EQ(series("one"), series("three"));

  // Again on two ranks: every pair is kept, none correlated.
  const auto again = MpiRun(2, CtDic() + args + "'" + tmp.file("three") + "'");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.err.find("already done, kept"), std::string::npos) << again.err;
  EXPECT_EQ(again.err.find("correlated "), std::string::npos) << again.err;

  // A truncated scan: the pair that needs it fails on its rank, which is named with the file; nothing of
  // the series is written.
  const std::vector<uint8_t> d = ctdic_test::ReadFileBytes(tmp.file("D.tif"));
  ctdic_test::WriteFileBytes(tmp.file("D.tif"), std::vector<uint8_t>(d.begin(), d.begin() + d.size() / 2));
  const auto bad = MpiRun(3, CtDic() + args + "'" + tmp.file("bad") + "'");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.err.find("D.tif"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("on rank "), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(tmp.file("bad") + "/series.json"));
}

double Number(const std::string& json, const std::string& key) {
  const std::size_t at = json.find("\"" + key + "\":");
  if (at == std::string::npos) return NAN;
  return std::strtod(json.c_str() + at + key.size() + 3, nullptr);
}

TEST(CtDicMpi, AnExplainOnThreeRanksIsTheExplainOfOneProcess) {
  // The recording is the model on another packing (seed 10), as in
  // CtDicExplain.AnotherPackingOfTheModelIsNoSignificantMismatch, which wrote the golden file in one
  // process: its three baselines go one to a rank.
  SKIP_WITHOUT_MPI();
  ctdic_test::TempDir tmp;
  const std::string model = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/concealed/model.toml";
  ASSERT_EQ(ctdic_test::RunCtDic("--threads 2 simulate '" + model + "' --set seed=10 -o '" + tmp.file("sim") + "'")
                .exit_code,
            0);
  ASSERT_EQ(ctdic_test::RunCtDic("--threads 1 render '" + tmp.file("sim") + "' -o '" + tmp.file("rec") + "'").exit_code,
            0);
  // The golden file is the baseline path's numbers (see test_cli_explain.cpp).
  const std::string explain = CtDic() + " --simd baseline --threads 1 explain --recording '" + tmp.file("rec") + "' --model '" +
                              model + "' -o '" + tmp.file("out") + "'";
  const std::set<std::string> timings = {"seconds", "time_s"};
  const auto r = MpiRun(3, explain);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("explain: 3 runs dealt over 3 ranks"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("explain: rank 2 of 3"), std::string::npos) << r.err;
  std::string j = Slurp(tmp.file("out") + "/explain.json");
  ctdic_test::ExpectGolden("explain/cli_another_packing", nlohmann::json::parse(j), timings);
  EXPECT_EQ(Number(j, "ranks"), 3.0);
  EXPECT_EQ(Number(j, "runs_simulated"), 3.0);
  EXPECT_EQ(Number(j, "runs_reused"), 0.0);
  EXPECT_NE(Slurp(tmp.file("out") + "/report.md").find("dealt over 3 MPI ranks"), std::string::npos);
  // Again from its work folder on two ranks: every run is read on rank 0, none is dealt.
  const auto again = MpiRun(2, explain + " --force");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(again.err.find("dealt over"), std::string::npos) << again.err;
  j = Slurp(tmp.file("out") + "/explain.json");
  ctdic_test::ExpectGolden("explain/cli_another_packing", nlohmann::json::parse(j), timings);
  EXPECT_EQ(Number(j, "runs_simulated"), 0.0);
  EXPECT_EQ(Number(j, "runs_reused"), 3.0);
  // A recording that cannot be read is refused on rank 0, once, before any rank starts.
  const auto bad = MpiRun(3, CtDic() + " --threads 1 explain --recording '" + tmp.file("nothing") + "' --model '" +
                                 model + "' -o '" + tmp.file("bad") + "'");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.err.find(tmp.file("nothing")), std::string::npos) << bad.err;
  EXPECT_EQ(bad.err.find("error on rank"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(tmp.file("bad") + "/explain.json"));
}

TEST(CtDicMpi, AValidateOnThreeRanksIsTheValidateOfOneProcess) {
  // The bundled series' simulation, rendered on rank 0; its four increments dealt over the ranks.
  SKIP_WITHOUT_MPI();
  ctdic_test::TempDir tmp;
  const std::string data = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic";
  const std::string args = " --threads 1 validate '" + data + "/configs/small-series.toml' --simulation '" + data +
                           "/shear-series/simulation' -o ";
  const auto one = ctdic_test::RunCtDic(args.substr(1) + "'" + tmp.file("one") + "'");
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const auto three = MpiRun(3, CtDic() + args + "'" + tmp.file("three") + "'");
  ASSERT_EQ(three.exit_code, 0) << three.err;
  EXPECT_NE(three.err.find("increments: 4 dealt over 3 ranks"), std::string::npos) << three.err;
  for (const char* pair : {"A-B", "B-C", "C-D", "D-E"}) {
    const std::string points = std::string("/increments/") + pair + "/points.csv";
    EXPECT_TRUE(Slurp(tmp.file("one") + points) == Slurp(tmp.file("three") + points)) << pair;
  }
  auto validation = [&](const std::string& out) {
    nlohmann::json j = nlohmann::json::parse(Slurp(tmp.file(out) + "/validation.json"));
    j.erase("seconds");
    return WithoutFolder(j.dump(), tmp.file(out));
  };
  EXPECT_NE(validation("one").find("\"pass\":true"), std::string::npos);
  EXPECT_EQ(validation("one"), validation("three"));
}

TEST(CtDicMpi, AConcealOnTwoRanksIsTheConcealOfOneProcess) {
  // The target and the first try go one to a rank; a wide tolerance stops the search at the first try.
  SKIP_WITHOUT_MPI();
  ctdic_test::TempDir tmp;
  const std::string model = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/concealed/model.toml";
  const std::string args = " --threads 1 conceal '" + model +
                           "' --hide physics.rolling_resistance.mu_r=0.1 --set seed=4 --tolerance 0.5 -o ";
  const auto one = ctdic_test::RunCtDic(args.substr(1) + "'" + tmp.file("one") + "'");
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const auto two = MpiRun(2, CtDic() + args + "'" + tmp.file("two") + "'");
  ASSERT_EQ(two.exit_code, 0) << two.err;
  EXPECT_NE(two.err.find("conceal: the first try on rank 1 of 2"), std::string::npos) << two.err;
  const auto answer = [&](const std::string& out) {
    return WithoutFolder(Slurp(tmp.file(out) + "/concealed.json"), tmp.file(out));
  };
  EXPECT_NE(answer("one").find("friction_moved_deg"), std::string::npos);
  EXPECT_EQ(answer("one"), answer("two"));
  EXPECT_EQ(Slurp(tmp.file("one") + "/curves.csv"), Slurp(tmp.file("two") + "/curves.csv"));
  int slices = 0;
  for (const auto& entry : fs::directory_iterator(tmp.file("one") + "/A")) {
    EXPECT_TRUE(Slurp(entry.path()) == Slurp(fs::path(tmp.file("two")) / "A" / entry.path().filename()))
        << entry.path().filename();
    ++slices;
  }
  EXPECT_GT(slices, 10);
}

TEST(CtDicMpi, ARunThatFailsAndARankThatDiesAreNamed) {
  SKIP_WITHOUT_MPI();
#if defined(CTDIC_MPI_EXECUTOR)
  ctdic_test::TempDir tmp;
  const auto r = MpiRun(3, std::string("'") + CTDIC_MPI_EXECUTOR + "' outcomes '" + tmp.path() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("explain: 5 runs dealt over 3 ranks"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("explain: 1 run dealt over 3 ranks; rank 0 of 3"), std::string::npos) << r.err;
  std::istringstream lines(r.out);
  std::vector<nlohmann::json> out;
  for (std::string line; std::getline(lines, line);) out.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(out.size(), 7u) << r.out;
  // In order, whatever rank ran each: a run's value is its label's length plus a quarter of its place.
  const std::vector<std::string> labels = {"a", "bb", "fails", "dddd", "eeeee", "a", "ffffff"};
  for (std::size_t k = 0; k < out.size(); ++k) {
    EXPECT_EQ(out[k]["label"], labels[k]);
    const bool fails = labels[k] == "fails";
    EXPECT_EQ(out[k]["failed"].get<bool>(), fails) << out[k];
    if (!fails) {
      const double place = static_cast<double>(k < 5 ? k : k - 5);
      EXPECT_EQ(out[k]["value"].get<double>(), static_cast<double>(labels[k].size()) + 0.25 * place);
    }
  }
  // The third of the first batch's runs went to rank 2, which is named beside the run's own message.
  EXPECT_NE(out[2]["failure"].get<std::string>().find("fails: the simulation stopped (on rank 2 of 3"),
            std::string::npos)
      << out[2];
  // The run kept from the first batch is read on rank 0; only the new one is dealt.
  EXPECT_NE(r.err.find("(1 kept, read on rank 0)"), std::string::npos) << r.err;

  const auto dies = MpiRun(3, std::string("'") + CTDIC_MPI_EXECUTOR + "' dies '" + tmp.file("dies") + "'");
  EXPECT_NE(dies.exit_code, 0);
  // The log names the rank and the run it had; the launcher names the rank that ended.
  EXPECT_NE(dies.err.find("explain: rank 1 of 3"), std::string::npos) << dies.err;
  EXPECT_NE(dies.err.find(" runs dies"), std::string::npos) << dies.err;

  // Rank 0 failing between batches lets the others go: the job ends, with rank 0's code.
  const auto stops = MpiRun(3, std::string("timeout 60 '") + CTDIC_MPI_EXECUTOR + "' stops '" + tmp.file("stops") + "'");
  EXPECT_EQ(stops.exit_code, 2) << stops.err;
  EXPECT_NE(stops.err.find("rank 0 stops after batch 0"), std::string::npos) << stops.err;
#endif
}

}  // namespace
