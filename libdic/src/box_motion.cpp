#include "dic/box_motion.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "detail/rigid_offset.hpp"

namespace dic {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Volume CropZ(const Volume& v, int64_t z0, int64_t z1) {
  Volume out({v.nx(), v.ny(), z1 - z0}, v.spacing_mm);
  std::copy(v.slice(z0), v.slice(z0) + (z1 - z0) * v.nx() * v.ny(), out.data());
  return out;
}

// Mean of the finite voxels of every 61st voxel: the fill value for non-finite voxels of a coarse estimate.
float SparseMean(const Volume& v) {
  double sum = 0.0;
  int64_t n = 0;
  for (int64_t i = 0; i < v.voxel_count(); i += 61) {
    if (std::isfinite(v.data()[i])) {
      sum += v.data()[i];
      ++n;
    }
  }
  return n > 0 ? static_cast<float>(sum / static_cast<double>(n)) : 0.0f;
}

// Component by component; the mean of the middle two for an even count.
std::array<double, 3> Median(const std::vector<std::array<double, 3>>& values) {
  std::array<double, 3> m{};
  for (int a = 0; a < 3; ++a) {
    std::vector<double> c;
    for (const auto& v : values) c.push_back(v[a]);
    std::sort(c.begin(), c.end());
    const std::size_t n = c.size();
    m[a] = n == 0 ? 0.0 : n % 2 ? c[n / 2] : 0.5 * (c[n / 2 - 1] + c[n / 2]);
  }
  return m;
}

}  // namespace

const char* ToString(Box box) {
  switch (box) {
    case Box::kNone: return "none";
    case Box::kLower: return "lower";
    case Box::kUpper: return "upper";
  }
  return "none";
}

std::array<double, 3> RigidMotion::At(const std::array<double, 3>& x) const {
  const double d[3] = {x[0] - centre[0], x[1] - centre[1], x[2] - centre[2]};
  // t + w x d
  return {translation[0] + rotation[1] * d[2] - rotation[2] * d[1],
          translation[1] + rotation[2] * d[0] - rotation[0] * d[2],
          translation[2] + rotation[0] * d[1] - rotation[1] * d[0]};
}

CoarseBoxMotion EstimateCoarseBoxMotion(const Volume& reference, const Volume& deformed,
                                        const BoxMotionOptions& options) {
  if (reference.dims() != deformed.dims()) throw std::invalid_argument("box motion: the scans differ in size");
  CoarseBoxMotion out;
  const int64_t nz = reference.nz();
  const int slabs = std::clamp<int>(options.slabs, 2, static_cast<int>(std::max<int64_t>(2, nz / 8)));
  const float ref_fill = SparseMean(reference);
  const float def_fill = SparseMean(deformed);
  for (int s = 0; s < slabs; ++s) {
    const int64_t z0 = nz * s / slabs;
    const int64_t z1 = nz * (s + 1) / slabs;
    const std::array<double, 3> t = detail::EstimateRigidOffset(CropZ(reference, z0, z1), CropZ(deformed, z0, z1),
                                                                ref_fill, def_fill);
    out.slabs.emplace_back(0.5 * static_cast<double>(z0 + z1 - 1), t);
  }
  // The plateaus: the median translation of the lower and of the upper half of the slabs, so that one
  // slab that phase correlation gets wrong (the box's floor with few grains in it, say) moves neither.
  const int axis = options.shear_axis;
  std::vector<std::array<double, 3>> lower_half, upper_half;
  for (int s = 0; s < slabs; ++s) (2 * s < slabs ? lower_half : upper_half).push_back(out.slabs[s].second);
  const double bottom = Median(lower_half)[axis];
  const double top = Median(upper_half)[axis];
  if (options.shear_plane_z) {
    if (*options.shear_plane_z < 0 || *options.shear_plane_z > static_cast<double>(nz - 1)) {
      throw std::invalid_argument("--shear-plane: z = " + std::to_string(*options.shear_plane_z) +
                                  " lies outside the scan (0.." + std::to_string(nz - 1) + ")");
    }
    out.shear_plane_z = *options.shear_plane_z;
    out.plane_source = "given";
  } else if (std::abs(top - bottom) < 1.5) {
    out.shear_plane_z = 0.5 * static_cast<double>(nz - 1);
    out.plane_source = "none (no shear detected: middle of the scan)";
  } else {
    // Between the two slabs where most slabs lie on their plateau's side (each slab counted on the side
    // of the plateau it is nearer), where the translation along the shear direction crosses halfway
    // between the plateaus (the middle of the two if an outlier breaks the crossing).
    const double half = 0.5 * (bottom + top);
    int split = 0, agreeing = -1;
    for (int s = 0; s + 1 < slabs; ++s) {
      int n = 0;
      for (int k = 0; k < slabs; ++k) {
        const double t = out.slabs[k].second[axis];
        n += (k <= s) == (std::abs(t - bottom) < std::abs(t - top)) ? 1 : 0;
      }
      if (n > agreeing) {
        agreeing = n;
        split = s;
      }
    }
    const double a = out.slabs[split].second[axis] - half;
    const double b = out.slabs[split + 1].second[axis] - half;
    const double f = (a <= 0) != (b <= 0) ? a / (a - b) : 0.5;
    out.shear_plane_z = out.slabs[split].first + f * (out.slabs[split + 1].first - out.slabs[split].first);
    out.plane_source = "detected";
  }
  std::vector<std::array<double, 3>> lower;
  std::vector<std::array<double, 3>> upper;
  for (int s = 0; s < slabs; ++s) {
    const int64_t z0 = nz * s / slabs;
    const int64_t z1 = nz * (s + 1) / slabs;
    if (static_cast<double>(z1) <= out.shear_plane_z) lower.push_back(out.slabs[s].second);
    if (static_cast<double>(z0) > out.shear_plane_z) upper.push_back(out.slabs[s].second);
  }
  out.lower = lower.empty() ? out.slabs.front().second : Median(lower);
  out.upper = upper.empty() ? out.slabs.back().second : Median(upper);
  return out;
}

namespace {

// The converged points farther than `exclusion` from the plane on the half's side (every converged point
// for one body), the exclusion halved until at least 4 are found.
std::vector<const PointResult*> FarPoints(const DisplacementField& field, double plane, double exclusion, int half,
                                          bool one_body) {
  std::vector<const PointResult*> used;
  for (double keep_out = exclusion; used.size() < 4 && keep_out >= 0.0; keep_out = keep_out > 1.0 ? keep_out / 2 : -1) {
    used.clear();
    for (const PointResult& p : field.points) {
      if (p.status != PointStatus::kConverged) continue;
      const double dz = p.position[2] - plane;
      if (one_body || (half == 0 ? -dz : dz) > keep_out) used.push_back(&p);
    }
  }
  return used;
}

std::array<double, 3> Centroid(const std::vector<const PointResult*>& points) {
  std::array<double, 3> c{};
  for (const PointResult* p : points) {
    for (int a = 0; a < 3; ++a) c[a] += p->position[a] / static_cast<double>(points.size());
  }
  return c;
}

// Least-squares fit of u = t + w x (x - c) to the points' displacements, about m's centre c. Components
// (t_x, t_y, t_z, w_x, w_y, w_z) marked free are fitted; the others keep their value in `m`. The residual
// is over the rows that hold a free component.
void FitRigid(const std::vector<const PointResult*>& used, const std::array<bool, kMotionComponents>& free,
              RigidMotion* m) {
  // u = t + w x d: for each point three rows in the six unknowns (t, w).
  const auto rows = static_cast<Eigen::Index>(3 * used.size());
  Eigen::MatrixXd a(rows, kMotionComponents);
  Eigen::VectorXd b(rows);
  for (std::size_t i = 0; i < used.size(); ++i) {
    const auto& x = used[i]->position;
    const double d[3] = {x[0] - m->centre[0], x[1] - m->centre[1], x[2] - m->centre[2]};
    const auto r = static_cast<Eigen::Index>(3 * i);
    a.row(r) << 1, 0, 0, 0, d[2], -d[1];
    a.row(r + 1) << 0, 1, 0, -d[2], 0, d[0];
    a.row(r + 2) << 0, 0, 1, d[1], -d[0], 0;
    for (int k = 0; k < 3; ++k) b(r + k) = used[i]->displacement[static_cast<std::size_t>(k)];
  }
  Eigen::VectorXd given(kMotionComponents);
  for (int k = 0; k < 3; ++k) {
    given(k) = m->translation[static_cast<std::size_t>(k)];
    given(3 + k) = m->rotation[static_cast<std::size_t>(k)];
  }
  std::vector<Eigen::Index> fitted;
  for (int k = 0; k < kMotionComponents; ++k) {
    if (free[static_cast<std::size_t>(k)]) {
      fitted.push_back(k);
    } else {
      b -= a.col(k) * given(k);
    }
  }
  std::vector<Eigen::Index> informative;  // rows in which a fitted component appears
  for (Eigen::Index r = 0; r < rows; ++r) {
    bool any = false;
    for (Eigen::Index k : fitted) any = any || a(r, k) != 0.0;
    if (any) informative.push_back(r);
  }
  Eigen::MatrixXd af(static_cast<Eigen::Index>(informative.size()), static_cast<Eigen::Index>(fitted.size()));
  Eigen::VectorXd bf(static_cast<Eigen::Index>(informative.size()));
  for (std::size_t i = 0; i < informative.size(); ++i) {
    for (std::size_t k = 0; k < fitted.size(); ++k) {
      af(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(k)) = a(informative[i], fitted[k]);
    }
    bf(static_cast<Eigen::Index>(i)) = b(informative[i]);
  }
  const Eigen::VectorXd x = af.colPivHouseholderQr().solve(bf);
  for (std::size_t k = 0; k < fitted.size(); ++k) given(fitted[k]) = x(static_cast<Eigen::Index>(k));
  for (int k = 0; k < 3; ++k) {
    m->translation[static_cast<std::size_t>(k)] = given(k);
    m->rotation[static_cast<std::size_t>(k)] = given(3 + k);
  }
  m->points = static_cast<int64_t>(used.size());
  m->rms_residual = std::sqrt((af * x - bf).squaredNorm() / static_cast<double>(used.size()));
}

}  // namespace

const char* ToString(MotionSource source) {
  switch (source) {
    case MotionSource::kWalls: return "walls";
    case MotionSource::kSoil: return "soil";
    case MotionSource::kLowerBox: return "lower_box";
    case MotionSource::kCoarse: return "coarse";
  }
  return "coarse";
}

const char* MotionComponentName(int component) {
  static const char* names[kMotionComponents] = {"translation_x", "translation_y", "translation_z",
                                                 "rotation_x",    "rotation_y",    "rotation_z"};
  return names[component];
}

BoxMotion FitBoxMotion(const DisplacementField& field, const CoarseBoxMotion& coarse, double exclusion,
                       const std::optional<WallMotion>& walls, const std::string& walls_missing) {
  BoxMotion out;
  out.shear_plane_z = coarse.shear_plane_z;
  out.plane_source = coarse.plane_source;
  // Without a detected shear the two halves move together: one fit over every converged point.
  const bool one_body = coarse.plane_source.rfind("none", 0) == 0;
  constexpr std::array<bool, kMotionComponents> kAll = {true, true, true, true, true, true};
  std::array<std::vector<const PointResult*>, 2> used;
  for (int half = 0; half < 2; ++half) {
    used[half] = FarPoints(field, coarse.shear_plane_z, exclusion, half, one_body);
    RigidMotion& m = half == 0 ? out.soil_lower : out.soil_upper;
    m.translation = half == 0 ? coarse.lower : coarse.upper;
    if (used[half].size() < 4) continue;
    m.centre = Centroid(used[half]);
    FitRigid(used[half], kAll, &m);
  }
  if (walls) {
    out.walls = walls;
    out.lower = walls->lower;
    out.upper = walls->upper;
    out.lower_sources.fill(MotionSource::kWalls);
    out.upper_sources.fill(MotionSource::kWalls);
    out.method = "box walls (masked rigid registration)";
    return out;
  }
  out.method = "soil far from the shear plane (" + walls_missing + ")";
  out.lower = out.soil_lower;
  out.lower_sources.fill(used[0].size() >= 4 ? MotionSource::kSoil : MotionSource::kCoarse);
  if (one_body) {
    out.upper = out.soil_upper;
    out.upper_sources = out.lower_sources;
    return out;
  }
  // The upper box: its lateral motion from its soil, the rest as the lower box moves.
  constexpr std::array<bool, kMotionComponents> kLateral = {true, true, false, false, false, true};
  RigidMotion& up = out.upper;
  up.translation = coarse.upper;
  up.centre = used[1].size() >= 4 ? Centroid(used[1]) : out.lower.centre;
  up.translation[2] = out.lower.At(up.centre)[2];
  up.rotation[0] = out.lower.rotation[0];
  up.rotation[1] = out.lower.rotation[1];
  for (int k = 0; k < kMotionComponents; ++k) {
    out.upper_sources[static_cast<std::size_t>(k)] =
        !kLateral[static_cast<std::size_t>(k)] ? MotionSource::kLowerBox
                                               : used[1].size() >= 4 ? MotionSource::kSoil : MotionSource::kCoarse;
  }
  if (used[1].size() >= 4) FitRigid(used[1], kLateral, &up);
  return out;
}

Box BoxOf(const PointResult& point, double shear_plane_z) {
  if (point.status != PointStatus::kConverged) return Box::kNone;
  return point.position[2] < shear_plane_z ? Box::kLower : Box::kUpper;
}

std::array<double, 3> RelativeDisplacement(const PointResult& point, const BoxMotion& boxes) {
  const Box box = BoxOf(point, boxes.shear_plane_z);
  if (box == Box::kNone) return {kNaN, kNaN, kNaN};
  const std::array<double, 3> rigid = (box == Box::kLower ? boxes.lower : boxes.upper).At(point.position);
  return {point.displacement[0] - rigid[0], point.displacement[1] - rigid[1], point.displacement[2] - rigid[2]};
}

}  // namespace dic
