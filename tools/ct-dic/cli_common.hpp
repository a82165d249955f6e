// Shared pieces of the ct-dic subcommands: progress on stderr, option parsing, formatting.
#pragma once

#include <CLI/CLI.hpp>

#include <array>
#include <chrono>
#include <functional>
#include <stdexcept>
#include <string>

#include "dic/volume.hpp"
#include "dic/volume_io.hpp"

namespace ctdic {

// Bad command-line values found after parsing (exit code 2, like parse errors).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A one-line progress bar on stderr, drawn only when stderr is a terminal.
class ProgressBar {
 public:
  explicit ProgressBar(std::string label);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void Update(double fraction);
  // Clears the bar line.
  void Finish();
  dic::ProgressCallback Callback() {
    return [this](double f) { Update(f); };
  }

 private:
  std::string label_;
  bool enabled_;
  int last_percent_ = -1;
  std::chrono::steady_clock::time_point start_;
};

// "12.3 MiB".
std::string FormatBytes(double bytes);
// "0.1 x 0.1 x 0.2".
std::string FormatTriple(const std::array<double, 3>& v, int precision = 6);

// Adds --spacing to a subcommand; the value lands in *spacing (validated by dic::ParseSpacing).
CLI::Option* AddSpacingOption(CLI::App* command, std::string* spacing_text);
// LoadOptions from the --spacing text ("" means from the file) and a progress bar.
dic::LoadOptions MakeLoadOptions(const std::string& spacing_text, ProgressBar* bar);

// SaveOptions from --type ("" keeps the scan's own sample type) and --compression; UsageError naming
// the option otherwise.
dic::SaveOptions MakeSaveOptions(const std::string& type, const std::string& compression);

// Total size on disk of a scan: a file, or the TIFF files of a slice folder.
double DiskBytes(const std::string& path);
// "multi-page TIFF", "TIFF slice folder", "MetaImage", ...
std::string DescribeFormat(const std::string& path);

// Throws UsageError if `path` exists and `force` is not set.
void RefuseExistingOutput(const std::string& path, bool force);

// A name for a text (a measurement key, a file's contents): its 64-bit FNV-1a hash in 16 hex digits.
std::string HashHex(const std::string& text);

// Writes `text` to `path`; UsageError naming the file if it cannot.
void WriteTextFile(const std::string& path, const std::string& text);

// Seconds of wall time since `start`.
inline double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// A subcommand: its parser and what it runs once the command line has been parsed.
struct Command {
  CLI::App* parser = nullptr;
  std::function<void()> run;
};

Command AddInfo(CLI::App& app);
Command AddConvert(CLI::App& app);
Command AddPhantom(CLI::App& app);
Command AddCorrelate(CLI::App& app);
Command AddExport(CLI::App& app);
Command AddSeries(CLI::App& app);
Command AddSimulate(CLI::App& app);
Command AddRender(CLI::App& app);
Command AddValidate(CLI::App& app);
Command AddExplain(CLI::App& app);
Command AddConceal(CLI::App& app);
Command AddGrains(CLI::App& app);

}  // namespace ctdic
