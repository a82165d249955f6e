#include "explain_job/cluster_runs.hpp"

#include <cstdio>
#include <stdexcept>

namespace ctdic::explain_job {
namespace {

nlohmann::json TimingJson(const ExplainTiming& t) {
  return {{"simulate", t.simulate}, {"render", t.render},       {"correlate", t.correlate},
          {"grains", t.grains},     {"simulated", t.simulated}, {"reused", t.reused}};
}

ExplainTiming Difference(const ExplainTiming& after, const ExplainTiming& before) {
  ExplainTiming d;
  d.simulate = after.simulate - before.simulate;
  d.render = after.render - before.render;
  d.correlate = after.correlate - before.correlate;
  d.grains = after.grains - before.grains;
  d.simulated = after.simulated - before.simulated;
  d.reused = after.reused - before.reused;
  return d;
}

// What another rank's runs took is added to rank 0's account of the explain's time.
void Absorb(const nlohmann::json& j, ExplainTiming* t) {
  t->simulate += j.at("simulate").get<double>();
  t->render += j.at("render").get<double>();
  t->correlate += j.at("correlate").get<double>();
  t->grains += j.at("grains").get<double>();
  t->simulated += j.at("simulated").get<int>();
  t->reused += j.at("reused").get<int>();
}

dem::RunOutcome Failed(const std::string& why) {
  dem::RunOutcome o;
  o.failure = why;
  o.error = std::make_exception_ptr(std::runtime_error(why));
  return o;
}

std::string Labels(const std::vector<dem::RunRequest>& requests, const std::vector<std::size_t>& which) {
  std::string list;
  for (const std::size_t k : which) list += (list.empty() ? "" : ", ") + requests[k].label;
  return list;
}

}  // namespace

nlohmann::json ChangeJson(const dem::ModelChange& change) {
  return {{"modules", change.modules}, {"settings", change.settings}, {"realisation", change.realisation}};
}

dem::ModelChange ChangeFromJson(const nlohmann::json& j) {
  dem::ModelChange c;
  c.modules = j.at("modules").get<dem::ModuleSettings>();
  c.settings = j.at("settings").get<std::map<std::string, double>>();
  c.realisation = j.at("realisation").get<int>();
  return c;
}

ClusterExecutor::ClusterExecutor(const Cluster& cluster, dem::RunSchedule schedule, ExplainTiming* timing)
    : cluster_(cluster), schedule_(std::move(schedule)), timing_(timing) {}

ServingRanks::~ServingRanks() {
  if (!cluster_.root()) return;
  for (int r = 1; r < cluster_.size(); ++r) cluster_.Send(r, R"({"op": "stop"})");
}

std::vector<dem::RunOutcome> ClusterExecutor::Run(const dem::MeasureModel& measure,
                                                  const std::vector<dem::RunRequest>& requests) {
  std::vector<dem::RunOutcome> out(requests.size());
  std::vector<std::size_t> kept, to_run;
  for (std::size_t k = 0; k < requests.size(); ++k) {
    (schedule_.kept && schedule_.kept(requests[k]) ? kept : to_run).push_back(k);
  }
  const int ranks = cluster_.size();
  std::vector<std::vector<std::size_t>> shares(static_cast<std::size_t>(ranks));
  for (int r = 0; r < ranks; ++r) {
    for (const std::size_t j : ShareOf(to_run.size(), r, ranks)) shares[static_cast<std::size_t>(r)].push_back(to_run[j]);
  }
  if (!to_run.empty()) {
    std::string log;
    for (int r = 0; r < ranks; ++r) {
      const auto& share = shares[static_cast<std::size_t>(r)];
      if (!share.empty()) log += "; " + cluster_.NameOf(r) + ": " + Labels(requests, share);
    }
    std::fprintf(stderr, "explain: %zu run%s dealt over %d ranks%s%s\n", to_run.size(),
                 to_run.size() == 1 ? "" : "s", ranks, log.c_str(),
                 kept.empty() ? "" : (" (" + std::to_string(kept.size()) + " kept, read on rank 0)").c_str());
  }
  for (int r = 1; r < ranks; ++r) {
    const auto& share = shares[static_cast<std::size_t>(r)];
    if (share.empty()) continue;
    nlohmann::json runs = nlohmann::json::array();
    for (const std::size_t k : share) {
      runs.push_back({{"index", k}, {"label", requests[k].label}, {"change", ChangeJson(requests[k].change)}});
    }
    cluster_.Send(r, nlohmann::json{{"op", "run"}, {"runs", runs}}.dump());
  }
  {
    std::vector<dem::RunRequest> mine;
    for (const std::size_t k : shares[0]) mine.push_back(requests[k]);
    std::vector<dem::RunOutcome> done = dem::MeasureRuns(measure, mine, schedule_);
    for (std::size_t j = 0; j < shares[0].size(); ++j) out[shares[0][j]] = std::move(done[j]);
  }
  // The other ranks' runs, read here from the work folder with those kept before.
  std::vector<std::size_t> read = kept;
  int reread = 0;
  for (int r = 1; r < ranks; ++r) {
    if (shares[static_cast<std::size_t>(r)].empty()) continue;
    const nlohmann::json reply = nlohmann::json::parse(cluster_.Receive(r));
    if (timing_ != nullptr) Absorb(reply.at("timing"), timing_);
    for (const nlohmann::json& o : reply.at("outcomes")) {
      const auto k = o.at("index").get<std::size_t>();
      if (o.contains("failure")) {
        out[k] = Failed(o["failure"].get<std::string>() + " (on " + cluster_.NameOf(r) + ")");
      } else if (schedule_.kept && !schedule_.kept(requests[k])) {
        out[k] = Failed(requests[k].label + ": made on " + cluster_.NameOf(r) +
                        " but not found in the work folder from rank 0: the work folder must be on a file "
                        "system every rank shares (--work)");
      } else {
        read.push_back(k);
        ++reread;
      }
    }
  }
  std::vector<dem::RunRequest> again;
  for (const std::size_t k : read) again.push_back(requests[k]);
  std::vector<dem::RunOutcome> done = dem::MeasureRuns(measure, again, schedule_);
  for (std::size_t j = 0; j < read.size(); ++j) out[read[j]] = std::move(done[j]);
  if (timing_ != nullptr) timing_->reused -= reread;  // made on another rank, not reused
  return out;
}

void ServeRuns(const Cluster& cluster, const dem::RunSchedule& schedule, const dem::MeasureModel& measure,
               const ExplainTiming* timing, const std::string& setup_error) {
  for (;;) {
    const nlohmann::json j = nlohmann::json::parse(cluster.Receive(0));
    if (j.at("op") == "stop") return;
    std::vector<dem::RunRequest> requests;
    std::vector<std::size_t> index;
    for (const nlohmann::json& r : j.at("runs")) {
      requests.push_back({ChangeFromJson(r.at("change")), r.at("label").get<std::string>()});
      index.push_back(r.at("index").get<std::size_t>());
    }
    std::vector<dem::RunOutcome> outcomes;
    nlohmann::json timing_json = TimingJson(ExplainTiming{});
    if (!measure) {
      for (const dem::RunRequest& q : requests) outcomes.push_back(Failed(q.label + ": " + setup_error));
    } else {
      std::vector<std::size_t> all(requests.size());
      for (std::size_t k = 0; k < all.size(); ++k) all[k] = k;
      std::fprintf(stderr, "explain: %s runs %s\n", cluster.Name().c_str(), Labels(requests, all).c_str());
      const ExplainTiming before = timing != nullptr ? *timing : ExplainTiming{};
      outcomes = dem::MeasureRuns(measure, requests, schedule);
      if (timing != nullptr) timing_json = TimingJson(Difference(*timing, before));
    }
    nlohmann::json reply = {{"outcomes", nlohmann::json::array()}, {"timing", timing_json}};
    for (std::size_t k = 0; k < requests.size(); ++k) {
      nlohmann::json o = {{"index", index[k]}};
      if (outcomes[k].error) o["failure"] = outcomes[k].failure;
      reply["outcomes"].push_back(o);
    }
    cluster.Send(0, reply.dump());
  }
}

}  // namespace ctdic::explain_job
