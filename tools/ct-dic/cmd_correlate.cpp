// ct-dic correlate REF DEF -o OUT: digital volume correlation on a grid of points.
#include <chrono>

#include "cli_common.hpp"
#include "ctdic/correlate_pair.hpp"

namespace ctdic {
namespace {

struct CorrelateArgs {
  std::string reference;
  std::string deformed;
  std::string output;
  CorrelateSettings settings;
};

void RunCorrelate(CorrelateArgs& args) {
  PrepareSettings(&args.settings);
  RequireOutputFolder(args.output, args.settings.force);
  const auto t0 = std::chrono::steady_clock::now();
  const auto [ref, def] = LoadScanPair(args.reference, args.deformed, args.settings);
  LoadMask(ref, &args.settings);
  PairNames names{args.reference, args.deformed, SecondsSince(t0)};
  CorrelatePair(ref, def, names, args.settings, args.output);
}

}  // namespace

Command AddCorrelate(CLI::App& app) {
  auto args = std::make_shared<CorrelateArgs>();
  CLI::App* cmd = app.add_subcommand("correlate", "Digital volume correlation: displacement on a grid of points");
  cmd->add_option("reference", args->reference, "reference scan")->required();
  cmd->add_option("deformed", args->deformed, "deformed scan")->required();
  cmd->add_option("-o,--output", args->output,
                  "output folder: points.csv, strain.csv, field.vti, maps/*.png, summary.json (tiff/ with --tiff)")
      ->required();
  AddCorrelateOptions(cmd, &args->settings);
  return {cmd, [args] { RunCorrelate(*args); }};
}

}  // namespace ctdic
