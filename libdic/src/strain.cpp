#include "dic/strain.hpp"

#include <Eigen/Dense>

#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include "detail/io_common.hpp"

namespace dic {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void Invalidate(StrainPoint* p) {
  p->valid = false;
  p->gradient.fill(kNaN);
  p->small.fill(kNaN);
  p->green.fill(kNaN);
  p->principal.fill(kNaN);
  p->volumetric = p->volumetric_finite = p->max_shear = p->gamma_xz = kNaN;
}

}  // namespace

bool StrainOptions::IsValid(std::string* why) const {
  const auto fail = [why](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (window < 3 || window > 11 || window % 2 == 0) return fail("--strain-window must be odd, 3..11 points");
  if (min_points < 0 || min_points > window * window * window) {
    return fail("min_points must be 0.." + std::to_string(window * window * window));
  }
  return true;
}

void StrainFromGradient(const std::array<double, 9>& gradient, StrainPoint* out) {
  Eigen::Matrix3d h;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) h(r, c) = gradient[static_cast<std::size_t>(3 * r + c)];
  }
  out->gradient = gradient;
  const Eigen::Matrix3d eps = 0.5 * (h + h.transpose());
  const Eigen::Matrix3d f = Eigen::Matrix3d::Identity() + h;
  const Eigen::Matrix3d green = 0.5 * (f.transpose() * f - Eigen::Matrix3d::Identity());
  const auto pack = [](const Eigen::Matrix3d& m) {
    return std::array<double, 6>{m(0, 0), m(1, 1), m(2, 2), m(0, 1), m(0, 2), m(1, 2)};
  };
  out->small = pack(eps);
  out->green = pack(green);
  out->volumetric = eps.trace();
  out->volumetric_finite = f.determinant() - 1.0;
  out->gamma_xz = h(0, 2) + h(2, 0);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(eps, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d values = solver.eigenvalues();  // ascending
  out->principal = {values(2), values(1), values(0)};
  out->max_shear = 0.5 * (values(2) - values(0));
}

StrainField ComputeStrain(const DisplacementField& field, const std::array<double, 3>& spacing_mm,
                          const StrainOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  for (double s : spacing_mm) {
    if (!(s > 0.0) || !std::isfinite(s)) throw std::invalid_argument("voxel spacing must be positive");
  }
  StrainField out;
  out.grid = field.grid;
  out.origin = field.origin;
  out.step = field.step;
  out.spacing_mm = spacing_mm;
  out.points.resize(field.points.size());
  const int half = options.window / 2;
  const int64_t total = static_cast<int64_t>(field.points.size());

#pragma omp parallel for schedule(dynamic, 64)
  for (int64_t p = 0; p < total; ++p) {
    StrainPoint& sp = out.points[static_cast<std::size_t>(p)];
    const PointResult& centre = field.points[static_cast<std::size_t>(p)];
    sp.position = centre.position;
    const int64_t i = p % field.grid[0];
    const int64_t j = (p / field.grid[0]) % field.grid[1];
    const int64_t k = p / (field.grid[0] * field.grid[1]);
    // Normal equations of u_a = c_a + H_a . (x - x_p), positions and displacements in mm.
    Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
    Eigen::Matrix<double, 4, 3> atb = Eigen::Matrix<double, 4, 3>::Zero();
    int used = 0;
    int available = 0;  // neighbourhood positions inside the grid
    for (int64_t dk = -half; dk <= half; ++dk) {
      for (int64_t dj = -half; dj <= half; ++dj) {
        for (int64_t di = -half; di <= half; ++di) {
          const int64_t a = i + di;
          const int64_t b = j + dj;
          const int64_t c = k + dk;
          if (a < 0 || b < 0 || c < 0 || a >= field.grid[0] || b >= field.grid[1] || c >= field.grid[2]) continue;
          ++available;
          const PointResult& q = field.at(a, b, c);
          if (q.status != PointStatus::kConverged) continue;
          Eigen::Vector4d row;
          row << 1.0, (q.position[0] - centre.position[0]) * spacing_mm[0],
              (q.position[1] - centre.position[1]) * spacing_mm[1], (q.position[2] - centre.position[2]) * spacing_mm[2];
          ata += row * row.transpose();
          for (int d = 0; d < 3; ++d) {
            atb.col(d) += row * (q.displacement[static_cast<std::size_t>(d)] * spacing_mm[static_cast<std::size_t>(d)]);
          }
          ++used;
        }
      }
    }
    sp.points_used = used;
    const int min_points = options.min_points > 0 ? options.min_points
                                                  : std::max(4, static_cast<int>(std::ceil(0.6 * available)));
    // The neighbourhood must span all three axes: a plane of points cannot give the third column.
    const Eigen::LDLT<Eigen::Matrix4d> ldlt(ata);
    const Eigen::Vector4d pivots = ldlt.vectorD().cwiseAbs();
    if (used < min_points || ldlt.info() != Eigen::Success || !(pivots.minCoeff() > 1e-9 * pivots.maxCoeff())) {
      Invalidate(&sp);
      continue;
    }
    const Eigen::Matrix<double, 4, 3> coeff = ldlt.solve(atb);
    std::array<double, 9> h{};
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) h[static_cast<std::size_t>(3 * r + c)] = coeff(1 + c, r);
    }
    StrainFromGradient(h, &sp);
    sp.valid = true;
  }
  return out;
}

void WriteStrainCsv(const StrainField& strain, const std::string& path) {
  detail::AtomicOutput output(path);
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(output.temp_path().c_str(), "w"), &std::fclose);
  if (!file) throw VolumeIoError(path, "cannot create the file");
  std::FILE* f = file.get();
  std::fputs("x,y,z,x_mm,y_mm,z_mm,valid,exx,eyy,ezz,exy,exz,eyz,vol,vol_finite,shear,gamma_xz,e1,e2,e3,"
             "Exx,Eyy,Ezz,Exy,Exz,Eyz\n", f);
  std::string line;
  const auto put = [&line](double v) {
    line += ',';
    detail::AppendGeneral(&line, v, 7);
  };
  for (const StrainPoint& p : strain.points) {
    line.clear();
    for (int a = 0; a < 3; ++a) {
      detail::AppendFixed(&line, p.position[static_cast<std::size_t>(a)], 0);
      line += ',';
    }
    for (int a = 0; a < 3; ++a) {
      detail::AppendGeneral(&line, p.position[static_cast<std::size_t>(a)] * strain.spacing_mm[static_cast<std::size_t>(a)], 6);
      line += ',';
    }
    line += p.valid ? '1' : '0';
    for (double v : p.small) put(v);
    put(p.volumetric);
    put(p.volumetric_finite);
    put(p.max_shear);
    put(p.gamma_xz);
    for (double v : p.principal) put(v);
    for (double v : p.green) put(v);
    line += '\n';
    std::fwrite(line.data(), 1, line.size(), f);
  }
  if (std::fflush(f) != 0 || std::ferror(f)) throw VolumeIoError(path, "writing failed (disk full?)");
  file.reset();
  output.Commit();
}

}  // namespace dic
