#include "dic/field_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <cstdio>
#include <memory>
#include <string>

#include "detail/io_common.hpp"
#include "dic/volume_io.hpp"

namespace dic {

void WritePointsCsv(const DisplacementField& field, const std::array<double, 3>& spacing_mm, const std::string& path,
                    const BoxMotion* boxes) {
  detail::AtomicOutput output(path);
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(output.temp_path().c_str(), "w"), &std::fclose);
  if (!file) throw VolumeIoError(path, "cannot create the file");
  std::FILE* f = file.get();
  std::fputs("x,y,z,ux,uy,uz,zncc,iterations,status,ok,sigma_u,dudx,dudy,dudz,dvdx,dvdy,dvdz,dwdx,dwdy,dwdz,"
             "ux_mm,uy_mm,uz_mm", f);
  std::fputs(boxes ? ",rel_ux,rel_uy,rel_uz,rel_ux_mm,rel_uy_mm,rel_uz_mm,box\n" : "\n", f);
  std::string line;
  const auto put = [&line](double v, int precision) {
    line += ',';
    detail::AppendFixed(&line, v, precision);
  };
  for (const PointResult& p : field.points) {
    line.clear();
    for (int a = 0; a < 3; ++a) {
      if (a > 0) line += ',';
      detail::AppendFixed(&line, p.position[static_cast<std::size_t>(a)], 0);
    }
    for (double u : p.displacement) put(u, 6);
    put(p.zncc, 6);
    line += ',' + std::to_string(p.iterations) + ',' + ToString(p.status) + ',' +
            (p.status == PointStatus::kConverged ? '1' : '0');
    put(p.predicted_error, 5);
    for (double g : p.gradient) put(g, 7);
    for (int a = 0; a < 3; ++a) {
      put(p.displacement[static_cast<std::size_t>(a)] * spacing_mm[static_cast<std::size_t>(a)], 7);
    }
    if (boxes) {
      const std::array<double, 3> rel = RelativeDisplacement(p, *boxes);
      for (int a = 0; a < 3; ++a) put(rel[static_cast<std::size_t>(a)], 6);
      for (int a = 0; a < 3; ++a) put(rel[static_cast<std::size_t>(a)] * spacing_mm[static_cast<std::size_t>(a)], 7);
      line += ',';
      line += ToString(BoxOf(p, boxes->shear_plane_z));
    }
    line += '\n';
    std::fwrite(line.data(), 1, line.size(), f);
  }
  if (std::fflush(f) != 0 || std::ferror(f)) throw VolumeIoError(path, "writing failed (disk full?)");
  file.reset();
  output.Commit();
}

}  // namespace dic

namespace dic {
namespace {

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  for (char c : line) {
    if (c == ',') {
      out.push_back(cell);
      cell.clear();
    } else if (c != '\r') {
      cell += c;
    }
  }
  out.push_back(cell);
  return out;
}

double ParseNumber(const std::string& text, const std::string& path, std::size_t line) {
  if (text == "nan") return std::nan("");
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0') {
    throw VolumeIoError(path, "line " + std::to_string(line) + ": '" + text + "' is not a number");
  }
  return v;
}

// Trilinear interpolation of grid values (x fastest) at fractional grid coordinates; NaN outside the
// grid or where a corner is NaN.
double Trilinear(const std::vector<double>& values, const std::array<int64_t, 3>& grid, double gi, double gj,
                 double gk) {
  const double g[3] = {gi, gj, gk};
  int64_t i0[3];
  double t[3];
  for (int a = 0; a < 3; ++a) {
    if (g[a] < 0.0 || g[a] > static_cast<double>(grid[a] - 1)) return std::nan("");
    i0[a] = std::min<int64_t>(static_cast<int64_t>(g[a]), std::max<int64_t>(0, grid[a] - 2));
    t[a] = grid[a] > 1 ? g[a] - static_cast<double>(i0[a]) : 0.0;
  }
  double sum = 0.0;
  for (int c = 0; c < 8; ++c) {
    int64_t idx[3];
    double w = 1.0;
    for (int a = 0; a < 3; ++a) {
      const int bit = (c >> a) & 1;
      idx[a] = std::min(i0[a] + bit, grid[a] - 1);
      w *= bit ? t[a] : 1.0 - t[a];
    }
    if (w == 0.0) continue;
    const double v = values[static_cast<std::size_t>(idx[0] + grid[0] * (idx[1] + grid[1] * idx[2]))];
    if (std::isnan(v)) return std::nan("");
    sum += w * v;
  }
  return sum;
}

}  // namespace

DisplacementField ReadPointsCsv(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw VolumeIoError(path, "cannot open for reading");
  std::string line;
  DisplacementField field;
  std::size_t number = 0;
  std::vector<int> columns;
  const char* needed[] = {"x", "y", "z", "ux", "uy", "uz", "zncc", "iterations", "status", "sigma_u",
                          "dudx", "dudy", "dudz", "dvdx", "dvdy", "dvdz", "dwdx", "dwdy", "dwdz"};
  while (std::getline(file, line)) {
    ++number;
    const std::vector<std::string> cells = SplitCsv(line);
    if (number == 1) {
      for (const char* name : needed) {
        const auto it = std::find(cells.begin(), cells.end(), name);
        if (it == cells.end()) throw VolumeIoError(path, std::string("no column '") + name + "' in the header");
        columns.push_back(static_cast<int>(it - cells.begin()));
      }
      continue;
    }
    if (line.empty() || line == "\r") continue;
    const auto cell = [&](int k) -> const std::string& {
      const int c = columns[static_cast<std::size_t>(k)];
      if (c >= static_cast<int>(cells.size())) {
        throw VolumeIoError(path, "line " + std::to_string(number) + ": too few columns");
      }
      return cells[static_cast<std::size_t>(c)];
    };
    PointResult p;
    for (int a = 0; a < 3; ++a) p.position[a] = ParseNumber(cell(a), path, number);
    for (int a = 0; a < 3; ++a) p.displacement[a] = ParseNumber(cell(3 + a), path, number);
    p.zncc = ParseNumber(cell(6), path, number);
    p.iterations = static_cast<int>(ParseNumber(cell(7), path, number));
    if (!PointStatusFromString(cell(8), &p.status)) {
      throw VolumeIoError(path, "line " + std::to_string(number) + ": unknown status '" + cell(8) + "'");
    }
    p.predicted_error = ParseNumber(cell(9), path, number);
    for (int k = 0; k < 9; ++k) p.gradient[k] = ParseNumber(cell(10 + k), path, number);
    field.points.push_back(p);
  }
  if (field.points.empty()) throw VolumeIoError(path, "holds no points");
  // Grid from the coordinates: x fastest, then y, then z, on a regular step.
  std::array<std::vector<double>, 3> values;
  for (const PointResult& p : field.points) {
    for (int a = 0; a < 3; ++a) values[a].push_back(p.position[a]);
  }
  int64_t step = 0;
  for (int a = 0; a < 3; ++a) {
    std::sort(values[a].begin(), values[a].end());
    values[a].erase(std::unique(values[a].begin(), values[a].end()), values[a].end());
    field.grid[a] = static_cast<int64_t>(values[a].size());
    field.origin[a] = static_cast<int64_t>(values[a][0]);
    if (values[a].size() > 1) step = static_cast<int64_t>(values[a][1] - values[a][0]);
  }
  field.step = static_cast<int>(step > 0 ? step : 1);
  if (static_cast<std::size_t>(field.grid[0] * field.grid[1] * field.grid[2]) != field.points.size()) {
    throw VolumeIoError(path, "points do not form a regular grid");
  }
  for (std::size_t i = 0; i < field.points.size(); ++i) {
    const auto ii = static_cast<int64_t>(i);
    const int64_t x = ii % field.grid[0];
    const int64_t y = (ii / field.grid[0]) % field.grid[1];
    const int64_t z = ii / (field.grid[0] * field.grid[1]);
    const auto& p = field.points[i].position;
    if (p[0] != field.origin[0] + x * field.step || p[1] != field.origin[1] + y * field.step ||
        p[2] != field.origin[2] + z * field.step) {
      throw VolumeIoError(path, "line " + std::to_string(i + 2) + ": point out of grid order");
    }
  }
  return field;
}

std::vector<std::string> WriteScalarStacks(const DisplacementField& field, const StrainField& strain,
                                           const std::array<double, 3>& spacing_mm, const std::string& directory,
                                           const std::optional<Dims>& scan_dims) {
  const std::size_t n = field.points.size();
  struct Scalar {
    const char* name;
    std::vector<double> values;
  };
  std::vector<Scalar> scalars = {{"ux_mm", {}},      {"uy_mm", {}},     {"uz_mm", {}},     {"magnitude_mm", {}},
                                 {"zncc", {}},       {"volumetric", {}}, {"max_shear", {}}, {"gamma_xz", {}}};
  for (Scalar& s : scalars) s.values.resize(n);
  for (std::size_t p = 0; p < n; ++p) {
    const PointResult& r = field.points[p];
    double mag2 = 0.0;
    for (int a = 0; a < 3; ++a) {
      const double mm = r.displacement[a] * spacing_mm[a];
      scalars[static_cast<std::size_t>(a)].values[p] = mm;
      mag2 += mm * mm;
    }
    scalars[3].values[p] = std::sqrt(mag2);
    scalars[4].values[p] = r.zncc;
    const StrainPoint& s = strain.points[p];
    scalars[5].values[p] = s.volumetric;
    scalars[6].values[p] = s.max_shear;
    scalars[7].values[p] = s.gamma_xz;
  }
  std::vector<std::string> written;
  SaveOptions save;
  save.sample_type = SampleType::kFloat32;
  for (const Scalar& s : scalars) {
    Volume v;
    if (scan_dims) {
      v = Volume(*scan_dims, spacing_mm);
#pragma omp parallel for schedule(static)
      for (int64_t z = 0; z < scan_dims->nz; ++z) {
        for (int64_t y = 0; y < scan_dims->ny; ++y) {
          for (int64_t x = 0; x < scan_dims->nx; ++x) {
            v(x, y, z) = static_cast<float>(Trilinear(s.values, field.grid,
                                                      static_cast<double>(x - field.origin[0]) / field.step,
                                                      static_cast<double>(y - field.origin[1]) / field.step,
                                                      static_cast<double>(z - field.origin[2]) / field.step));
          }
        }
      }
    } else {
      v = Volume({field.grid[0], field.grid[1], field.grid[2]},
                 {field.step * spacing_mm[0], field.step * spacing_mm[1], field.step * spacing_mm[2]},
                 {field.origin[0] * spacing_mm[0], field.origin[1] * spacing_mm[1], field.origin[2] * spacing_mm[2]});
      for (std::size_t p = 0; p < n; ++p) v.data()[p] = static_cast<float>(s.values[p]);
    }
    const std::string path = directory + "/" + s.name + ".tif";
    SaveTiffStack(v, path, save);
    written.push_back(path);
  }
  return written;
}

}  // namespace dic
