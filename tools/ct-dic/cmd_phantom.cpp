// ct-dic phantom OUT: a synthetic granular scan with exactly known grain motion.
#include <cstdio>
#include <filesystem>

#include "cli_common.hpp"
#include "dem/phantom.hpp"

namespace ctdic {
namespace {

struct PhantomArgs {
  std::string output;
  std::vector<int64_t> size = {96, 96, 96};
  std::vector<double> translate = {0.0, 0.0, 0.0};
  std::string spacing = "0.1";
  std::string type = "uint8";
  std::string compression = "deflate";
  dem::PhantomOptions options;
  uint64_t noise_stream = 0;
  bool slices = false;
  bool force = false;
};

void RunPhantom(PhantomArgs& args) {
  args.options.dims = {args.size[0], args.size[1], args.size[2]};
  std::string why;
  if (!args.options.IsValid(&why)) throw UsageError("phantom: " + why);
  std::array<double, 3> spacing{};
  if (!dic::ParseSpacing(args.spacing, &spacing)) throw UsageError("--spacing: expected S or SX,SY,SZ in mm");
  const dic::SaveOptions save = MakeSaveOptions(args.type, args.compression);
  RefuseExistingOutput(args.output, args.force);

  const std::vector<dem::PhantomGrain> grains = dem::PlaceGrains(args.options);
  const std::array<double, 3> shift = {args.translate[0], args.translate[1], args.translate[2]};
  dic::Volume volume = dem::RenderPhantom(
      grains, args.options, [shift](const std::array<double, 3>&) { return shift; }, args.noise_stream);
  volume.spacing_mm = spacing;
  if (args.slices) {
    dic::SaveTiffSliceFolder(volume, args.output, "slice_", save);
  } else {
    dic::SaveVolume(volume, args.output, save);
  }
  std::printf("wrote %s: %s voxels, %zu grains, translation %g, %g, %g voxels\n", args.output.c_str(),
              dic::ToString(volume.dims()).c_str(), grains.size(), shift[0], shift[1], shift[2]);
}

}  // namespace

Command AddPhantom(CLI::App& app) {
  auto args = std::make_shared<PhantomArgs>();
  CLI::App* cmd =
      app.add_subcommand("phantom", "Render a synthetic granular scan (two phases, textured grains, blur, noise)");
  cmd->add_option("output", args->output, "file to write (.tif, .mha, ...) or folder with --slices")->required();
  cmd->add_option("--size", args->size, "X Y Z voxels")->expected(3)->check(CLI::Range(int64_t{8}, int64_t{4096}))
      ->capture_default_str();
  cmd->add_option("--seed", args->options.seed, "grain placement and texture seed")->capture_default_str();
  cmd->add_option("--translate", args->translate, "rigid translation of every grain, voxels (X Y Z)")
      ->expected(3)
      ->capture_default_str();
  cmd->add_option("--noise", args->options.noise_sigma, "Gaussian noise sigma, grey levels")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  cmd->add_option("--noise-stream", args->noise_stream, "noise realisation (use a different one per scan)")
      ->capture_default_str();
  cmd->add_option("--blur", args->options.blur_sigma, "Gaussian point spread sigma, voxels")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  cmd->add_option("--tire-fraction", args->options.tire_chip_fraction, "share of grains that are tire chips")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--spacing", args->spacing, "voxel size in mm, S or SX,SY,SZ")->capture_default_str();
  cmd->add_option("--type", args->type, "sample type: uint8, uint16, float32")->capture_default_str();
  cmd->add_option("--compression", args->compression, "TIFF compression: none, deflate, lzw")->capture_default_str();
  cmd->add_flag("--slices", args->slices, "write a folder of 2-D TIFF slices");
  cmd->add_flag("--force", args->force, "replace the output if it exists");
  return {cmd, [args] { RunPhantom(*args); }};
}

}  // namespace ctdic
