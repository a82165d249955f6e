// Explain end to end: the recording checked and measured, the model measured the same way, the
// explanation, the answer's score, and the report.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>

#include "ctdic/cluster.hpp"
#include "ctdic/explain_job.hpp"
#include "ctdic/files.hpp"
#include "dem/explain_report.hpp"
#include "dem/state_io.hpp"
#include "explain_job/cluster_runs.hpp"
#include "explain_job/measure.hpp"
#include "explain_job/report.hpp"

namespace fs = std::filesystem;

namespace ctdic {
namespace {

// The packings' jitter by default, as a share of the voxel: about what the grains' centres are known to
// when found in a scan.
constexpr double kJitterShareOfVoxel = 0.06;

// The output folder, made, and the folder the model's runs are kept in. On the recording's own grains
// every run starts from them (written to OUTPUT/grains.csv), each packing of the model jittered by its
// seed, and its runs are kept apart from the model's own packings' (runs-grains-HASH, by the grains'
// file); `job` gains the overrides that say so, and `config` is loaded again with them.
std::string PrepareOutput(ExplainJob& job, const Recording& recording, dem::SimulationConfig& config,
                          double* jitter_mm) {
  const fs::path out(job.output);
  std::error_code ec;
  if (fs::exists(out / "explain.json") && !job.settings.force) {
    throw UsageError(job.output + ": holds an explanation already (use --force to redo it; OUT/work is reused)");
  }
  const fs::path work = job.work.empty() ? out / "work" : fs::path(job.work);
  fs::create_directories(out / "figures", ec);
  if (ec) throw UsageError(job.output + ": cannot create the folder: " + ec.message());
  fs::path runs_folder = work / "runs";
  *jitter_mm = 0.0;
  if (recording.grains) {
    const fs::path file = fs::absolute(out / "grains.csv");
    dem::WriteStatesCsv(recording.grains->clumps, file.string());
    const std::array<double, 3>& voxel = recording.fov.voxel_mm;
    *jitter_mm = job.packing_jitter_mm >= 0.0 ? job.packing_jitter_mm
                                              : kJitterShareOfVoxel * (voxel[0] + voxel[1] + voxel[2]) / 3.0;
    char j[64];
    std::snprintf(j, sizeof j, "%.6g", *jitter_mm);
    job.overrides.push_back("packing.from=" + file.string());
    job.overrides.push_back(std::string("packing.jitter_mm=") + j);
    config = dem::LoadConfig(job.model, job.overrides);
    std::ifstream in(file, std::ios::binary);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    runs_folder = work / ("runs-grains-" + HashHex(text + j).substr(0, 8));
  }
  fs::create_directories(runs_folder, ec);
  if (ec) throw UsageError(runs_folder.string() + ": cannot create the folder: " + ec.message());
  if (job.settings.spacing.empty()) {
    const std::array<double, 3>& voxel = recording.fov.voxel_mm;
    job.settings.spacing =
        std::to_string(voxel[0]) + "," + std::to_string(voxel[1]) + "," + std::to_string(voxel[2]);
  }
  return runs_folder.string();
}

// The recording's observables: its fields (kept in OUTPUT/recording while measured the same way), the
// grains' rotations where its scans show the model's clumps and the platen's tilt where they show a
// platen (if they do not, the explanation goes on without them, and says so), and its curves.
Measured MeasureRecording(const ExplainJob& job, const dem::SimulationConfig& config, const Recording& recording,
                          const std::string& key, ScanObservables* scans, ExplainTiming* time) {
  const Experiment& e = recording.experiment;
  const fs::path out(job.output);
  const dem::FieldFrame frame = FrameOf(config, recording.fov);
  std::fprintf(stderr, "explain: measuring the recording (%zu scans)\n", e.scans.size());
  Measured m;
  std::error_code ec;
  const auto t0 = std::chrono::steady_clock::now();
  if (explain_job::KeptKey(out / "recording" / "measurement.key") != key) fs::remove_all(out / "recording", ec);
  m.observables = explain_job::MeasureFields(e.scans, job.settings, frame, out / "recording");
  WriteTextFile((out / "recording" / "measurement.key").string(), key);
  time->recording = SecondsSince(t0);
  scans->rotations = job.rotations;
  scans->rotations_left_out = job.rotations ? "" : "--no-grain-rotations";
  const explain_job::ScanMeasures own = explain_job::MeasureScans(
      e.scans, config, recording.fov, frame, out / "recording" / "grains", job.rotations, true, &time->grains);
  if (!own.rotations_left_out.empty()) {
    scans->rotations_left_out = own.rotations_left_out;
    scans->rotations = false;
    std::fprintf(stderr, "explain: warning: the grains' rotations are left out: %s\n", own.rotations_left_out.c_str());
  }
  if (own.tilts.empty()) {
    scans->platen_left_out = own.tilts_left_out.front();
    scans->platen_tilts = false;
    std::fprintf(stderr, "explain: warning: the platen's tilt is left out: %s\n", scans->platen_left_out.c_str());
  } else {
    for (const std::string& why : own.tilts_left_out) {
      std::fprintf(stderr, "explain: warning: the platen's tilt is left out of one scan: %s\n", why.c_str());
    }
  }
  m.observables.insert(m.observables.end(), own.rotations.begin(), own.rotations.end());
  m.observables.insert(m.observables.end(), own.tilts.begin(), own.tilts.end());
  if (recording.curve) {
    const auto c = dem::CurveObservables(*recording.curve, explain_job::CurvePoints(e));
    m.observables.insert(m.observables.end(), c.begin(), c.end());
    m.curve = recording.curve;
  }
  return m;
}

// What explain.json holds beyond the method's account: what was measured, the packing, the time.
void AddJobJson(const Recording& recording, const ScanObservables& scans, const ExplainTiming& time,
                const dem::ExplainOptions& options, double seconds, double jitter_mm, nlohmann::json& j) {
  j["grain_rotations"] = {{"measured", scans.rotations_left_out.empty()}, {"left_out_because", scans.rotations_left_out}};
  j["platen_tilt"] = {{"measured", scans.platen_tilts}, {"left_out_because", scans.platen_left_out}};
  if (recording.grains) {
    const dem::GrainsResult& g = *recording.grains;
    j["packing"] = {{"from_scan", recording.experiment.scans[0].name},
                    {"file", "grains.csv"},
                    {"clumps", g.clumps.size()},
                    {"spheres_unpaired", g.unpaired},
                    {"solid_mm3", g.solid_mm3},
                    {"clumps_mm3", g.clumps_mm3},
                    {"jitter_mm", jitter_mm}};
  }
  j["seconds"] = seconds;
  j["time_s"] = {{"recording_fields", time.recording}, {"simulation", time.simulate},
                 {"render", time.render},              {"correlation", time.correlate},
                 {"grains", time.grains},              {"runs_simulated", time.simulated},
                 {"runs_reused", time.reused},         {"runs_at_once", options.schedule.at_once},
                 {"ranks", time.ranks}};
}

// The last lines on stderr: the verdict, what no run reached, the answer's score.
void SayDone(const ExplainJob& job, const dem::ExplainResult& r, const nlohmann::json& answer) {
  std::fprintf(stderr, "explain: %s (misfit %.3g -> %.3g) -> %s (report.md, explain.json)\n", r.VerdictText().c_str(),
               r.before.chi2, r.after.chi2, job.output.c_str());
  for (const dem::Unreached& u : r.unreached) {
    std::fprintf(stderr, "explain: beyond every one of the %d runs: %s, %s%s%s (%.4g; the runs %.4g to %.4g)\n",
                 r.runs_made, u.recording.name.c_str(), u.recording.region.c_str(),
                 u.recording.increment.empty() ? "" : ", ", u.recording.increment.c_str(), u.recording.value,
                 u.runs_lo, u.runs_hi);
  }
  if (answer.is_object()) std::fprintf(stderr, "explain: against the answer: %s\n", answer.dump().c_str());
}

// What the other ranks need to measure the model as rank 0 does: the overrides and spacing the
// recording added to the job, where the runs are kept, how they are measured, what the scans show.
nlohmann::json SetupJson(const ExplainJob& job, const std::string& runs_folder, const std::string& key,
                         const ScanObservables& scans) {
  return {{"overrides", job.overrides},
          {"spacing", job.settings.spacing},
          {"runs_folder", runs_folder},
          {"key", key},
          {"scans",
           {{"rotations", scans.rotations},
            {"rotations_left_out", scans.rotations_left_out},
            {"platen_tilts", scans.platen_tilts},
            {"platen_left_out", scans.platen_left_out}}}};
}

}  // namespace

dem::ExplainResult RunExplainJob(ExplainJob job) {
  const Cluster& cluster = Cluster::Get();
  const auto t0 = std::chrono::steady_clock::now();
  dem::SimulationConfig config;
  Recording recording;
  double jitter_mm = 0.0;
  std::string runs_folder, key;
  ScanObservables scans;
  ExplainTiming recording_time;
  Measured measured;
  // Everything up to the model's runs happens here, on rank 0: a recording that cannot be read is
  // refused before any other rank starts.
  SetUpOnRoot(cluster, [&] {
    config = dem::LoadConfig(job.model, job.overrides);
    if (!job.answer.empty() && !fs::is_regular_file(job.answer)) throw UsageError("--answer " + job.answer + ": no such file");
    recording = ReadRecording(job.recording, config, job.packing_from_scan);
    runs_folder = PrepareOutput(job, recording, config, &jitter_mm);
    key = explain_job::MeasurementKey(recording.imaging, recording.fov, job.settings);
    measured = MeasureRecording(job, config, recording, key, &scans, &recording_time);
    return SetupJson(job, runs_folder, key, scans);
  });
  const explain_job::ServingRanks serving(cluster);

  ModelMeasurement model(job, config, recording, runs_folder, key, scans);
  model.timing() = recording_time;
  model.timing().ranks = cluster.size();
  dem::ExplainOptions options = ExplainOptionsFor(config, job);
  options.schedule.kept = [&model](const dem::RunRequest& q) { return model.Kept(q); };
  const dem::MeasureModel measure = model.AsMeasureModel();
  std::unique_ptr<dem::RunExecutor> executor;
  if (cluster.size() > 1) {
    executor = std::make_unique<explain_job::ClusterExecutor>(cluster, options.schedule, &model.timing());
  } else {
    executor = std::make_unique<dem::ThreadExecutor>(options.schedule);
  }
  const dem::ExplainResult r = dem::Explain(measured.observables, measure, options, *executor);

  // explain.json's time is the explanation's; the answer's own runs, made only to score it, come after.
  const double seconds = SecondsSince(t0);
  nlohmann::json j = dem::ExplainJson(r);
  AddJobJson(recording, scans, model.timing(), options, seconds, jitter_mm, j);
  const nlohmann::json answer =
      job.answer.empty() ? nlohmann::json() : explain_job::AnswerJson(job.answer, r, options, measure, *executor);
  if (answer.is_object()) j["answer"] = answer;
  const fs::path out(job.output);
  std::vector<std::string> figures = explain_job::WriteFigures(r, measured, model.runs(), recording.experiment,
                                                              scans.platen_tilts, out / "figures");
  WriteTextFile((out / "explain.json").string(), j.dump(2) + "\n");
  const explain_job::ReportContext report{job,  recording, r,         options, scans, model.timing(),
                                          seconds, jitter_mm, answer, std::move(figures)};
  WriteTextFile((out / "report.md").string(), explain_job::ReportMarkdown(report));
  SayDone(job, r, answer);
  return r;
}

void ServeExplainJob(ExplainJob job) {
  const Cluster& cluster = Cluster::Get();
  const nlohmann::json setup = SetUpOnRoot(cluster, [] { return nlohmann::json(); });
  job.overrides = setup.at("overrides").get<std::vector<std::string>>();
  job.settings.spacing = setup.at("spacing").get<std::string>();
  ScanObservables scans;
  const nlohmann::json& s = setup.at("scans");
  scans.rotations = s.at("rotations").get<bool>();
  scans.rotations_left_out = s.at("rotations_left_out").get<std::string>();
  scans.platen_tilts = s.at("platen_tilts").get<bool>();
  scans.platen_left_out = s.at("platen_left_out").get<std::string>();
  // This rank reads the recording itself (its scans' size and place, its imaging), but leaves finding
  // the grains to rank 0: the model's config already starts from the file rank 0 wrote.
  std::unique_ptr<dem::SimulationConfig> config;
  std::unique_ptr<Recording> recording;
  std::unique_ptr<ModelMeasurement> model;
  std::string error;
  dem::RunSchedule schedule;
  try {
    config = std::make_unique<dem::SimulationConfig>(dem::LoadConfig(job.model, job.overrides));
    recording = std::make_unique<Recording>(ReadRecording(job.recording, *config, false));
    model = std::make_unique<ModelMeasurement>(job, *config, *recording, setup.at("runs_folder").get<std::string>(),
                                               setup.at("key").get<std::string>(), scans);
    schedule = ExplainOptionsFor(*config, job).schedule;
    schedule.kept = [&model](const dem::RunRequest& q) { return model->Kept(q); };
  } catch (const std::exception& e) {
    error = "cannot set up on " + cluster.Name() + ": " + e.what();
    std::fprintf(stderr, "explain: %s\n", error.c_str());
    model.reset();
  }
  explain_job::ServeRuns(cluster, schedule, model ? model->AsMeasureModel() : dem::MeasureModel(),
                         model ? &model->timing() : nullptr, error);
}

}  // namespace ctdic
