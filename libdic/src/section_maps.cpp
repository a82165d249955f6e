#include "dic/section_maps.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <sstream>
#include <stdexcept>

#include "dic/plot.hpp"

namespace dic {
namespace {

std::string Format(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3g", v);
  return buffer;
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
    case SectionPlane::kXZ:
      return {0, 2, 1};
    case SectionPlane::kYZ:
      return {1, 2, 0};
    case SectionPlane::kXY:
      return {0, 1, 2};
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
  if (strain.points.size() != field.points.size())
    throw std::invalid_argument("strain and displacement grids differ");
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
      throw std::invalid_argument(std::string("--section: ") + "xyz"[na] + " = " +
                                  Format(*options.section.at_voxel) + " voxels lies outside the grid (" +
                                  std::to_string(field.origin[na]) + ".." +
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

// Arrows of the in-plane displacement on the displacement map, at most one per 7 pt, scaled so that
// the 95th percentile is 0.75 of their spacing; with a key under the map when `key`.
void DrawQuiver(const Section& section, const Map& m, const fig::MapLayout& layout, bool key,
                fig::Canvas* canvas) {
  const double cell_w = layout.frame.width() / section.nh, cell_h = layout.frame.height() / section.nv;
  const double cell_min = std::min(cell_w, cell_h);
  const int every = std::max(1, static_cast<int>(std::ceil(7.0 / cell_min)));
  std::vector<double> lengths;
  for (std::size_t c = 0; c < section.in_plane.size(); ++c) {
    if (std::isfinite(m.values[c]))
      lengths.push_back(std::hypot(section.in_plane[c][0], section.in_plane[c][1]));
  }
  std::sort(lengths.begin(), lengths.end());
  const double typical = lengths.empty() ? 0.0 : lengths[lengths.size() * 95 / 100];
  if (!(typical > 0.0)) return;
  const double pt_per_mm = 0.75 * every * cell_min / typical;
  const double head = std::clamp(0.35 * every * cell_min, 1.2, 3.5);
  const fig::Box& f = layout.frame;
  for (int64_t v = 0; v < section.nv; v += every) {
    for (int64_t h = 0; h < section.nh; h += every) {
      const std::size_t c = static_cast<std::size_t>(h + section.nh * v);
      if (!std::isfinite(m.values[c])) continue;
      const fig::Pt from{f.x0 + (h + 0.5) * cell_w, f.y1 - (v + 0.5) * cell_h};
      const fig::Pt to{from.x + section.in_plane[c][0] * pt_per_mm,
                       from.y - section.in_plane[c][1] * pt_per_mm};
      canvas->Arrow(from, to, fig::kWhite, 1.4, head + 0.6);
      canvas->Arrow(from, to, fig::kBlack, 0.5, head);
    }
  }
  if (!key) return;
  const double key_mm = fig::NiceStep(typical, 1);
  const fig::Pt start{f.x1 - key_mm * pt_per_mm - 60.0, layout.bottom - 4.0};
  canvas->Arrow(start, {start.x + key_mm * pt_per_mm, start.y}, fig::kBlack, 0.5, 3.0);
  canvas->Text("arrow " + Format(key_mm) + " mm", {start.x + key_mm * pt_per_mm + 4.0, start.y + 2.5},
               fig::kTickPt);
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
    case SectionPlane::kXZ:
      return "xz";
    case SectionPlane::kYZ:
      return "yz";
    case SectionPlane::kXY:
      return "xy";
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

std::map<std::string, fig::Canvas> SectionMapFigures(const DisplacementField& field,
                                                     const StrainField& strain,
                                                     const std::array<double, 3>& spacing_mm,
                                                     const SectionMapOptions& options,
                                                     std::map<std::string, fig::MapLayout>* layouts) {
  const Section section = CollectSection(field, strain, spacing_mm, options);
  const int ha = section.axes[0];
  const int va = section.axes[1];
  const int na = section.axes[2];
  const char axis_names[3] = {'x', 'y', 'z'};
  // The cells' extent in mm: each grid point is the centre of a cell one step wide.
  const double h0 = (field.origin[ha] - 0.5 * field.step) * spacing_mm[ha];
  const double v0 = (field.origin[va] - 0.5 * field.step) * spacing_mm[va];
  const double h1 = h0 + section.nh * field.step * spacing_mm[ha];
  const double v1 = v0 + section.nv * field.step * spacing_mm[va];
  char where[160];
  std::snprintf(where, sizeof where, "section %s at %c = %.2f mm (voxel %.0f)",
                ToString(options.section.plane), axis_names[na], section.section_voxel * spacing_mm[na],
                section.section_voxel);

  std::map<std::string, fig::Canvas> figures;
  for (const Map& m : section.maps) {
    const std::array<double, 2> range = RangeOf(m, options);
    fig::MapSpec spec;
    if (!options.tile) {
      spec.title = options.title_prefix + m.title;
      spec.subtitle = where;
    }
    spec.cols = static_cast<int>(section.nh);
    spec.rows = static_cast<int>(section.nv);
    spec.values.resize(m.values.size());
    for (std::size_t c = 0; c < m.values.size(); ++c) spec.values[c] = m.values[c] * m.scale;
    spec.scale = {range[0], range[1], m.diverging, m.unit};
    spec.x_mm = {h0, h1};
    spec.y_mm = {v0, v1};
    spec.x_label = std::string(1, axis_names[ha]) + " (mm)";
    spec.y_label = std::string(1, axis_names[va]) + " (mm)";
    spec.width_pt = options.width_pt;
    spec.scale_bar = !options.tile;
    spec.no_data_key = !options.tile;
    spec.colour_bar = !options.tile;
    fig::MapLayout layout;
    fig::Canvas canvas = fig::ScalarMap(spec, &layout);
    if (m.name == "displacement") DrawQuiver(section, m, layout, !options.tile, &canvas);
    figures.emplace(m.name, std::move(canvas));
    if (layouts) (*layouts)[m.name] = layout;
  }
  return figures;
}

std::vector<std::string> WriteSectionMaps(const DisplacementField& field, const StrainField& strain,
                                          const std::array<double, 3>& spacing_mm,
                                          const SectionMapOptions& options, const std::string& directory,
                                          const std::string& prefix) {
  const std::map<std::string, fig::Canvas> figures = SectionMapFigures(field, strain, spacing_mm, options);
  std::vector<std::string> written;
  for (const char* name : {"displacement", "shear", "volumetric", "gamma_xz"}) {
    const std::string path = (std::filesystem::path(directory) / (prefix + name + ".png")).string();
    fig::WriteFigure(figures.at(name), path);
    written.push_back(path);
  }
  return written;
}

}  // namespace dic
