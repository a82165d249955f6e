// ct-dic convert IN OUT: rewrite a scan in another format or sample type.
#include <cstdio>
#include <filesystem>

#include "cli_common.hpp"

namespace ctdic {
namespace {

struct ConvertArgs {
  std::string input;
  std::string output;
  std::string spacing;
  std::string type;
  std::string compression = "deflate";
  bool slices = false;
  bool force = false;
};

void RunConvert(const ConvertArgs& args) {
  dic::SaveOptions save = MakeSaveOptions(args.type, args.compression);
  RefuseExistingOutput(args.output, args.force);

  dic::Volume volume;
  {
    ProgressBar bar("loading");
    volume = dic::LoadVolume(args.input, MakeLoadOptions(args.spacing, &bar));
  }
  ProgressBar bar("writing");
  save.progress = bar.Callback();
  if (args.slices) {
    const std::string prefix = std::filesystem::path(args.output).filename().string() + "_";
    dic::SaveTiffSliceFolder(volume, args.output, prefix, save);
  } else {
    dic::SaveVolume(volume, args.output, save);
  }
  bar.Finish();
  std::printf("wrote %s: %s voxels, %s, spacing %s mm\n", args.output.c_str(), dic::ToString(volume.dims()).c_str(),
              dic::ToString(save.sample_type.value_or(volume.source_type)), FormatTriple(volume.spacing_mm).c_str());
}

}  // namespace

Command AddConvert(CLI::App& app) {
  auto args = std::make_shared<ConvertArgs>();
  CLI::App* cmd = app.add_subcommand("convert", "Convert a scan between formats and sample types");
  cmd->add_option("input", args->input, "scan to read (any format ct-dic reads)")->required();
  cmd->add_option("output", args->output, "file to write: .tif, .mha, .nrrd, .nii, .nii.gz (or a folder with --slices)")
      ->required();
  AddSpacingOption(cmd, &args->spacing);
  cmd->add_option("--type", args->type, "sample type written: uint8, uint16, float32 (default: as read)");
  cmd->add_option("--compression", args->compression, "TIFF compression: none, deflate, lzw")
      ->capture_default_str();
  cmd->add_flag("--slices", args->slices, "write a folder of 2-D TIFF slices instead of one file");
  cmd->add_flag("--force", args->force, "replace the output if it exists");
  return {cmd, [args] { RunConvert(*args); }};
}

}  // namespace ctdic
