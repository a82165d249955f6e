// Explain's runs over MPI ranks with a stand-in for the model, so that what a rank does with a run that
// fails, or a rank that dies, is tried in seconds: `mpirun -np 3 ctdic_mpi_executor MODE FOLDER`.
//   outcomes: two batches (five runs, one of which fails, then a kept run beside a new one); rank 0
//             prints every outcome as JSON lines on stdout;
//   dies:     the rank given the run "dies" ends its process mid-batch;
//   stops:    rank 0 fails after its first batch, and the others must be let go, not left waiting.
// A run's observable is its label's length, and a run that succeeds leaves FOLDER/<label>, which makes
// it kept (read on rank 0 again, as the work folder's runs are).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "ctdic/cluster.hpp"
#include "explain_job/cluster_runs.hpp"

namespace fs = std::filesystem;

namespace {

std::vector<dem::RunRequest> Batch(const std::vector<std::string>& labels) {
  std::vector<dem::RunRequest> requests;
  for (std::size_t k = 0; k < labels.size(); ++k) {
    dem::RunRequest q;
    q.label = labels[k];
    q.change.settings["x"] = 0.25 * static_cast<double>(k);
    q.change.realisation = static_cast<int>(k);
    requests.push_back(q);
  }
  return requests;
}

// Rank 0: the batches of `mode`, each outcome printed as a JSON line.
void Drive(const ctdic::Cluster& cluster, const std::string& mode, const dem::MeasureModel& measure,
           const dem::RunSchedule& schedule) {
  ctdic::ExplainTiming timing;
  const ctdic::explain_job::ServingRanks serving(cluster);
  ctdic::explain_job::ClusterExecutor executor(cluster, schedule, &timing);
  std::vector<std::vector<std::string>> batches = {{"a", "bb", "fails", "dddd", "eeeee"}, {"a", "ffffff"}};
  if (mode == "dies") batches = {{"first", "dies", "third"}};
  for (std::size_t b = 0; b < batches.size(); ++b) {
    const std::vector<dem::RunRequest> requests = Batch(batches[b]);
    const std::vector<dem::RunOutcome> out = executor.Run(measure, requests);
    for (std::size_t k = 0; k < out.size(); ++k) {
      nlohmann::json j = {{"batch", b}, {"label", requests[k].label}, {"failed", bool(out[k].error)},
                          {"failure", out[k].failure}};
      if (!out[k].observables.empty()) j["value"] = out[k].observables[0].value;
      std::printf("%s\n", j.dump().c_str());
    }
    if (mode == "stops") throw std::runtime_error("rank 0 stops after batch " + std::to_string(b));
  }
}

}  // namespace

int main(int argc, char** argv) {
  ctdic::Cluster::Start(&argc, &argv);
  if (argc != 3) {
    std::fprintf(stderr, "usage: ctdic_mpi_executor outcomes|dies|stops FOLDER\n");
    return 2;
  }
  const std::string mode = argv[1];
  const fs::path folder = argv[2];
  const ctdic::Cluster& cluster = ctdic::Cluster::Get();
  const dem::MeasureModel measure = [&](const dem::ModelChange& change, const std::string& label) {
    if (label == "fails") throw std::runtime_error("fails: the simulation stopped");
    if (label == "dies") std::_Exit(9);
    std::ofstream(folder / label) << change.realisation << "\n";
    dem::Observable o;
    o.name = label;
    o.value = static_cast<double>(label.size()) + change.settings.at("x");
    o.sigma = 1.0;
    return std::vector<dem::Observable>{o};
  };
  dem::RunSchedule schedule;
  schedule.kept = [&](const dem::RunRequest& q) { return fs::exists(folder / q.label); };
  int code = 0;
  if (cluster.root()) {
    try {
      Drive(cluster, mode, measure, schedule);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "ctdic_mpi_executor: %s\n", e.what());
      code = 2;
    }
  } else {
    ctdic::explain_job::ServeRuns(cluster, schedule, measure, nullptr, "");
  }
  ctdic::Cluster::Stop();
  return code;
}
