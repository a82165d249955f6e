// How often explain's intervals hold the hidden value, on manufactured recordings (explain_coverage.hpp):
//   ctdic_explain_coverage [CASES_PER_MODULE] [OUT.jsonl] [FIRST_CASE]
// Every scene and module gets CASES_PER_MODULE recordings (default 40), numbered from FIRST_CASE
// (default 0: the calibration's cases; others are recordings it never saw). Prints a markdown table per
// scene and module: the cases named right, the share of their intervals that hold the hidden value
// beside the level they claim, and the same at twice the width; OUT.jsonl gets one line per case.
#include "explain_coverage.hpp"

#include <omp.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dem/explain_report.hpp"

namespace {

using namespace ctdic_test;

struct Tally {
  int cases = 0, named = 0, with_interval = 0, within = 0, within_wide = 0;
};

}  // namespace

int main(int argc, char** argv) {
  const int per_module = argc > 1 ? std::atoi(argv[1]) : 40;
  const std::string out_path = argc > 2 ? argv[2] : "";
  const int first = argc > 3 ? std::atoi(argv[3]) : 0;
  if (per_module < 1) {
    std::fprintf(stderr, "usage: ctdic_explain_coverage [CASES_PER_MODULE >= 1] [OUT.jsonl]\n");
    return 2;
  }
  const auto scenes = CoverageScenes();
  const auto& catalogue = dem::PhysicsCatalogue();
  struct Job {
    std::size_t scene, module;
    uint64_t k;
  };
  std::vector<Job> jobs;
  for (std::size_t s = 0; s < scenes.size(); ++s) {
    for (std::size_t m = 0; m < catalogue.size(); ++m) {
      for (int k = 0; k < per_module; ++k) jobs.push_back({s, m, static_cast<uint64_t>(first + k)});
    }
  }
  std::vector<nlohmann::json> lines(jobs.size());
  std::vector<int> done(1, 0);
#pragma omp parallel for schedule(dynamic, 1)
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    const Job& job = jobs[i];
    std::vector<dem::Observable> recording;
    CoverageCase c = MakeCoverageCase(scenes[job.scene], job.scene, job.module, job.k, &recording);
    dem::ExplainOptions options = Options();
    options.schedule.threads = 1;
    const dem::ExplainResult r =
        dem::Explain(recording, ModelIn(scenes[job.scene], c.first_packing), options);
    const dem::ModuleParameter& p = catalogue[job.module].parameters.front();
    const auto u = [&p](double x) { return p.log_scale ? std::log(x) : x; };
    nlohmann::json j;
    j["scene"] = c.scene;
    j["module"] = c.module;
    j["hidden"] = c.hidden;
    j["friction"] = c.friction;
    j["level"] = dem::kIntervalLevel;
    j["verdict"] = r.VerdictText();
    j["fitted"] = r.fitted_value;
    j["measurements"] = r.measurements;
    if (r.fitted_interval) {
      const double lo = u(r.fitted_interval->lo), hi = u(r.fitted_interval->hi), centre = u(r.fitted_value);
      j["interval"] = {r.fitted_interval->lo, r.fitted_interval->hi};
      j["within"] = lo <= u(c.hidden) && u(c.hidden) <= hi;
      j["within_wide"] = 2.0 * lo - centre <= u(c.hidden) && u(c.hidden) <= 2.0 * hi - centre;
      j["z"] = (u(c.hidden) - centre) / std::max(0.5 * (hi - lo), 1e-300);
    }
    if (r.interval_basis) {
      j["sd"] = r.interval_basis->sd;
      j["packing_share"] = r.interval_basis->packing_share;
      j["remaining"] = r.interval_basis->remaining;
      j["dof"] = r.interval_basis->dof;
      j["error"] = u(c.hidden) - u(r.fitted_value);
    }
    for (const dem::FitTradeOff& t : r.trade_offs) j["correlation"] = t.correlation;
    j["refined"] = r.refined;
    for (const dem::Attribution& a : r.ranked) {
      if (a.module == c.module) j["weight"] = a.weight;
    }
    if (r.ranked.size() > 1) j["runner_up_weight"] = r.ranked[1].weight;
#pragma omp critical
    {
      lines[i] = j;
      if (++done[0] % 50 == 0) std::fprintf(stderr, "coverage: %d of %zu cases\n", done[0], jobs.size());
    }
  }
  std::map<std::pair<std::string, std::string>, Tally> tally;
  std::map<std::string, Tally> by_module;
  for (const nlohmann::json& j : lines) {
    for (Tally* t : {&tally[{j["scene"], j["module"]}], &by_module[j["module"]]}) {
      ++t->cases;
      if (j["verdict"] != j["module"]) continue;
      ++t->named;
      if (!j.contains("interval")) continue;
      ++t->with_interval;
      t->within += j["within"].get<bool>();
      t->within_wide += j["within_wide"].get<bool>();
    }
  }
  if (!out_path.empty()) {
    std::ofstream f(out_path);
    for (const nlohmann::json& j : lines) f << j.dump() << "\n";
  }
  const auto pct = [](int a, int b) { return b ? 100.0 * a / b : NAN; };
  std::printf("| scene | module | cases | named | intervals | hold the value (%.1f %%) | twice as wide |\n",
              100.0 * dem::kIntervalLevel);
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const auto& [key, t] : tally) {
    std::printf("| %s | %s | %d | %d | %d | %.0f %% | %.0f %% |\n", key.first.c_str(), key.second.c_str(),
                t.cases, t.named, t.with_interval, pct(t.within, t.with_interval),
                pct(t.within_wide, t.with_interval));
  }
  Tally all;
  for (const auto& [module, t] : by_module) {
    std::printf("| all | %s | %d | %d | %d | %.0f %% | %.0f %% |\n", module.c_str(), t.cases, t.named,
                t.with_interval, pct(t.within, t.with_interval), pct(t.within_wide, t.with_interval));
    all.cases += t.cases, all.named += t.named, all.with_interval += t.with_interval;
    all.within += t.within, all.within_wide += t.within_wide;
  }
  std::printf("| all | all | %d | %d | %d | %.0f %% | %.0f %% |\n", all.cases, all.named, all.with_interval,
              pct(all.within, all.with_interval), pct(all.within_wide, all.with_interval));
  return 0;
}
