// The ranks of a job: MPI where the build has it and a launcher started the process, else one process.
#include "ctdic/cluster.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <thread>

#if defined(CTDIC_WITH_MPI)
#include <mpi.h>
#endif

namespace ctdic {
namespace {

Cluster& Instance() {
  static Cluster cluster;
  return cluster;
}

bool started = false;

// Whether an MPI launcher started this process: Open MPI's mpirun, a PMIx launcher (srun --mpi=pmix,
// prterun) or a PMI one (MPICH's hydra, srun --mpi=pmi2) says so in the environment. Without one,
// MPI_Init would make a singleton, with nothing to gain and its start-up to pay.
bool LaunchedByMpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"}) {
    if (std::getenv(v) != nullptr) return true;
  }
  return false;
}

std::string HostName() {
  char name[256] = {};
  if (gethostname(name, sizeof name - 1) != 0) return "?";
  return name;
}

constexpr int kTag = 7;

}  // namespace

#if defined(CTDIC_WITH_MPI)

bool Cluster::BuiltWithMpi() { return true; }

// Every method of Cluster but Start and Stop is called from the main thread only (MPI_THREAD_FUNNELED):
// the jobs' own threads never send.
void Cluster::Start(int* argc, char*** argv) {
  Cluster& c = Instance();
  c.hosts_ = {HostName()};
  if (!LaunchedByMpi()) return;
  int provided = 0;
  MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
  started = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &c.rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &c.size_);
  char mine[256] = {};
  const std::string host = HostName();
  std::copy_n(host.begin(), std::min<std::size_t>(host.size(), sizeof mine - 1), mine);
  std::vector<char> all(sizeof mine * static_cast<std::size_t>(c.size_));
  MPI_Allgather(mine, sizeof mine, MPI_CHAR, all.data(), sizeof mine, MPI_CHAR, MPI_COMM_WORLD);
  c.hosts_.clear();
  for (int r = 0; r < c.size_; ++r) c.hosts_.emplace_back(all.data() + sizeof mine * static_cast<std::size_t>(r));
}

void Cluster::Stop() {
  if (!started) return;
  started = false;
  MPI_Finalize();
}

void Cluster::Abort(int code) {
  if (started) MPI_Abort(MPI_COMM_WORLD, code);
  std::_Exit(code);
}

void Cluster::Send(int to, const std::string& message) const {
  MPI_Send(message.data(), static_cast<int>(message.size()), MPI_CHAR, to, kTag, MPI_COMM_WORLD);
}

std::string Cluster::Receive(int from) const {
  // Polled, with a sleep that grows to 20 ms: MPI_Recv would spin on a core for as long as it waits
  // (a worker through all of explain's serial fit steps).
  auto pause = std::chrono::microseconds(50);
  MPI_Status status;
  for (;;) {
    int ready = 0;
    MPI_Iprobe(from, kTag, MPI_COMM_WORLD, &ready, &status);
    if (ready) break;
    std::this_thread::sleep_for(pause);
    pause = std::min(pause * 2, std::chrono::microseconds(20000));
  }
  int count = 0;
  MPI_Get_count(&status, MPI_CHAR, &count);
  std::string message(static_cast<std::size_t>(count), '\0');
  MPI_Recv(message.data(), count, MPI_CHAR, from, kTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  return message;
}

#else

bool Cluster::BuiltWithMpi() { return false; }

void Cluster::Start(int*, char***) {
  Instance().hosts_ = {HostName()};
  if (LaunchedByMpi()) {
    std::fprintf(stderr, "ct-dic: warning: started by an MPI launcher, but this build has no MPI: every rank "
                         "runs the whole job on its own (rebuild with Open MPI's libopenmpi-dev installed)\n");
  }
}

void Cluster::Stop() {}

void Cluster::Abort(int code) { std::_Exit(code); }

void Cluster::Send(int, const std::string&) const {
  throw std::logic_error("Cluster::Send: one process has no other rank");
}

std::string Cluster::Receive(int) const { throw std::logic_error("Cluster::Receive: one process has no other rank"); }

#endif

const Cluster& Cluster::Get() { return Instance(); }

std::string Cluster::NameOf(int rank) const {
  const std::string host = rank < static_cast<int>(hosts_.size()) ? hosts_[static_cast<std::size_t>(rank)] : "?";
  return "rank " + std::to_string(rank) + " of " + std::to_string(size_) + " (" + host + ")";
}

std::string Cluster::Name() const { return NameOf(rank_); }

std::string Cluster::Broadcast(const std::string& message) const {
  if (size_ == 1) return message;
  if (!root()) return Receive(0);
  for (int r = 1; r < size_; ++r) Send(r, message);
  return message;
}

std::vector<std::string> Cluster::Gather(const std::string& message) const {
  if (!root()) {
    Send(0, message);
    return {};
  }
  std::vector<std::string> all{message};
  for (int r = 1; r < size_; ++r) all.push_back(Receive(r));
  return all;
}

std::vector<std::size_t> ShareOf(std::size_t count, int rank, int size) {
  std::vector<std::size_t> share;
  for (std::size_t k = static_cast<std::size_t>(rank); k < count; k += static_cast<std::size_t>(size)) {
    share.push_back(k);
  }
  return share;
}

std::vector<TaskOutcome> RunOverRanks(const Cluster& cluster, std::size_t count,
                                      const std::function<nlohmann::json(std::size_t)>& task, const std::string& what) {
  if (cluster.size() > 1 && cluster.root() && count > 0) {
    std::string shares;
    for (int r = 0; r < cluster.size(); ++r) {
      shares += (r ? "; " : "") + cluster.NameOf(r) + ": " + std::to_string(ShareOf(count, r, cluster.size()).size());
    }
    std::fprintf(stderr, "%s: %zu dealt over %d ranks (%s)\n", what.c_str(), count, cluster.size(), shares.c_str());
  }
  nlohmann::json mine = nlohmann::json::array();
  std::string failed;  // this rank's first failure: the rest of its share is not run
  for (const std::size_t k : ShareOf(count, cluster.rank(), cluster.size())) {
    nlohmann::json o = {{"task", k}, {"rank", cluster.rank()}};
    if (!failed.empty()) {
      o["failure"] = "not run: an earlier one on " + cluster.Name() + " failed (" + failed + ")";
    } else {
      try {
        o["report"] = task(k);
      } catch (const std::exception& e) {
        failed = e.what();
        o["failure"] = failed;
      }
    }
    mine.push_back(o);
  }
  std::vector<TaskOutcome> out(count);
  const auto read = [&out](const nlohmann::json& list) {
    for (const nlohmann::json& o : list) {
      TaskOutcome& t = out.at(o.at("task").get<std::size_t>());
      t.rank = o.at("rank").get<int>();
      t.ok = !o.contains("failure");
      t.failure = o.value("failure", "");
      if (o.contains("report")) t.report = o["report"];
    }
  };
  if (cluster.size() == 1) {
    read(mine);
    return out;
  }
  nlohmann::json all = nlohmann::json::array();
  if (cluster.root()) {
    for (const std::string& m : cluster.Gather(mine.dump())) all.push_back(nlohmann::json::parse(m));
  } else {
    cluster.Gather(mine.dump());
  }
  all = nlohmann::json::parse(cluster.Broadcast(all.dump()));
  for (const nlohmann::json& list : all) read(list);
  return out;
}

nlohmann::json SetUpOnRoot(const Cluster& cluster, const std::function<nlohmann::json()>& setup) {
  if (cluster.size() == 1) return setup();
  if (!cluster.root()) {
    const nlohmann::json j = nlohmann::json::parse(cluster.Receive(0));
    if (j.contains("root_failed")) throw RootFailed();
    return j.at("setup");
  }
  nlohmann::json made;
  try {
    made = setup();
  } catch (...) {
    cluster.Broadcast(nlohmann::json{{"root_failed", true}}.dump());
    throw;
  }
  cluster.Broadcast(nlohmann::json{{"setup", made}}.dump());
  return made;
}

}  // namespace ctdic
