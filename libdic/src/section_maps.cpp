#include "dic/section_maps.hpp"

#include "dic/png_io.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <sstream>
#include <stdexcept>

#include "detail/io_common.hpp"
#include "dic/png_io.hpp"

namespace dic {
namespace {

// Colour maps as anchor colours (RGB), interpolated linearly.
using Rgb = std::array<int, 3>;
const std::vector<Rgb> kViridis = {{68, 1, 84},    {72, 40, 120},  {62, 73, 137},  {49, 104, 142}, {38, 130, 142},
                                   {31, 158, 137}, {53, 183, 121}, {110, 206, 88}, {181, 222, 43}, {253, 231, 37}};
// ColorBrewer RdBu reversed: blue for negative (compaction), red for positive (dilation).
const std::vector<Rgb> kBlueRed = {{5, 48, 97},     {33, 102, 172}, {67, 147, 195}, {146, 197, 222},
                                   {209, 229, 240}, {247, 247, 247}, {253, 219, 199}, {244, 165, 130},
                                   {214, 96, 77},   {178, 24, 43},   {103, 0, 31}};
const cv::Scalar kInvalid(170, 170, 170);
const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kWhite(255, 255, 255);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

cv::Scalar ColourAt(const std::vector<Rgb>& map, double t) {
  t = std::clamp(t, 0.0, 1.0) * static_cast<double>(map.size() - 1);
  const auto i = std::min(static_cast<std::size_t>(t), map.size() - 2);
  const double f = t - static_cast<double>(i);
  Rgb c{};
  for (int k = 0; k < 3; ++k) c[k] = static_cast<int>(std::lround((1 - f) * map[i][k] + f * map[i + 1][k]));
  return cv::Scalar(c[2], c[1], c[0]);  // BGR
}

std::string Format(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3g", v);
  return buffer;
}

// A round step (1, 2 or 5 times a power of ten) near `span / count`.
double NiceStep(double span, int count) {
  const double raw = span / count;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10.0 * p;
}

void Text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.5, int align = 0) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(s, kFont, scale, 1, &baseline);
  if (align == 1) at.x -= size.width / 2;
  if (align == 2) at.x -= size.width;
  cv::putText(img, s, at, kFont, scale, kBlack, 1, cv::LINE_AA);
}

// One map: values on the section's grid (h fastest), NaN where invalid.
struct Map {
  std::string name;
  std::string title;
  std::string unit;
  double scale = 1.0;  // display value = value * scale
  bool diverging = false;
  std::vector<double> values;
};

// The grid axes of a plane: horizontal, vertical, normal.
std::array<int, 3> PlaneAxes(SectionPlane plane) {
  switch (plane) {
    case SectionPlane::kXZ: return {0, 2, 1};
    case SectionPlane::kYZ: return {1, 2, 0};
    case SectionPlane::kXY: return {0, 1, 2};
  }
  return {0, 2, 1};
}

// The section's values: the four maps, the in-plane displacement (mm) and the grid row drawn.
struct Section {
  std::array<int, 3> axes;
  int64_t nh = 0;
  int64_t nv = 0;
  double section_voxel = 0.0;
  std::vector<Map> maps;
  std::vector<std::array<double, 2>> in_plane;
};

Section CollectSection(const DisplacementField& field, const StrainField& strain,
                       const std::array<double, 3>& spacing_mm, const SectionMapOptions& options) {
  if (strain.points.size() != field.points.size()) throw std::invalid_argument("strain and displacement grids differ");
  const std::array<int, 3> axes = PlaneAxes(options.section.plane);
  const int ha = axes[0];
  const int va = axes[1];
  const int na = axes[2];
  const int64_t nh = field.grid[ha];
  const int64_t nv = field.grid[va];
  // The grid row of the section.
  int64_t fixed = field.grid[na] / 2;
  if (options.section.at_voxel) {
    const double g = (*options.section.at_voxel - static_cast<double>(field.origin[na])) / field.step;
    fixed = static_cast<int64_t>(std::lround(g));
    if (fixed < 0 || fixed >= field.grid[na]) {
      throw std::invalid_argument(std::string("--section: ") + "xyz"[na] + " = " + Format(*options.section.at_voxel) +
                                  " voxels lies outside the grid (" + std::to_string(field.origin[na]) + ".." +
                                  std::to_string(field.origin[na] + (field.grid[na] - 1) * field.step) + ")");
    }
  }
  const auto index = [&](int64_t h, int64_t v) {
    int64_t ijk[3];
    ijk[ha] = h;
    ijk[va] = v;
    ijk[na] = fixed;
    return static_cast<std::size_t>(ijk[0] + field.grid[0] * (ijk[1] + field.grid[1] * ijk[2]));
  };
  const double section_voxel = static_cast<double>(field.origin[na] + fixed * field.step);

  std::vector<Map> maps(4);
  maps[0] = {"displacement", "Displacement magnitude", "mm", 1.0, false, {}};
  maps[1] = {"shear", "Maximum shear strain", "%", 100.0, false, {}};
  maps[2] = {"volumetric", "Volumetric strain (+ dilation)", "%", 100.0, true, {}};
  maps[3] = {"gamma_xz", "Shear strain gamma_xz", "%", 100.0, true, {}};
  std::vector<std::array<double, 2>> in_plane(static_cast<std::size_t>(nh * nv));
  for (Map& m : maps) m.values.assign(static_cast<std::size_t>(nh * nv), std::nan(""));
  for (int64_t v = 0; v < nv; ++v) {
    for (int64_t h = 0; h < nh; ++h) {
      const std::size_t p = index(h, v);
      const std::size_t c = static_cast<std::size_t>(h + nh * v);
      const PointResult& r = field.points[p];
      if (r.status == PointStatus::kConverged) {
        double mm2 = 0.0;
        for (int a = 0; a < 3; ++a) mm2 += std::pow(r.displacement[a] * spacing_mm[a], 2);
        maps[0].values[c] = std::sqrt(mm2);
        in_plane[c] = {r.displacement[ha] * spacing_mm[ha], r.displacement[va] * spacing_mm[va]};
      }
      const StrainPoint& s = strain.points[p];
      if (s.valid) {
        maps[1].values[c] = s.max_shear;
        maps[2].values[c] = s.volumetric;
        maps[3].values[c] = s.gamma_xz;
      }
    }
  }

  Section out;
  out.axes = axes;
  out.nh = nh;
  out.nv = nv;
  out.section_voxel = section_voxel;
  out.maps = std::move(maps);
  out.in_plane = std::move(in_plane);
  return out;
}

// Colour range of a map: given, or the 2nd-98th percentile of the section's valid values.
std::array<double, 2> RangeOf(const Map& m, const SectionMapOptions& options) {
  std::vector<double> valid;
  for (double x : m.values) {
    if (std::isfinite(x)) valid.push_back(x * m.scale);
  }
  std::sort(valid.begin(), valid.end());
  double lo = valid.empty() ? 0.0 : valid[valid.size() * 2 / 100];
  double hi = valid.empty() ? 1.0 : valid[std::min(valid.size() - 1, valid.size() * 98 / 100)];
  if (m.diverging) {
    const double a = std::max(std::abs(lo), std::abs(hi));
    lo = -a;
    hi = a;
  } else if (m.name == "displacement" || m.name == "shear") {
    lo = std::min(lo, 0.0);
  }
  const auto given = options.ranges.find(m.name);
  if (given != options.ranges.end()) {
    if (given->second.lo) lo = *given->second.lo;
    if (given->second.hi) hi = *given->second.hi;
  }
  if (!(hi > lo)) hi = lo + (std::abs(lo) > 0 ? 1e-3 * std::abs(lo) : 1e-6);
  return {lo, hi};
}

}  // namespace

std::map<std::string, MapRange> SectionMapRanges(const DisplacementField& field, const StrainField& strain,
                                                 const std::array<double, 3>& spacing_mm,
                                                 const SectionMapOptions& options) {
  std::map<std::string, MapRange> out;
  for (const Map& m : CollectSection(field, strain, spacing_mm, options).maps) {
    const std::array<double, 2> r = RangeOf(m, options);
    out[m.name] = MapRange{r[0], r[1]};
  }
  return out;
}


const char* ToString(SectionPlane plane) {
  switch (plane) {
    case SectionPlane::kXZ: return "xz";
    case SectionPlane::kYZ: return "yz";
    case SectionPlane::kXY: return "xy";
  }
  return "xz";
}

bool SectionPlaneFromString(const std::string& name, SectionPlane* plane) {
  if (name == "xz") {
    *plane = SectionPlane::kXZ;
  } else if (name == "yz") {
    *plane = SectionPlane::kYZ;
  } else if (name == "xy") {
    *plane = SectionPlane::kXY;
  } else {
    return false;
  }
  return true;
}

bool ParseSectionSpec(const std::string& text, SectionSpec* spec) {
  SectionSpec s;
  const auto at = text.find('@');
  if (!SectionPlaneFromString(text.substr(0, at), &s.plane)) return false;
  if (at != std::string::npos) {
    std::istringstream is(text.substr(at + 1));
    double v = 0.0;
    std::string rest;
    if (!(is >> v) || (is >> rest) || !std::isfinite(v)) return false;
    s.at_voxel = v;
  }
  *spec = s;
  return true;
}

bool ParseMapRange(const std::string& text, std::map<std::string, MapRange>* ranges) {
  const auto eq = text.find('=');
  const auto colon = text.find(':', eq == std::string::npos ? 0 : eq);
  if (eq == std::string::npos || colon == std::string::npos) return false;
  const std::string name = text.substr(0, eq);
  if (name != "displacement" && name != "shear" && name != "volumetric" && name != "gamma_xz") return false;
  MapRange r;
  const std::string lo = text.substr(eq + 1, colon - eq - 1);
  const std::string hi = text.substr(colon + 1);
  char* end = nullptr;
  if (!lo.empty()) {
    r.lo = std::strtod(lo.c_str(), &end);
    if (*end != '\0') return false;
  }
  if (!hi.empty()) {
    r.hi = std::strtod(hi.c_str(), &end);
    if (*end != '\0') return false;
  }
  if (r.lo && r.hi && !(*r.lo < *r.hi)) return false;
  (*ranges)[name] = r;
  return true;
}

std::vector<std::string> WriteSectionMaps(const DisplacementField& field, const StrainField& strain,
                                          const std::array<double, 3>& spacing_mm, const SectionMapOptions& options,
                                          const std::string& directory, const std::string& prefix) {
  const Section section = CollectSection(field, strain, spacing_mm, options);
  const int ha = section.axes[0];
  const int va = section.axes[1];
  const int na = section.axes[2];
  const int64_t nh = section.nh;
  const int64_t nv = section.nv;
  const double section_voxel = section.section_voxel;
  const std::vector<Map>& maps = section.maps;
  const std::vector<std::array<double, 2>>& in_plane = section.in_plane;

  // Geometry of the plot: cells keep the physical aspect ratio.
  const double cell_h_mm = field.step * spacing_mm[ha];
  const double cell_v_mm = field.step * spacing_mm[va];
  const int cell_w = std::max(3, static_cast<int>(options.width_px / std::max<int64_t>(1, nh)));
  const int cell_hgt = std::max(2, static_cast<int>(std::lround(cell_w * cell_v_mm / cell_h_mm)));
  const int plot_w = cell_w * static_cast<int>(nh);
  const int plot_h = cell_hgt * static_cast<int>(nv);
  const int left = 80;
  const int top = 56;
  const int right = 150;
  const int bottom = 96;
  const double h0 = (field.origin[ha] - 0.5 * field.step) * spacing_mm[ha];  // mm at the plot's left edge
  const double v0 = (field.origin[va] - 0.5 * field.step) * spacing_mm[va];  // mm at its bottom edge
  const double px_per_mm = cell_w / cell_h_mm;
  const char axis_names[3] = {'x', 'y', 'z'};

  std::vector<std::string> written;
  for (const Map& m : maps) {
    const std::array<double, 2> range = RangeOf(m, options);
    const double lo = range[0];
    const double hi = range[1];
    const std::vector<Rgb>& palette = m.diverging ? kBlueRed : kViridis;

    cv::Mat img(top + plot_h + bottom, left + plot_w + right, CV_8UC3, kWhite);
    for (int64_t v = 0; v < nv; ++v) {
      for (int64_t h = 0; h < nh; ++h) {
        const double x = m.values[static_cast<std::size_t>(h + nh * v)];
        const cv::Scalar colour = std::isfinite(x) ? ColourAt(palette, (x * m.scale - lo) / (hi - lo)) : kInvalid;
        const int px = left + static_cast<int>(h) * cell_w;
        const int py = top + static_cast<int>(nv - 1 - v) * cell_hgt;  // vertical axis up
        cv::rectangle(img, cv::Rect(px, py, cell_w, cell_hgt), colour, cv::FILLED);
      }
    }
    cv::rectangle(img, cv::Rect(left - 1, top - 1, plot_w + 2, plot_h + 2), kBlack, 1);

    if (m.name == "displacement") {
      // Quiver of the in-plane displacement, at most one arrow per 14 px.
      const int cell_min = std::min(cell_w, cell_hgt);
      const int every = std::max(1, (14 + cell_min - 1) / cell_min);  // ceil(14 / cell_min)
      std::vector<double> lengths;
      for (std::size_t c = 0; c < in_plane.size(); ++c) {
        if (std::isfinite(m.values[c])) lengths.push_back(std::hypot(in_plane[c][0], in_plane[c][1]));
      }
      std::sort(lengths.begin(), lengths.end());
      const double typical = lengths.empty() ? 0.0 : lengths[lengths.size() * 95 / 100];
      const double arrow_px = 0.75 * every * cell_min;
      const double px_per_mm_arrow = typical > 0 ? arrow_px / typical : 0.0;
      for (int64_t v = 0; v < nv; v += every) {
        for (int64_t h = 0; h < nh; h += every) {
          const std::size_t c = static_cast<std::size_t>(h + nh * v);
          if (!std::isfinite(m.values[c]) || px_per_mm_arrow <= 0) continue;
          const cv::Point2d from(left + (h + 0.5) * cell_w, top + (nv - 1 - v + 0.5) * cell_hgt);
          const cv::Point2d to = from + cv::Point2d(in_plane[c][0] * px_per_mm_arrow, -in_plane[c][1] * px_per_mm_arrow);
          cv::arrowedLine(img, from, to, kBlack, 3, cv::LINE_AA, 0, 0.3);
          cv::arrowedLine(img, from, to, kWhite, 1, cv::LINE_AA, 0, 0.3);
        }
      }
      if (px_per_mm_arrow > 0) {
        const double key_mm = NiceStep(typical, 1);
        const int key_px = static_cast<int>(std::lround(key_mm * px_per_mm_arrow));
        const cv::Point start(left + plot_w - key_px - 70, top + plot_h + 84);
        cv::arrowedLine(img, start, start + cv::Point(key_px, 0), kBlack, 1, cv::LINE_AA, 0, 0.3);
        Text(img, "arrow " + Format(key_mm) + " mm", start + cv::Point(key_px + 6, 5), 0.45);
      }
    }

    // Ticks in mm along both axes.
    const double span_h = plot_w / px_per_mm;
    const double step_h = NiceStep(span_h, 6);
    for (double t = std::ceil(h0 / step_h) * step_h; t <= h0 + span_h + 1e-9; t += step_h) {
      const int px = left + static_cast<int>(std::lround((t - h0) * px_per_mm));
      cv::line(img, {px, top + plot_h}, {px, top + plot_h + 5}, kBlack, 1);
      Text(img, Format(t), {px, top + plot_h + 20}, 0.42, 1);
    }
    Text(img, std::string(1, axis_names[ha]) + " (mm)", {left + plot_w / 2, top + plot_h + 40}, 0.5, 1);
    const double px_per_mm_v = cell_hgt / cell_v_mm;
    const double span_v = plot_h / px_per_mm_v;
    const double step_v = NiceStep(span_v, 6);
    for (double t = std::ceil(v0 / step_v) * step_v; t <= v0 + span_v + 1e-9; t += step_v) {
      const int py = top + plot_h - static_cast<int>(std::lround((t - v0) * px_per_mm_v));
      cv::line(img, {left - 5, py}, {left, py}, kBlack, 1);
      Text(img, Format(t), {left - 8, py + 5}, 0.42, 2);
    }
    Text(img, std::string(1, axis_names[va]) + " (mm)", {8, top - 12}, 0.5);

    // Scale bar.
    const double bar_mm = NiceStep(span_h / 5, 1);
    const int bar_px = static_cast<int>(std::lround(bar_mm * px_per_mm));
    const cv::Point bar(left, top + plot_h + 70);
    cv::line(img, bar, bar + cv::Point(bar_px, 0), kBlack, 3);
    cv::line(img, bar + cv::Point(0, -5), bar + cv::Point(0, 5), kBlack, 1);
    cv::line(img, bar + cv::Point(bar_px, -5), bar + cv::Point(bar_px, 5), kBlack, 1);
    Text(img, Format(bar_mm) + " mm", bar + cv::Point(bar_px + 8, 5), 0.45);

    // Colour bar with five labelled ticks.
    const int cb_x = left + plot_w + 24;
    for (int y = 0; y < plot_h; ++y) {
      const double t = 1.0 - static_cast<double>(y) / std::max(1, plot_h - 1);
      cv::line(img, {cb_x, top + y}, {cb_x + 18, top + y}, ColourAt(palette, t), 1);
    }
    cv::rectangle(img, cv::Rect(cb_x, top, 18, plot_h), kBlack, 1);
    for (int k = 0; k <= 4; ++k) {
      const int py = top + plot_h - 1 - (plot_h - 1) * k / 4;
      cv::line(img, {cb_x + 18, py}, {cb_x + 23, py}, kBlack, 1);
      Text(img, Format(lo + (hi - lo) * k / 4.0), {cb_x + 27, py + 5}, 0.42);
    }
    Text(img, m.unit, {cb_x, top - 10}, 0.5);
    cv::rectangle(img, cv::Rect(cb_x, top + plot_h + 12, 18, 12), kInvalid, cv::FILLED);
    Text(img, "no data", {cb_x + 24, top + plot_h + 23}, 0.4);

    // Title and the section's position.
    char where[160];
    std::snprintf(where, sizeof where, "section %s at %c = %.2f mm (voxel %.0f)", ToString(options.section.plane),
                  axis_names[na], section_voxel * spacing_mm[na], section_voxel);
    Text(img, options.title_prefix + m.title, {left, 24}, 0.6);
    Text(img, where, {left, 44}, 0.45);

    const std::string path = (std::filesystem::path(directory) / (prefix + m.name + ".png")).string();
    detail::AtomicOutput output(path);
    try {
      WritePng(output.temp_path(), PngViewOf(img));
    } catch (const VolumeIoError& e) {
      throw VolumeIoError(path, e.reason());
    }
    output.Commit();
    written.push_back(path);
  }
  return written;
}

}  // namespace dic
