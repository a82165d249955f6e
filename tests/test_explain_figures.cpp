// explain's figures on runs the test makes: the models drawn as the mean over their packings with a
// band, the recording with its sigma, axes that hold it all (a fitted model's peak beyond the others',
// the rotation profile's largest value), legends that cover no data.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <map>
#include <random>

#include "explain_job/report.hpp"

namespace {

namespace fig = dic::fig;

// A scene unlike explain's test phantom: a rotation profile that peaks in the lowest bin (where the
// recording's peak is cut at the axis in the example), a gamma_xz profile whose fitted peak is
// sharper and deeper than the model's, and load curves with a pause.
ctdic::Measured Run(double peak, double centre, double rotation, double stress, std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, 1.0);
  ctdic::Measured m;
  for (const char* inc : {"A-B", "B-C"}) {
    for (int k = 0; k < 10; ++k) {
      const double z = 0.5 + k;
      dem::Observable g{"gamma_xz", "z", inc, "", z, 0.0, 0.004};
      g.value = peak * std::exp(-0.5 * std::pow((z - centre) / 1.1, 2)) + 0.002 * noise(rng);
      m.observables.push_back(g);
      dem::Observable r{"grain_rotation", "z", inc, "deg", z, 0.0, 0.2};
      r.value = rotation * std::exp(-z / 2.0) + 0.5 + 0.1 * noise(rng);
      m.observables.push_back(r);
    }
  }
  dem::LoadCurve c;
  for (int k = 0; k <= 60; ++k) {
    const double x = 0.01 * k;
    c.shear_mm.push_back(x);
    c.stress_kpa.push_back(stress * (1.0 - std::exp(-x / 0.1)) * (k == 30 ? 0.85 : 1.0) + 2.0 * noise(rng));
    c.vertical_mm.push_back(0.3 * x * x + 0.002 * noise(rng));
    c.paused.push_back(k == 30);
  }
  for (double at : {0.1, 0.2, 0.3, 0.4, 0.5}) {
    const std::size_t k = static_cast<std::size_t>(std::lround(at / 0.01));
    m.observables.push_back({"shear_stress", "at", "", "kPa", at, c.stress_kpa[k], 4.0});
    m.observables.push_back({"vertical_displacement", "at", "", "mm", at, c.vertical_mm[k], 0.004});
  }
  for (int s = 0; s < 3; ++s)
    m.observables.push_back({"platen_tilt", "scan", "", "mrad", 0.3 * s, 0.4 * s * rotation / 5.0, 0.1});
  m.curve = c;
  return m;
}

struct Scene {
  ctdic::Measured recording;
  std::map<std::string, ctdic::Measured> runs;
  ctdic::Experiment experiment;
  dem::ExplainResult result;
};

Scene MakeScene(int packings) {
  std::mt19937 rng(11);
  Scene s;
  s.recording = Run(-0.08, 5.0, 5.5, 130.0, rng);
  for (int k = 0; k < packings; ++k) {
    const std::string seed = k == 0 ? "" : " seed+" + std::to_string(k);
    s.runs["baseline" + seed] = Run(-0.04, 5.5, 1.5, 150.0, rng);
    s.runs["refined rolling_resistance mu_r=0.15" + seed] = Run(-0.10, 4.8, 6.5, 128.0, rng);
    s.runs["probe rolling_resistance" + seed] = Run(-0.2, 2.0, 20.0, 300.0, rng);  // not drawn
  }
  for (const char* name : {"A", "B", "C"}) s.experiment.scans.push_back({name, "", std::nullopt});
  s.result.after_label = "refined rolling_resistance mu_r=0.15";
  s.result.fitted_module = "rolling_resistance";
  for (int k = 0; k < 6; ++k) {
    dem::MisfitTerm t;
    t.recording = {k % 2 ? "gamma_xz" : "grain_rotation", "z", k < 3 ? "A-B" : "B-C", "", 0.5 + k, 0.0, 1.0};
    t.z = 6.0 - k;
    t.weight = 1.0;
    s.result.before.terms.push_back(t);
    t.z = 0.8 + 0.1 * k;
    s.result.after.terms.push_back(t);
  }
  s.result.located = {{"grain_rotation", "z 0-2 mm", "A-B", 0.6, 9.0},
                      {"gamma_xz", "z 4-6 mm", "B-C", 0.3, -4.0}};
  return s;
}

// The figure's text, its pieces joined by spaces.
std::string AllText(const fig::Canvas& c) {
  std::string out;
  for (const fig::Shape& s : c.shapes()) {
    if (s.kind == fig::Shape::Kind::kText) out += (out.empty() ? "" : " ") + s.text;
  }
  return out;
}

// With CTDIC_TEST_FIGURES=DIR, the figures are written there too, to be looked at.
void KeepIfAsked(const ctdic::explain_job::Figure& f, const std::string& scene) {
  const char* dir = std::getenv("CTDIC_TEST_FIGURES");
  if (dir && *dir) fig::WriteFigure(f.canvas, std::string(dir) + "/" + scene + "_" + f.name);
}

void ExpectHoldsAndClear(const ctdic::explain_job::Figure& f) {
  for (std::size_t k = 0; k < f.plots.size(); ++k) {
    const fig::PlotLayout& l = f.plots[k];
    ASSERT_FALSE(l.drawn.empty()) << f.name;
    for (const fig::Pt& p : l.drawn) {
      EXPECT_TRUE(l.frame.Contains(p, -0.5))
          << f.name << " plot " << k << ": a point on or outside the frame";
      if (l.legend.width() > 0) {
        EXPECT_FALSE(l.legend.Contains(p, 1.0)) << f.name << ": the legend covers a point";
      }
    }
  }
  for (const fig::Shape& s : f.canvas.shapes()) {
    if (s.kind != fig::Shape::Kind::kText) continue;
    EXPECT_GE(s.size_pt, 6.5) << f.name << ": " << s.text;
    if (s.vertical) continue;
    const fig::Box b = fig::TextBox(s.text, s.points[0], s.size_pt, s.align);
    EXPECT_TRUE(b.x0 >= 0.0 && b.x1 <= f.canvas.width() + 1e-6)
        << f.name << ": \"" << s.text << "\" runs off";
  }
}

TEST(ExplainFigures, DrawTheModelsAsBandsOverTheirPackingsAndTheRecordingWithItsSigma) {
  const Scene s = MakeScene(3);
  const auto figures = ctdic::explain_job::Figures(s.result, s.recording, s.runs, s.experiment, true);
  std::map<std::string, const ctdic::explain_job::Figure*> by_name;
  for (const auto& f : figures) by_name[f.name] = &f;
  for (const char* name : {"located.png", "residuals.png", "curves.png", "platen_tilt.png", "profile_A-B.png",
                           "profile_B-C.png", "rotation_A-B.png", "rotation_B-C.png"}) {
    ASSERT_TRUE(by_name.count(name)) << name;
  }
  for (const auto& f : figures) {
    KeepIfAsked(f, "three_packings");
    ExpectHoldsAndClear(f);
    if (f.plots.empty()) continue;
    for (const fig::PlotLayout& l : f.plots) {
      EXPECT_EQ(l.bands, 2) << f.name << ": the model's and the fitted model's";
      EXPECT_GE(l.bars, 1) << f.name << ": the recording's sigma";
    }
  }
  // The rotation profile's axis reaches the largest value drawn, the fitted model's band at the
  // lowest bin included, and starts below the smallest.
  const fig::PlotLayout& rot = by_name.at("rotation_A-B.png")->plots.at(0);
  double most = -1e9, least = 1e9;
  for (const auto& [label, run] : s.runs) {
    if (label.rfind("probe", 0) == 0) continue;
    for (const dem::Observable& o : run.observables) {
      if (o.name == "grain_rotation" && o.increment == "A-B")
        most = std::max(most, o.value), least = std::min(least, o.value);
    }
  }
  EXPECT_GT(rot.x.hi, most);
  EXPECT_LT(rot.x.lo, least);
  // The probe's runs are not drawn: its values would stretch the axis to 20 degrees.
  EXPECT_LT(rot.x.hi, 15.0);
  // The note says what the bands and bars are (wrapped over lines).
  EXPECT_NE(
      AllText(by_name.at("profile_A-B.png")->canvas)
          .find("mean over 3 packings; bands: +/- 1 SD over the packings; bars: the recording's +/- 1 sigma"),
      std::string::npos);
}

TEST(ExplainFigures, OnePackingGivesNoBandAndSaysSo) {
  const Scene s = MakeScene(1);
  const auto figures = ctdic::explain_job::Figures(s.result, s.recording, s.runs, s.experiment, false);
  for (const auto& f : figures) {
    KeepIfAsked(f, "one_packing");
    ExpectHoldsAndClear(f);
    EXPECT_NE(f.name, "platen_tilt.png");
    for (const fig::PlotLayout& l : f.plots) EXPECT_EQ(l.bands, 0) << f.name;
  }
  EXPECT_NE(AllText(figures.back().canvas).find("one packing (no band)"), std::string::npos);
}

}  // namespace
