// The processes of one job under an MPI launcher (mpirun, srun): its ranks. ct-dic's jobs whose runs do
// not depend on each other (explain's batches, series' pairs, validate's increments, conceal's first two
// simulations) deal those runs over the ranks; rank 0 drives the job and writes its outputs, and every
// rank uses its cores with OpenMP threads as a single process would. Without a launcher, or in a build
// without MPI, a job is one process: rank 0 of 1, and nothing here sends anything.
//
// Messages are strings (JSON), sent point to point. A rank waiting for one sleeps between polls instead
// of spinning, so that ranks sharing a node with the one at work leave it its cores.
#pragma once

#include <cstddef>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace ctdic {

class Cluster {
 public:
  // Joins the ranks when the process was started by an MPI launcher (its environment says so); else, or
  // without MPI in the build, the job is one process. Call once, before any thread starts.
  static void Start(int* argc, char*** argv);
  // Leaves them (MPI_Finalize), once, after the job.
  static void Stop();
  // Ends every rank's process now, with `code` (MPI_Abort): for a rank that cannot go on and cannot
  // tell the others.
  [[noreturn]] static void Abort(int code);
  static const Cluster& Get();
  static bool BuiltWithMpi();

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool root() const { return rank_ == 0; }
  // "rank 1 of 3 (node07)", for messages.
  std::string Name() const;
  std::string NameOf(int rank) const;

  void Send(int to, const std::string& message) const;
  std::string Receive(int from) const;
  // Every rank calls it: the root's `message` on every rank.
  std::string Broadcast(const std::string& message) const;
  // Every rank calls it: on the root, every rank's `message` by rank; elsewhere, empty.
  std::vector<std::string> Gather(const std::string& message) const;

 private:
  int rank_ = 0;
  int size_ = 1;
  std::vector<std::string> hosts_;  // by rank
};

// The tasks of `count` that `rank` of `size` takes: k with k % size == rank, in order.
std::vector<std::size_t> ShareOf(std::size_t count, int rank, int size);

// A task's outcome: its report (what `task` returned) or why it failed, and where it ran.
struct TaskOutcome {
  bool ok = false;
  std::string failure;
  int rank = 0;
  nlohmann::json report;
};

// Every rank calls it with the same `count`: the tasks 0..count-1, which must not depend on each other,
// dealt over the ranks (ShareOf), each rank running its own in order and stopping at its first failure
// (the rest of its share then fail as "not run"). Returns every task's outcome, in order, on every rank.
// `what` names the tasks in the log ("series: pairs").
std::vector<TaskOutcome> RunOverRanks(const Cluster& cluster, std::size_t count,
                                      const std::function<nlohmann::json(std::size_t)>& task, const std::string& what);

// A job's set-up made on the root and handed to every rank: `setup` runs on the root only and returns
// what the others need; if it throws, every other rank gets RootFailed (whose message is empty: the root
// reports the error), and the root rethrows. Every rank calls it.
nlohmann::json SetUpOnRoot(const Cluster& cluster, const std::function<nlohmann::json()>& setup);

// Thrown on a rank other than the root when the root has failed and reports why itself: such a rank
// ends without a message of its own.
struct RootFailed : std::runtime_error {
  RootFailed() : std::runtime_error("") {}
};

}  // namespace ctdic
