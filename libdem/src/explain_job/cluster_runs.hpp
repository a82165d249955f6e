// Explain's runs dealt over MPI ranks. Rank 0 drives the explanation; each batch of runs that do not
// depend on each other is dealt round-robin over the ranks (rank 0 included), each rank measuring its
// share with its threads (RunSchedule) into the work folder, which the ranks share. Rank 0 then measures
// every run of the batch itself from what is kept there: the same code path as a run found on disk in a
// one-process explain, so that the outcomes do not depend on the rank count.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "ctdic/cluster.hpp"
#include "ctdic/explain_job.hpp"
#include "dem/explain.hpp"

namespace ctdic::explain_job {

nlohmann::json ChangeJson(const dem::ModelChange& change);
dem::ModelChange ChangeFromJson(const nlohmann::json& j);

// On rank 0, from the set-up on: while it lives the other ranks serve runs (ServeRuns); its destructor,
// however rank 0's job ends, tells them the explanation is over.
class ServingRanks {
 public:
  explicit ServingRanks(const Cluster& cluster) : cluster_(cluster) {}
  ~ServingRanks();
  ServingRanks(const ServingRanks&) = delete;
  ServingRanks& operator=(const ServingRanks&) = delete;

 private:
  const Cluster& cluster_;
};

// The executor on rank 0, while the other ranks serve runs; `timing` (if given) gains their time.
class ClusterExecutor : public dem::RunExecutor {
 public:
  ClusterExecutor(const Cluster& cluster, dem::RunSchedule schedule, ExplainTiming* timing);

  std::vector<dem::RunOutcome> Run(const dem::MeasureModel& measure, const std::vector<dem::RunRequest>& requests) override;

 private:
  const Cluster& cluster_;
  dem::RunSchedule schedule_;
  ExplainTiming* timing_;
};

// On every other rank: measures the shares rank 0 sends with `measure` until it says the explanation is
// over, sending back what `timing` (if given) gained. With `measure` empty (this rank could not set up:
// `setup_error`), every run it is sent fails with that reason.
void ServeRuns(const Cluster& cluster, const dem::RunSchedule& schedule, const dem::MeasureModel& measure,
               const ExplainTiming* timing, const std::string& setup_error);

}  // namespace ctdic::explain_job
