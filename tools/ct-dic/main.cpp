// ct-dic: X-ray CT direct shear toolkit. One binary, one subcommand per job.
//
// Exit codes: 0 success; 2 bad input, bad usage or a failed job, with one line on stderr.
#include <omp.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <exception>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "ctdic/cluster.hpp"
#include "dic/simd.hpp"

namespace {

constexpr int kExitFailure = 2;

int Fail(const std::string& message) {
  const ctdic::Cluster& cluster = ctdic::Cluster::Get();
  if (cluster.size() > 1 && !cluster.root()) {
    std::fprintf(stderr, "ct-dic: error on %s: %s\n", cluster.Name().c_str(), message.c_str());
  } else {
    std::fprintf(stderr, "ct-dic: error: %s\n", message.c_str());
  }
  return kExitFailure;
}

// The commands that deal their independent runs over MPI ranks; under a launcher, any other runs on
// rank 0 alone (its work is one job: --threads spreads it over the cores).
bool DealsOverRanks(const std::string& name) {
  return name == "explain" || name == "series" || name == "validate" || name == "conceal";
}

// The job on this rank (the whole job in one process), and its exit code.
int RunParsed(const std::vector<ctdic::Command>& commands) {
  const ctdic::Cluster& cluster = ctdic::Cluster::Get();
  try {
    for (const ctdic::Command& command : commands) {
      if (!command.parser->parsed()) continue;
      const std::string name = command.parser->get_name();
      if (cluster.size() > 1 && !DealsOverRanks(name)) {
        if (!cluster.root()) return 0;
        std::fprintf(stderr, "ct-dic: %s runs on rank 0 alone (%d ranks started): only explain, series, "
                             "validate and conceal deal their runs over ranks\n", name.c_str(), cluster.size());
      }
      command.run();
    }
  } catch (const ctdic::RootFailed&) {
    return kExitFailure;  // rank 0 says why
  } catch (const std::bad_alloc&) {
    return Fail("out of memory");
  } catch (const std::exception& e) {
    return Fail(e.what());
  }
  return 0;
}

// Working volumes up to glibc's largest threshold (32 MiB: crops, splines of crops, subsets' buffers) are
// taken from the heap and kept there when freed, instead of being mapped afresh, and faulted in page by
// page, each time: an explain makes dozens of them per run. It trades a little peak memory for time.
void KeepWorkingMemory() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
}

}  // namespace

int main(int argc, char** argv) {
  KeepWorkingMemory();
  CLI::App app{"ct-dic: X-ray CT direct shear experiments on granular soils (volume I/O, DVC, strain, DEM)"};
  app.set_version_flag("--version", std::string("ct-dic ") + CTDIC_VERSION);
  app.require_subcommand(1);
  int threads = 0;
  app.add_option("--threads", threads, "worker threads (default: all cores); results do not depend on it")
      ->check(CLI::Range(1, 1024));
  std::string simd = "auto";
  app.add_option("--simd", simd,
                 "vector instructions of DVC's inner loop: auto (the fastest this processor runs), baseline, avx2 or "
                 "avx512; the paths agree to well under 1e-6 voxel (default: CTDIC_SIMD, else auto)")
      ->check(CLI::IsMember({"auto", "baseline", "avx2", "avx512"}));
  app.fallthrough();

  const std::vector<ctdic::Command> commands = {
      ctdic::AddInfo(app),     ctdic::AddConvert(app), ctdic::AddPhantom(app),  ctdic::AddCorrelate(app),
      ctdic::AddExport(app),   ctdic::AddSeries(app),  ctdic::AddSimulate(app), ctdic::AddRender(app),
      ctdic::AddValidate(app), ctdic::AddConceal(app), ctdic::AddExplain(app),  ctdic::AddGrains(app)};
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitFailure;
  }
  if (threads > 0) omp_set_num_threads(threads);
  try {
    if (app.get_option("--simd")->count() > 0) dic::SetSimdPath(simd);
    dic::ActiveSimdPath();  // a bad CTDIC_SIMD is refused here, before any work
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "ct-dic: %s\n", e.what());
    return kExitFailure;
  }

  ctdic::Cluster::Start(&argc, &argv);
  // One job, one arithmetic: every rank takes rank 0's path, so that the result does not depend on
  // which nodes the ranks land on.
  const ctdic::Cluster& cluster = ctdic::Cluster::Get();
  if (cluster.size() > 1) {
    const std::string path = cluster.Broadcast(std::string(dic::SimdPathName(dic::ActiveSimdPath())));
    try {
      dic::SetSimdPath(path);
    } catch (const std::invalid_argument& e) {
      std::fprintf(stderr, "ct-dic: %s: rank 0 runs DVC on the %s path: %s\n", cluster.Name().c_str(), path.c_str(),
                   e.what());
      ctdic::Cluster::Abort(kExitFailure);
    }
  }
  const int code = RunParsed(commands);
  ctdic::Cluster::Stop();
  return code;
}
