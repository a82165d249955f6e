// ct-dic phantom OUT: a synthetic granular scan with exactly known grain motion.
#include <algorithm>
#include <cmath>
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
  double shear = 0.0;  // lower box displacement along x (voxels)
  double band = 16.0;  // shear band thickness (voxels)
  bool slices = false;
  bool solid_fraction_given = false;
  bool force = false;
};

void RunPhantom(PhantomArgs& args) {
  args.options.dims = {args.size[0], args.size[1], args.size[2]};
  // Walls lower the density a packing reaches (grains cannot interlock across a flat face).
  if (args.options.box.enabled && !args.solid_fraction_given) args.options.solid_fraction = 0.5;
  std::string why;
  if (!args.options.IsValid(&why)) throw UsageError("phantom: " + why);
  std::array<double, 3> spacing{};
  if (!dic::ParseSpacing(args.spacing, &spacing)) throw UsageError("--spacing: expected S or SX,SY,SZ in mm");
  const dic::SaveOptions save = MakeSaveOptions(args.type, args.compression);
  RefuseExistingOutput(args.output, args.force);

  const std::vector<dem::PhantomGrain> grains = dem::PlaceGrains(args.options);
  const std::array<double, 3> shift = {args.translate[0], args.translate[1], args.translate[2]};
  // Everything moves by the translation; with --shear the lower half moves on by `shear` along x,
  // with a linear band of thickness `band` about the shear plane and grains in it turning with the shear.
  const double plane = args.options.box.PlaneZ(args.options.dims);
  const double shear = args.shear;
  const double band = std::max(args.band, 1e-6);
  const auto lower_share = [plane, band](double z) { return std::clamp(0.5 - (z - plane) / band, 0.0, 1.0); };
  dem::PhantomScene scene;
  scene.displacement = [shift, shear, lower_share](const std::array<double, 3>& c) {
    return std::array<double, 3>{shift[0] + shear * lower_share(c[2]), shift[1], shift[2]};
  };
  scene.rotation = [shear, band, plane](const std::array<double, 3>& c) {
    // Half the shear rate in the band: the continuum spin about y.
    const double in_band = std::abs(c[2] - plane) < 0.5 * band ? 1.0 : 0.0;
    return std::array<double, 3>{0.0, -0.5 * shear / band * in_band, 0.0};
  };
  const std::array<double, 3> centre = {0.5 * static_cast<double>(args.options.dims.nx - 1),
                                        0.5 * static_cast<double>(args.options.dims.ny - 1), plane};
  scene.lower_box = {{shift[0] + shear, shift[1], shift[2]}, {}, centre};
  scene.upper_box = {shift, {}, centre};
  dic::Volume volume = dem::RenderPhantom(grains, args.options, scene, args.noise_stream);
  volume.spacing_mm = spacing;
  if (args.slices) {
    dic::SaveTiffSliceFolder(volume, args.output, "slice_", save);
  } else {
    dic::SaveVolume(volume, args.output, save);
  }
  std::printf("wrote %s: %s voxels, %zu grains, translation %g, %g, %g voxels", args.output.c_str(),
              dic::ToString(volume.dims()).c_str(), grains.size(), shift[0], shift[1], shift[2]);
  if (shear != 0.0) std::printf(", lower half sheared by %g voxels along x about z = %.1f", shear, plane);
  std::printf("%s\n", args.options.box.enabled ? ", box walls drawn" : "");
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
  cmd->add_flag("--box-walls", args->options.box.enabled,
               "draw the aluminium walls of a two-half shear box around the grains (they move with their halves)");
  cmd->add_option("--shear", args->shear,
                  "move the lower half (walls and soil) this far along x, voxels; a linear shear band joins the halves")
      ->capture_default_str();
  cmd->add_option("--band", args->band, "shear band thickness, voxels")->check(CLI::Range(0.0, 1e4))
      ->capture_default_str();
  cmd->add_option_function<double>(
         "--solid-fraction",
         [args](double f) {
           args->options.solid_fraction = f;
           args->solid_fraction_given = true;
         },
         "share of the volume inside grains (default 0.55, 0.5 with --box-walls)")
      ->check(CLI::Range(0.01, 0.7));
  cmd->add_option("--spacing", args->spacing, "voxel size in mm, S or SX,SY,SZ")->capture_default_str();
  cmd->add_option("--type", args->type, "sample type: uint8, uint16, float32")->capture_default_str();
  cmd->add_option("--compression", args->compression, "TIFF compression: none, deflate, lzw")->capture_default_str();
  cmd->add_flag("--slices", args->slices, "write a folder of 2-D TIFF slices");
  cmd->add_flag("--force", args->force, "replace the output if it exists");
  return {cmd, [args] { RunPhantom(*args); }};
}

}  // namespace ctdic
