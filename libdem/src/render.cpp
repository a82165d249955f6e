#include "dem/render.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>

#include "dem/config.hpp"
#include "detail/blur.hpp"
#include "detail/random.hpp"
#include "detail/toml_file.hpp"

namespace dem {
namespace {

using detail::BlurredBall;
using detail::BlurredSlab;
using detail::kPi;
using detail::SplitMix64;
using detail::NormalAt;
using detail::UniformAt;

constexpr int kWaves = 6;
constexpr double kCapClearance = 0.5;  // mm between the platen's edge and the upper box's walls
constexpr double kReach = 4.5;  // point spreads beyond this many sigma are taken as zero


// A counter-based engine for the standard distributions (Poisson noise): one stream per voxel.
struct CounterEngine {
  using result_type = uint64_t;
  uint64_t state;
  static constexpr result_type min() { return 0; }
  static constexpr result_type max() { return std::numeric_limits<uint64_t>::max(); }
  result_type operator()() {
    state += 0x9e3779b97f4a7c15ull;
    return SplitMix64(state);
  }
};

struct Wave {
  Vec3 k;  // world frame, rad/mm
  double phase;
  double amplitude;  // with the point spread's gain
  // Along a row the phase grows by k_x dx a voxel: the cosine and sine of that step turn the wave's
  // cosine and sine on from one voxel to the next (a rotation), instead of taking them afresh.
  double step_cos = 1.0, step_sin = 0.0;
};

struct DrawnClump {
  Vec3 centre;
  Vec3 sphere[2];
  int spheres = 2;
  double radius = 0.0;
  double mean = 0.0;
  std::array<Wave, kWaves> waves{};
  Vec3 lo, hi;  // bounding box with the point spread's reach (mm)
};

// A solid of the apparatus: a cuboid (optionally minus a vertical disc), or a tube about a vertical
// segment (round boxes).
struct Solid {
  bool tube = false;
  double lo[3] = {0, 0, 0};
  double hi[3] = {0, 0, 0};
  double hole_radius = 0.0, hole_cx = 0.0, hole_cy = 0.0;
  double cx = 0.0, cy = 0.0, length = 0.0, r_in = 0.0, r_out = 0.0;  // tube: segment (cx - length, cy)-(cx, cy)
  // A cuboid tilted about y through (tilt_cx, tilt_z): lo/hi of x and z are then along and across it.
  double tilt = 0.0, tilt_cx = 0.0, tilt_z = 0.0;
};

// The share of the voxel at distance rho from a vertical edge of radius R (flat-surface form), inside.
double InsideDisc(double radius, double sigma, double rho) {
  return 0.5 * (1.0 + std::erf((radius - rho) / (std::sqrt(2.0) * sigma)));
}

double RadialSigma(const double s[3], double dx, double dy, double rho) {
  if (rho < 1e-12) return std::sqrt(0.5 * (s[0] * s[0] + s[1] * s[1]));
  const double nx = dx / rho, ny = dy / rho;
  return std::sqrt(nx * nx * s[0] * s[0] + ny * ny * s[1] * s[1]);
}

double SolidShare(const Solid& q, const double s[3], const double p[3]) {
  if (q.tube) {
    const double sx = std::clamp(p[0], q.cx - q.length, q.cx);
    const double dx = p[0] - sx, dy = p[1] - q.cy;
    const double rho = std::hypot(dx, dy);
    const double sr = RadialSigma(s, dx, dy, rho);
    if (rho < q.r_in - kReach * sr || rho > q.r_out + kReach * sr) return 0.0;
    const double bore = q.r_in > 0.0 ? InsideDisc(q.r_in, sr, rho) : 0.0;
    return (InsideDisc(q.r_out, sr, rho) - bore) * BlurredSlab(q.lo[2], q.hi[2], s[2], p[2]);
  }
  if (q.tilt != 0.0) {
    // In the tilted frame: along (x') and across (z') the plate, each with the point spread projected.
    const double sn = std::sin(q.tilt), cs = std::cos(q.tilt);
    const double dx = p[0] - q.tilt_cx, dz = p[2] - q.tilt_z;
    const double along = cs * dx + sn * dz, across = -sn * dx + cs * dz;
    const double s_along = std::sqrt(cs * cs * s[0] * s[0] + sn * sn * s[2] * s[2]);
    const double s_across = std::sqrt(sn * sn * s[0] * s[0] + cs * cs * s[2] * s[2]);
    return BlurredSlab(q.lo[0], q.hi[0], s_along, along) * BlurredSlab(q.lo[1], q.hi[1], s[1], p[1]) *
           BlurredSlab(q.lo[2], q.hi[2], s_across, across);
  }
  double f = 1.0;
  for (int a = 0; a < 3; ++a) f *= BlurredSlab(q.lo[a], q.hi[a], s[a], p[a]);
  if (q.hole_radius > 0.0 && f > 0.0) {
    const double dx = p[0] - q.hole_cx, dy = p[1] - q.hole_cy;
    const double rho = std::hypot(dx, dy);
    f *= 1.0 - InsideDisc(q.hole_radius, RadialSigma(s, dx, dy, rho), rho);
  }
  return f;
}

std::vector<Solid> SolidsOf(const std::vector<ApparatusPart>& parts, double t) {
  std::vector<Solid> out;
  constexpr double kFar = 1e6;
  // The upper box's inside: the platen is drawn inside it, as on the apparatus (the DEM's platen
  // overhangs the walls, to leave no corner for a grain to escape by; a scanner would see a loading cap
  // inside the box).
  double inner_lo[2] = {kFar, kFar}, inner_hi[2] = {-kFar, -kFar};
  double upper_radius = 0.0, upper_cx = 0.0, upper_cy = 0.0;
  for (const ApparatusPart& part : parts) {
    if (part.part != "upper_wall") continue;
    if (part.kind == Wall::Kind::kPlate && part.axis < 2) {
      inner_lo[part.axis] = std::min(inner_lo[part.axis], part.position_mm);
      inner_hi[part.axis] = std::max(inner_hi[part.axis], part.position_mm);
    } else if (part.kind != Wall::Kind::kPlate) {
      upper_radius = part.radius_mm;
      upper_cx = part.cx_mm;
      upper_cy = part.cy_mm;
    }
  }
  const bool square = inner_hi[0] > inner_lo[0] && inner_hi[1] > inner_lo[1];
  for (const ApparatusPart& part : parts) {
    Solid q;
    // The lids are the DEM's device for holding the soil beside the upper box at the normal stress; the
    // apparatus has none, and a scanner would not see them (drawn, they would also move against the
    // upper box's walls they touch and spoil its registration).
    if (part.part == "lid") continue;
    if (part.part == "platen" && upper_radius > 0.0) {
      // A round cap: a disc of the box's radius (a tube without a bore).
      q.tube = true;
      q.cx = upper_cx;
      q.cy = upper_cy;
      q.r_in = 0.0;
      q.r_out = upper_radius - kCapClearance;
      q.lo[0] = q.cx - q.r_out;
      q.hi[0] = q.cx + q.r_out;
      q.lo[1] = q.cy - q.r_out;
      q.hi[1] = q.cy + q.r_out;
      q.lo[2] = part.position_mm;
      q.hi[2] = part.position_mm + t;
      out.push_back(q);
      continue;
    }
    const bool lower = part.part == "lower_wall" || part.part == "bottom";
    if (part.kind == Wall::Kind::kPlate) {
      const int a = part.axis;
      const int first = a == 0 ? 1 : 0;   // bound_a's axis
      const int second = a == 2 ? 1 : 2;  // bound_b's axis
      q.lo[a] = std::min(part.position_mm, part.position_mm + part.outward * t);
      q.hi[a] = std::max(part.position_mm, part.position_mm + part.outward * t);
      q.lo[first] = std::max(-kFar, part.bound_a_mm[0]);
      q.hi[first] = std::min(kFar, part.bound_a_mm[1]);
      q.lo[second] = std::max(-kFar, part.bound_b_mm[0]);
      q.hi[second] = std::min(kFar, part.bound_b_mm[1]);
      if (a != 2) {
        // Side walls: thick enough at the corners to meet their neighbours, and down to the floor's
        // underside (lower box) or up (upper box); never across the gap between the boxes.
        q.lo[first] -= t;
        q.hi[first] += t;
        if (lower) {
          q.lo[second] -= t;
        } else {
          q.hi[second] += t;
        }
      }
      q.hole_radius = part.hole_radius_mm;
      q.hole_cx = part.hole_cx_mm;
      q.hole_cy = part.hole_cy_mm;
      if (part.part == "platen" && square) {
        // With a clearance to the walls, as a loading cap has (and so that its motion does not show in
        // the walls' columns, where the upper box is registered).
        for (int b = 0; b < 2; ++b) {
          q.lo[b] = inner_lo[b] + kCapClearance;
          q.hi[b] = inner_hi[b] - kCapClearance;
        }
      }
      if (a == 2 && part.tilt_rad != 0.0) {
        // Tilted (physics.platen_tilt): x and z in the plate's own frame about (tilt_cx, position).
        q.tilt = part.tilt_rad;
        q.tilt_cx = part.tilt_cx_mm;
        q.tilt_z = part.position_mm;
        q.lo[0] -= part.tilt_cx_mm;
        q.hi[0] -= part.tilt_cx_mm;
        q.lo[2] -= part.position_mm;
        q.hi[2] -= part.position_mm;
      }
    } else {
      q.tube = true;
      q.cx = part.cx_mm;
      q.cy = part.cy_mm;
      q.length = part.kind == Wall::Kind::kStadium ? part.length_mm : 0.0;
      q.r_in = part.radius_mm;
      q.r_out = part.radius_mm + t;
      q.lo[0] = q.cx - q.length - q.r_out;
      q.hi[0] = q.cx + q.r_out;
      q.lo[1] = q.cy - q.r_out;
      q.hi[1] = q.cy + q.r_out;
      q.lo[2] = std::max(-kFar, part.z0_mm - (lower ? t : 0.0));
      q.hi[2] = std::min(kFar, part.z1_mm + (lower ? 0.0 : t));
    }
    out.push_back(q);
  }
  return out;
}

// The solid's axis-aligned bounding box in the simulation's frame (mm).
void WorldBox(const Solid& q, double lo[3], double hi[3]) {
  for (int a = 0; a < 3; ++a) {
    lo[a] = q.lo[a];
    hi[a] = q.hi[a];
  }
  if (q.tilt == 0.0) return;
  const double sn = std::sin(q.tilt), cs = std::cos(q.tilt);
  lo[0] = lo[2] = 1e300;
  hi[0] = hi[2] = -1e300;
  for (double u : {q.lo[0], q.hi[0]}) {
    for (double w : {q.lo[2], q.hi[2]}) {
      const double x = q.tilt_cx + cs * u - sn * w, z = q.tilt_z + sn * u + cs * w;
      lo[0] = std::min(lo[0], x);
      hi[0] = std::max(hi[0], x);
      lo[2] = std::min(lo[2], z);
      hi[2] = std::max(hi[2], z);
    }
  }
}

// Span of a solid's surface for the field of view (mm): side walls count on their axis only.
void Extend(const Solid& solid, const ApparatusPart& part, double lo[3], double hi[3]) {
  Solid q = solid;
  WorldBox(solid, q.lo, q.hi);
  q.tilt = 0.0;
  if (part.kind != Wall::Kind::kPlate) {
    for (int a = 0; a < 2; ++a) {
      lo[a] = std::min(lo[a], q.lo[a]);
      hi[a] = std::max(hi[a], q.hi[a]);
    }
    return;
  }
  const int a = part.axis;
  lo[a] = std::min(lo[a], q.lo[a]);
  hi[a] = std::max(hi[a], q.hi[a]);
}

double FullScale(int bits) { return bits == 16 ? 65535.0 : 255.0; }

}  // namespace

const char* ToString(NoiseKind kind) {
  switch (kind) {
    case NoiseKind::kNone:
      return "none";
    case NoiseKind::kGaussian:
      return "gaussian";
    case NoiseKind::kPoisson:
      return "poisson";
  }
  return "?";
}

bool ImagingModel::IsValid(std::string* why) const {
  const auto fail = [why](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  for (double v : voxel_mm) {
    if (!(v > 0 && std::isfinite(v))) return fail("voxel_mm must hold three positive sizes");
  }
  if (!(blur_mm >= 0)) return fail("blur_mm must be >= 0");
  for (double g : {grey_air, grey_tire, grey_aluminium, grey_sand}) {
    if (!(g >= 0 && g <= 1)) return fail("grey levels must be fractions of full scale (0..1)");
  }
  if (!(texture_rms >= 0 && texture_rms < 0.5)) return fail("texture rms must be in [0, 0.5)");
  if (!(texture_wavelength_min_voxels >= 2 && texture_wavelength_max_voxels >= texture_wavelength_min_voxels)) {
    return fail("texture wavelengths: need 2 <= min <= max (voxels)");
  }
  if (!(noise_sigma >= 0 && noise_sigma < 0.5)) return fail("noise sigma must be in [0, 0.5)");
  if (!(photons >= 1)) return fail("noise photons must be >= 1");
  if (!(ring_amplitude >= 0 && ring_amplitude < 0.5) || rings < 0 || rings > 1000) {
    return fail("ring artefacts: amplitude in [0, 0.5), 0..1000 rings");
  }
  if (!(cupping >= 0 && cupping < 1)) return fail("cupping must be in [0, 1)");
  if (bits != 8 && bits != 16) return fail("bits must be 8 or 16");
  if (!(wall_thickness_mm > 0)) return fail("wall_thickness_mm must be > 0");
  if (!(fov_margin_mm >= 0)) return fail("fov margin_mm must be >= 0");
  if (fov_mm) {
    for (int a = 0; a < 3; ++a) {
      if (!((*fov_mm)[2 * a + 1] >= (*fov_mm)[2 * a])) return fail("fov: each range must be [lo, hi] with lo <= hi");
    }
  }
  return true;
}

ImagingModel ParseImagingModel(const std::string& text, const std::string& origin) {
  const toml::table table = detail::ParseToml(text, origin);
  ImagingModel m;
  const auto number = [&origin](const toml::node& n, const std::string& key) {
    if (auto v = n.value<double>()) return *v;
    throw ConfigError(origin + ": " + key + ": expected a number");
  };
  const auto pair = [&](const toml::node& n, const std::string& key) {
    const toml::array* a = n.as_array();
    if (a == nullptr || a->size() != 2) throw ConfigError(origin + ": " + key + ": expected [lo, hi] (mm)");
    return std::array<double, 2>{number((*a)[0], key), number((*a)[1], key)};
  };
  std::array<std::optional<std::array<double, 2>>, 3> fov;
  const auto unknown = [&origin](const std::string& key, const std::string& allowed) {
    throw ConfigError(origin + ": unknown key '" + key + "' (allowed: " + allowed + ")");
  };
  for (const auto& [k, node] : table) {
    const std::string key(k.str());
    if (key == "voxel_mm") {
      const toml::array* a = node.as_array();
      if (a == nullptr || a->size() != 3) throw ConfigError(origin + ": voxel_mm: expected [x, y, z] (mm)");
      for (std::size_t i = 0; i < 3; ++i) m.voxel_mm[i] = number((*a)[i], key);
    } else if (key == "blur_mm") {
      m.blur_mm = number(node, key);
    } else if (key == "wall_thickness_mm") {
      m.wall_thickness_mm = number(node, key);
    } else if (key == "bits") {
      m.bits = static_cast<int>(number(node, key));
    } else if (key == "seed") {
      const double v = number(node, key);
      if (!(v >= 0) || v != std::floor(v)) throw ConfigError(origin + ": seed: expected a whole number >= 0");
      m.seed = static_cast<uint64_t>(v);
    } else if (key == "grey" || key == "texture" || key == "noise" || key == "artefacts" || key == "fov") {
      const toml::table* t = node.as_table();
      if (t == nullptr) throw ConfigError(origin + ": [" + key + "] must be a table");
      for (const auto& [k2, n2] : *t) {
        const std::string sub(k2.str());
        const std::string full = key + "." + sub;
        if (key == "grey") {
          if (sub == "air") m.grey_air = number(n2, full);
          else if (sub == "tire") m.grey_tire = number(n2, full);
          else if (sub == "aluminium") m.grey_aluminium = number(n2, full);
          else if (sub == "sand") m.grey_sand = number(n2, full);
          else unknown(full, "grey.air, grey.tire, grey.aluminium, grey.sand");
        } else if (key == "texture") {
          if (sub == "rms") m.texture_rms = number(n2, full);
          else if (sub == "wavelength_min_voxels") m.texture_wavelength_min_voxels = number(n2, full);
          else if (sub == "wavelength_max_voxels") m.texture_wavelength_max_voxels = number(n2, full);
          else unknown(full, "texture.rms, texture.wavelength_min_voxels, texture.wavelength_max_voxels");
        } else if (key == "noise") {
          if (sub == "kind") {
            const auto v = n2.value<std::string>();
            if (v && *v == "none") m.noise = NoiseKind::kNone;
            else if (v && *v == "gaussian") m.noise = NoiseKind::kGaussian;
            else if (v && *v == "poisson") m.noise = NoiseKind::kPoisson;
            else throw ConfigError(origin + ": noise.kind: expected \"none\", \"gaussian\" or \"poisson\"");
          } else if (sub == "sigma") {
            m.noise_sigma = number(n2, full);
          } else if (sub == "photons") {
            m.photons = number(n2, full);
          } else {
            unknown(full, "noise.kind, noise.sigma, noise.photons");
          }
        } else if (key == "artefacts") {
          if (sub == "ring_amplitude") m.ring_amplitude = number(n2, full);
          else if (sub == "rings") m.rings = static_cast<int>(number(n2, full));
          else if (sub == "cupping") m.cupping = number(n2, full);
          else unknown(full, "artefacts.ring_amplitude, artefacts.rings, artefacts.cupping");
        } else {
          if (sub == "x_mm") fov[0] = pair(n2, full);
          else if (sub == "y_mm") fov[1] = pair(n2, full);
          else if (sub == "z_mm") fov[2] = pair(n2, full);
          else if (sub == "margin_mm") m.fov_margin_mm = number(n2, full);
          else unknown(full, "fov.x_mm, fov.y_mm, fov.z_mm, fov.margin_mm");
        }
      }
    } else {
      unknown(key, "voxel_mm, blur_mm, wall_thickness_mm, bits, seed, [grey], [texture], [noise], [artefacts], [fov]");
    }
  }
  const int given = (fov[0] ? 1 : 0) + (fov[1] ? 1 : 0) + (fov[2] ? 1 : 0);
  if (given != 0 && given != 3) throw ConfigError(origin + ": [fov] needs all of x_mm, y_mm and z_mm");
  if (given == 3) m.fov_mm = std::array<double, 6>{(*fov[0])[0], (*fov[0])[1], (*fov[1])[0], (*fov[1])[1],
                                                   (*fov[2])[0], (*fov[2])[1]};
  std::string why;
  if (!m.IsValid(&why)) throw ConfigError(origin + ": " + why);
  return m;
}

ImagingModel LoadImagingModel(const std::string& path) {
  return ParseImagingModel(detail::ReadTextFile(path), path);
}

std::array<double, 3> FieldOfView::ToVoxel(const std::array<double, 3>& p) const {
  return {(p[0] - origin_mm[0]) / voxel_mm[0], (p[1] - origin_mm[1]) / voxel_mm[1], (p[2] - origin_mm[2]) / voxel_mm[2]};
}

std::array<double, 3> FieldOfView::ToMm(const std::array<double, 3>& v) const {
  return {origin_mm[0] + v[0] * voxel_mm[0], origin_mm[1] + v[1] * voxel_mm[1], origin_mm[2] + v[2] * voxel_mm[2]};
}

FieldOfView FieldOfViewFor(const std::vector<ScanState>& scans, const ImagingModel& model) {
  std::string why;
  if (!model.IsValid(&why)) throw ConfigError("imaging: " + why);
  double lo[3], hi[3];
  if (model.fov_mm) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = (*model.fov_mm)[static_cast<std::size_t>(2 * a)];
      hi[a] = (*model.fov_mm)[static_cast<std::size_t>(2 * a + 1)];
    }
  } else {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::numeric_limits<double>::infinity();
      hi[a] = -std::numeric_limits<double>::infinity();
    }
    for (const ScanState& s : scans) {
      for (const ParticleState& p : s.particles) {
        const Vec3 axis = Rotate(p.orientation, {p.half_length_mm, 0.0, 0.0});
        for (int a = 0; a < 3; ++a) {
          const double e = std::abs(axis[static_cast<std::size_t>(a)]) + p.radius_mm;
          lo[a] = std::min(lo[a], p.position_mm[static_cast<std::size_t>(a)] - e);
          hi[a] = std::max(hi[a], p.position_mm[static_cast<std::size_t>(a)] + e);
        }
      }
      const std::vector<Solid> solids = SolidsOf(s.apparatus, model.wall_thickness_mm);
      for (std::size_t k = 0; k < solids.size(); ++k) Extend(solids[k], s.apparatus[k], lo, hi);
    }
    for (int a = 0; a < 3; ++a) {
      if (!(hi[a] >= lo[a])) throw ConfigError("render: the scans hold no grains and no walls to frame");
      lo[a] -= model.fov_margin_mm;
      hi[a] += model.fov_margin_mm;
    }
  }
  FieldOfView fov;
  fov.voxel_mm = model.voxel_mm;
  int64_t n[3];
  for (int a = 0; a < 3; ++a) {
    const double v = model.voxel_mm[static_cast<std::size_t>(a)];
    n[a] = static_cast<int64_t>(std::floor((hi[a] - lo[a]) / v + 1e-9)) + 1;
    if (n[a] > 2048) {
      throw ConfigError("render: the field of view is " + std::to_string(n[a]) + " voxels along " +
                        std::string(1, static_cast<char>('x' + a)) + " (at most 2048): set [fov] or larger voxels");
    }
    // Centred on the span.
    fov.origin_mm[static_cast<std::size_t>(a)] = 0.5 * (lo[a] + hi[a]) - 0.5 * static_cast<double>(n[a] - 1) * v;
  }
  fov.dims = {n[0], n[1], n[2]};
  return fov;
}

dic::Volume RenderScan(const ScanState& scan, const ImagingModel& model, const FieldOfView& fov, uint64_t noise_stream,
                       RenderStats* stats) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string why;
  if (!model.IsValid(&why)) throw ConfigError("imaging: " + why);
  const double full = FullScale(model.bits);
  // The point spread per axis: optics and the voxel's integration.
  double sigma[3];
  for (int a = 0; a < 3; ++a) {
    const double v = fov.voxel_mm[static_cast<std::size_t>(a)];
    sigma[a] = std::sqrt(model.blur_mm * model.blur_mm + v * v / 12.0);
  }
  const double sigma_max = std::max({sigma[0], sigma[1], sigma[2]});
  const double voxel_min = std::min({fov.voxel_mm[0], fov.voxel_mm[1], fov.voxel_mm[2]});

  std::vector<DrawnClump> clumps;
  clumps.reserve(scan.particles.size());
  const double lo_fov[3] = {fov.origin_mm[0] - 0.5 * fov.voxel_mm[0], fov.origin_mm[1] - 0.5 * fov.voxel_mm[1],
                            fov.origin_mm[2] - 0.5 * fov.voxel_mm[2]};
  const double hi_fov[3] = {lo_fov[0] + static_cast<double>(fov.dims.nx) * fov.voxel_mm[0],
                            lo_fov[1] + static_cast<double>(fov.dims.ny) * fov.voxel_mm[1],
                            lo_fov[2] + static_cast<double>(fov.dims.nz) * fov.voxel_mm[2]};
  for (const ParticleState& p : scan.particles) {
    DrawnClump c;
    c.centre = p.position_mm;
    const Vec3 axis = Rotate(p.orientation, {p.half_length_mm, 0.0, 0.0});
    c.spheres = p.half_length_mm > 0.0 ? 2 : 1;
    for (int a = 0; a < 3; ++a) {
      const auto i = static_cast<std::size_t>(a);
      c.sphere[0][i] = p.position_mm[i] + axis[i];
      c.sphere[1][i] = p.position_mm[i] - axis[i];
      const double e = std::abs(axis[i]) + p.radius_mm + kReach * sigma_max;
      c.lo[i] = p.position_mm[i] - e;
      c.hi[i] = p.position_mm[i] + e;
    }
    bool visible = true;
    for (int a = 0; a < 3; ++a) {
      if (c.hi[static_cast<std::size_t>(a)] < lo_fov[a] || c.lo[static_cast<std::size_t>(a)] > hi_fov[a]) visible = false;
    }
    if (!visible) continue;
    c.radius = p.radius_mm;
    c.mean = (p.material == 1 ? model.grey_tire : model.grey_sand) * full;
    // Texture: plane waves fixed in the clump's body frame, turned into the world frame.
    const uint64_t key = SplitMix64(model.seed ^ SplitMix64(0x7465787475726500ull + static_cast<uint64_t>(p.clump)));
    const double amplitude = model.texture_rms * full * std::sqrt(2.0 / kWaves);
    for (int w = 0; w < kWaves; ++w) {
      const uint64_t b = static_cast<uint64_t>(w) * 8;
      const double wavelength =
          voxel_min * (model.texture_wavelength_min_voxels +
                       (model.texture_wavelength_max_voxels - model.texture_wavelength_min_voxels) * UniformAt(key, b));
      const double cos_theta = 2.0 * UniformAt(key, b + 1) - 1.0;
      const double azimuth = 2.0 * kPi * UniformAt(key, b + 2);
      const double sin_theta = std::sqrt(std::max(0.0, 1.0 - cos_theta * cos_theta));
      const double k = 2.0 * kPi / wavelength;
      const Vec3 body = {k * sin_theta * std::cos(azimuth), k * sin_theta * std::sin(azimuth), k * cos_theta};
      Wave& wave = c.waves[static_cast<std::size_t>(w)];
      wave.k = Rotate(p.orientation, body);
      wave.phase = 2.0 * kPi * UniformAt(key, b + 3);
      double attenuation = 0.0;
      for (int a = 0; a < 3; ++a) {
        const double ka = wave.k[static_cast<std::size_t>(a)] * sigma[a];
        attenuation += ka * ka;
      }
      wave.amplitude = amplitude * std::exp(-0.5 * attenuation);
      wave.step_cos = std::cos(wave.k[0] * fov.voxel_mm[0]);
      wave.step_sin = std::sin(wave.k[0] * fov.voxel_mm[0]);
    }
    clumps.push_back(c);
  }
  const std::vector<Solid> solids = SolidsOf(scan.apparatus, model.wall_thickness_mm);

  const int64_t nx = fov.dims.nx, ny = fov.dims.ny, nz = fov.dims.nz;
  // Voxel index range [first, last] of the span [lo, hi] (mm) along axis a, clipped to the scan.
  const auto range = [&](double lo, double hi, int a, int64_t n, int64_t* first, int64_t* last) {
    const double v = fov.voxel_mm[static_cast<std::size_t>(a)];
    const double o = fov.origin_mm[static_cast<std::size_t>(a)];
    *first = std::max<int64_t>(0, static_cast<int64_t>(std::ceil((lo - o) / v)));
    *last = std::min<int64_t>(n - 1, static_cast<int64_t>(std::floor((hi - o) / v)));
  };
  // Clumps by the slices they reach.
  std::vector<std::vector<int>> by_slice(static_cast<std::size_t>(nz));
  for (std::size_t c = 0; c < clumps.size(); ++c) {
    int64_t z0, z1;
    range(clumps[c].lo[2], clumps[c].hi[2], 2, nz, &z0, &z1);
    for (int64_t z = z0; z <= z1; ++z) by_slice[static_cast<std::size_t>(z)].push_back(static_cast<int>(c));
  }
  struct SolidRange {
    int64_t x0, x1, y0, y1, z0, z1;
  };
  std::vector<SolidRange> solid_ranges;
  int64_t parts_drawn = 0;
  for (const Solid& q : solids) {
    SolidRange r;
    double lo[3], hi[3];
    WorldBox(q, lo, hi);
    range(lo[0] - kReach * sigma[0], hi[0] + kReach * sigma[0], 0, nx, &r.x0, &r.x1);
    range(lo[1] - kReach * sigma[1], hi[1] + kReach * sigma[1], 1, ny, &r.y0, &r.y1);
    range(lo[2] - kReach * sigma[2], hi[2] + kReach * sigma[2], 2, nz, &r.z0, &r.z1);
    if (r.x0 <= r.x1 && r.y0 <= r.y1 && r.z0 <= r.z1) ++parts_drawn;
    solid_ranges.push_back(r);
  }

  dic::Volume volume(fov.dims, fov.voxel_mm, fov.origin_mm);
  dic::Volume covered(fov.dims);
  const double aluminium = model.grey_aluminium * full;
#pragma omp parallel for schedule(dynamic, 1)
  for (int64_t z = 0; z < nz; ++z) {
    const double pz = fov.origin_mm[2] + static_cast<double>(z) * fov.voxel_mm[2];
    for (int index : by_slice[static_cast<std::size_t>(z)]) {
      const DrawnClump& c = clumps[static_cast<std::size_t>(index)];
      int64_t x0, x1, y0, y1;
      range(c.lo[0], c.hi[0], 0, nx, &x0, &x1);
      range(c.lo[1], c.hi[1], 1, ny, &y0, &y1);
      for (int64_t y = y0; y <= y1; ++y) {
        const double py = fov.origin_mm[1] + static_cast<double>(y) * fov.voxel_mm[1];
        std::array<double, kWaves> wave_cos{}, wave_sin{};
        {
          const double qx = fov.origin_mm[0] + static_cast<double>(x0) * fov.voxel_mm[0] - c.centre[0];
          const double qy = py - c.centre[1], qz = pz - c.centre[2];
          for (int w = 0; w < kWaves; ++w) {
            const Wave& wv = c.waves[static_cast<std::size_t>(w)];
            const double phase = wv.k[0] * qx + wv.k[1] * qy + wv.k[2] * qz + wv.phase;
            wave_cos[static_cast<std::size_t>(w)] = std::cos(phase);
            wave_sin[static_cast<std::size_t>(w)] = std::sin(phase);
          }
        }
        for (int64_t x = x0; x <= x1; ++x) {
          if (x > x0) {
            for (std::size_t w = 0; w < kWaves; ++w) {
              const Wave& wv = c.waves[w];
              const double cw = wave_cos[w] * wv.step_cos - wave_sin[w] * wv.step_sin;
              wave_sin[w] = wave_sin[w] * wv.step_cos + wave_cos[w] * wv.step_sin;
              wave_cos[w] = cw;
            }
          }
          const double px = fov.origin_mm[0] + static_cast<double>(x) * fov.voxel_mm[0];
          double outside = 1.0;  // share of the voxel outside both spheres
          for (int s = 0; s < c.spheres; ++s) {
            const double dx = px - c.sphere[s][0], dy = py - c.sphere[s][1], dz = pz - c.sphere[s][2];
            const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
            double sn = sigma[0];
            if (d > 1e-12) {
              sn = std::sqrt((dx * dx * sigma[0] * sigma[0] + dy * dy * sigma[1] * sigma[1] +
                              dz * dz * sigma[2] * sigma[2]) / (d * d));
            }
            double f;
            if (d < c.radius - kReach * sn) {
              f = 1.0;
            } else if (d > c.radius + kReach * sn) {
              f = 0.0;
            } else {
              f = BlurredBall(c.radius, sn, d);
            }
            outside *= 1.0 - f;
          }
          const double share = 1.0 - outside;
          if (share <= 0.0) continue;
          double grey = c.mean;
          for (std::size_t w = 0; w < kWaves; ++w) grey += c.waves[w].amplitude * wave_cos[w];
          volume(x, y, z) += static_cast<float>(grey * share);
          covered(x, y, z) += static_cast<float>(share);
        }
      }
    }
    for (std::size_t k = 0; k < solids.size(); ++k) {
      const SolidRange& r = solid_ranges[k];
      if (z < r.z0 || z > r.z1) continue;
      for (int64_t y = r.y0; y <= r.y1; ++y) {
        const double py = fov.origin_mm[1] + static_cast<double>(y) * fov.voxel_mm[1];
        for (int64_t x = r.x0; x <= r.x1; ++x) {
          const double p[3] = {fov.origin_mm[0] + static_cast<double>(x) * fov.voxel_mm[0], py, pz};
          const double share = SolidShare(solids[k], sigma, p);
          if (share <= 1e-12) continue;
          volume(x, y, z) += static_cast<float>(aluminium * share);
          covered(x, y, z) += static_cast<float>(share);
        }
      }
    }
  }

  // Per column (x, y): cupping about the rotation axis (the field of view's centre) and the rings.
  std::vector<float> cup(static_cast<std::size_t>(nx * ny), 1.0f);
  std::vector<float> ring(static_cast<std::size_t>(nx * ny), 0.0f);
  {
    const double cx = 0.5 * static_cast<double>(nx - 1), cy = 0.5 * static_cast<double>(ny - 1);
    const double rho_max = std::hypot(0.5 * static_cast<double>(nx), 0.5 * static_cast<double>(ny));
    const uint64_t ring_key = SplitMix64(model.seed ^ 0x72696e6773ull);
    std::vector<double> ring_radius, ring_level;
    if (model.ring_amplitude > 0.0) {
      for (int k = 0; k < model.rings; ++k) {
        ring_radius.push_back(rho_max * UniformAt(ring_key, static_cast<uint64_t>(k)));
        ring_level.push_back(model.ring_amplitude * full * NormalAt(ring_key ^ 0x5a5a, static_cast<uint64_t>(k)));
      }
    }
    for (int64_t y = 0; y < ny; ++y) {
      for (int64_t x = 0; x < nx; ++x) {
        const double rho = std::hypot(static_cast<double>(x) - cx, static_cast<double>(y) - cy);  // detector pixels
        const auto i = static_cast<std::size_t>(x + nx * y);
        const double r = std::min(1.0, rho / rho_max);
        cup[i] = static_cast<float>(1.0 - model.cupping * (1.0 - r * r));
        double level = 0.0;
        for (std::size_t k = 0; k < ring_radius.size(); ++k) {
          const double d = rho - ring_radius[k];
          level += ring_level[k] * std::exp(-d * d / (2.0 * 0.6 * 0.6));
        }
        ring[i] = static_cast<float>(level);
      }
    }
  }
  const double air = model.grey_air * full;
  const uint64_t noise_key = SplitMix64(model.seed ^ SplitMix64(0x6e6f697365ull + noise_stream));
  const int64_t slice = nx * ny;
  float* v = volume.data();
  const float* f = covered.data();
#pragma omp parallel for schedule(static)
  for (int64_t z = 0; z < nz; ++z) {
    for (int64_t j = 0; j < slice; ++j) {
      const int64_t i = z * slice + j;
      const double share = f[i];
      double value = share > 1.0 ? v[i] / share : v[i] + air * (1.0 - share);
      value = air + (value - air) * cup[static_cast<std::size_t>(j)] + ring[static_cast<std::size_t>(j)];
      if (model.noise == NoiseKind::kGaussian && model.noise_sigma > 0.0) {
        value += model.noise_sigma * full * NormalAt(noise_key, static_cast<uint64_t>(i));
      } else if (model.noise == NoiseKind::kPoisson) {
        const double mean = std::max(0.0, value / full * model.photons);
        CounterEngine engine{SplitMix64(noise_key ^ SplitMix64(static_cast<uint64_t>(i)))};
        std::poisson_distribution<long> counts(std::max(mean, 1e-12));
        value = static_cast<double>(counts(engine)) / model.photons * full;
      }
      v[i] = static_cast<float>(std::clamp(std::round(value), 0.0, full));
    }
  }
  volume.source_type = model.bits == 16 ? dic::SampleType::kUInt16 : dic::SampleType::kUInt8;
  volume.spacing_source = dic::SpacingSource::kUser;
  if (stats) {
    stats->clumps_drawn = static_cast<int64_t>(clumps.size());
    stats->parts_drawn = parts_drawn;
    stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return volume;
}

}  // namespace dem
