#include "foreign_scenes.hpp"

#include <algorithm>
#include <cmath>

namespace ctdic_test {
namespace {

uint64_t SplitMix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// Uniform in [0, 1) from a hash of (seed, counter).
double Uniform(uint64_t seed, uint64_t counter) {
  return static_cast<double>(SplitMix(seed * 0x100000001b3ULL ^ SplitMix(counter)) >> 11) * 0x1.0p-53;
}

// A value in [-1, 1] at each lattice point, from the seed.
double Lattice(int64_t x, int64_t y, int64_t z, uint64_t seed) {
  const uint64_t h = SplitMix(seed ^ SplitMix(static_cast<uint64_t>(x) * 73856093ULL ^
                                              static_cast<uint64_t>(y) * 19349663ULL ^
                                              static_cast<uint64_t>(z) * 83492791ULL));
  return static_cast<double>(h >> 11) * 0x1.0p-52 - 1.0;
}

double Fade(double t) { return t * t * t * (t * (t * 6.0 - 15.0) + 10.0); }

// Value noise, C2 (quintic fade between lattice values), lattice spacing 1.
double ValueNoise(double x, double y, double z, uint64_t seed) {
  const double fx = std::floor(x);
  const double fy = std::floor(y);
  const double fz = std::floor(z);
  const auto ix = static_cast<int64_t>(fx);
  const auto iy = static_cast<int64_t>(fy);
  const auto iz = static_cast<int64_t>(fz);
  const double tx = Fade(x - fx);
  const double ty = Fade(y - fy);
  const double tz = Fade(z - fz);
  double v = 0.0;
  for (int c = 0; c < 8; ++c) {
    const int dx = c & 1;
    const int dy = (c >> 1) & 1;
    const int dz = (c >> 2) & 1;
    const double w = (dx ? tx : 1 - tx) * (dy ? ty : 1 - ty) * (dz ? tz : 1 - tz);
    v += w * Lattice(ix + dx, iy + dy, iz + dz, seed);
  }
  return v;
}

// Gaussian by Box-Muller from two hashed uniforms.
double Gaussian(uint64_t seed, uint64_t counter) {
  const double u1 = std::max(Uniform(seed, 2 * counter), 1e-300);
  const double u2 = Uniform(seed, 2 * counter + 1);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// 1 inside [lo, hi], with erf edges of width s.
double SoftBox(double p, double lo, double hi, double s) {
  const double k = 1.0 / (s * std::sqrt(2.0));
  return 0.25 * (std::erf((p - lo) * k) + 1.0) * (std::erf((hi - p) * k) + 1.0);
}

}  // namespace

EllipsoidSoil::EllipsoidSoil(const EllipsoidSoilOptions& options) : options_(options) {
  const EllipsoidSoilOptions& o = options_;
  uint64_t counter = 0;
  const auto next = [&]() { return Uniform(o.seed, counter++); };
  cell_size_ = 2.0 * o.radius_max + 4.0 * o.edge_sigma;
  for (int a = 0; a < 3; ++a) {
    cell_origin_[a] = o.lo[a] - cell_size_;
    cells_[a] = static_cast<int64_t>(std::ceil((o.hi[a] - o.lo[a]) / cell_size_)) + 3;
  }
  cell_grains_.assign(static_cast<std::size_t>(cells_[0] * cells_[1] * cells_[2]), {});
  const auto cell_of = [&](const std::array<double, 3>& p, int a) {
    return std::clamp<int64_t>(static_cast<int64_t>(std::floor((p[a] - cell_origin_[a]) / cell_size_)), 0,
                               cells_[a] - 1);
  };
  const auto index = [&](int64_t i, int64_t j, int64_t k) {
    return static_cast<std::size_t>(i + cells_[0] * (j + cells_[1] * k));
  };
  for (int tries = 0; tries < 40 * o.max_grains && static_cast<int>(grains_.size()) < o.max_grains; ++tries) {
    Grain g;
    for (int a = 0; a < 3; ++a) g.centre[a] = o.lo[a] + (o.hi[a] - o.lo[a]) * next();
    const double r = o.radius_min + (o.radius_max - o.radius_min) * next();
    g.axes = {r, r * (0.65 + 0.35 * next()), r * (0.55 + 0.45 * next())};
    bool free = true;
    const int64_t ci[3] = {cell_of(g.centre, 0), cell_of(g.centre, 1), cell_of(g.centre, 2)};
    for (int64_t k = std::max<int64_t>(0, ci[2] - 1); free && k <= std::min(cells_[2] - 1, ci[2] + 1); ++k) {
      for (int64_t j = std::max<int64_t>(0, ci[1] - 1); free && j <= std::min(cells_[1] - 1, ci[1] + 1); ++j) {
        for (int64_t i = std::max<int64_t>(0, ci[0] - 1); free && i <= std::min(cells_[0] - 1, ci[0] + 1); ++i) {
          for (int other : cell_grains_[index(i, j, k)]) {
            const Grain& h = grains_[static_cast<std::size_t>(other)];
            double d2 = 0.0;
            for (int a = 0; a < 3; ++a) d2 += (g.centre[a] - h.centre[a]) * (g.centre[a] - h.centre[a]);
            const double least = 0.8 * (g.axes[0] + h.axes[0]);
            if (d2 < least * least) {
              free = false;
              break;
            }
          }
        }
      }
    }
    if (!free) continue;
    // A random rotation from a random unit quaternion.
    std::array<double, 4> q{};
    double norm = 0.0;
    for (double& c : q) {
      c = 2.0 * next() - 1.0;
      norm += c * c;
    }
    norm = std::sqrt(norm);
    for (double& c : q) c /= norm;
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    g.rotation = {1 - 2 * (y * y + z * z), 2 * (x * y + z * w),     2 * (x * z - y * w),
                  2 * (x * y - z * w),     1 - 2 * (x * x + z * z), 2 * (y * z + x * w),
                  2 * (x * z + y * w),     2 * (y * z - x * w),     1 - 2 * (x * x + y * y)};
    g.grey = next() < o.tire_share ? o.grey_tire : o.grey_sand;
    g.texture_seed = SplitMix(o.seed * 7919 + grains_.size());
    cell_grains_[index(ci[0], ci[1], ci[2])].push_back(static_cast<int>(grains_.size()));
    grains_.push_back(g);
  }
}

double EllipsoidSoil::operator()(double x, double y, double z) const {
  const EllipsoidSoilOptions& o = options_;
  double v = o.grey_air + o.air_texture * ValueNoise(x / 2.0, y / 2.0, z / 2.0, o.seed ^ 0x5eed);
  const std::array<double, 3> p = {x, y, z};
  int64_t ci[3];
  for (int a = 0; a < 3; ++a) ci[a] = static_cast<int64_t>(std::floor((p[a] - cell_origin_[a]) / cell_size_));
  const double reach = o.radius_max + 4.0 * o.edge_sigma;
  for (int64_t k = std::max<int64_t>(0, ci[2] - 1); k <= std::min(cells_[2] - 1, ci[2] + 1); ++k) {
    for (int64_t j = std::max<int64_t>(0, ci[1] - 1); j <= std::min(cells_[1] - 1, ci[1] + 1); ++j) {
      for (int64_t i = std::max<int64_t>(0, ci[0] - 1); i <= std::min(cells_[0] - 1, ci[0] + 1); ++i) {
        for (int index : cell_grains_[static_cast<std::size_t>(i + cells_[0] * (j + cells_[1] * k))]) {
          const Grain& g = grains_[static_cast<std::size_t>(index)];
          const double d[3] = {x - g.centre[0], y - g.centre[1], z - g.centre[2]};
          if (std::abs(d[0]) > reach || std::abs(d[1]) > reach || std::abs(d[2]) > reach) continue;
          double l[3];
          for (int a = 0; a < 3; ++a) {
            l[a] = g.rotation[3 * a] * d[0] + g.rotation[3 * a + 1] * d[1] + g.rotation[3 * a + 2] * d[2];
          }
          const double rho = std::sqrt(l[0] * l[0] / (g.axes[0] * g.axes[0]) + l[1] * l[1] / (g.axes[1] * g.axes[1]) +
                                       l[2] * l[2] / (g.axes[2] * g.axes[2]));
          const double inside = 0.5 * std::erfc((rho - 1.0) * g.axes[2] / (o.edge_sigma * std::sqrt(2.0)));
          if (inside < 1e-6) continue;
          const double s = o.texture_scale;
          const double texture = 16.0 * ValueNoise(l[0] / s + 10, l[1] / s + 20, l[2] / s + 30, g.texture_seed) +
                                 7.0 * ValueNoise(l[0] / (0.55 * s), l[1] / (0.55 * s), l[2] / (0.55 * s),
                                                  g.texture_seed + 1);
          v = v * (1.0 - inside) + (g.grey + texture) * inside;
        }
      }
    }
  }
  return v;
}

dic::Volume SampleScene(dic::Dims dims, const std::function<double(double, double, double)>& grey,
                        double noise_sigma, uint64_t noise_seed) {
  dic::Volume v(dims);
#pragma omp parallel for schedule(dynamic, 1)
  for (int64_t z = 0; z < dims.nz; ++z) {
    for (int64_t y = 0; y < dims.ny; ++y) {
      for (int64_t x = 0; x < dims.nx; ++x) {
        const auto counter = static_cast<uint64_t>(x + dims.nx * (y + dims.ny * z));
        const double noise = noise_sigma > 0.0 ? noise_sigma * Gaussian(noise_seed, counter) : 0.0;
        v(x, y, z) = static_cast<float>(grey(static_cast<double>(x), static_cast<double>(y), static_cast<double>(z)) + noise);
      }
    }
  }
  return v;
}

std::array<double, 3> ShearBoxWallsScene::RelativeTruth(double z) const {
  return {0.0, 0.0, z > options.plane_z ? options.dilation : 0.0};
}

ShearBoxWallsScene MakeShearBoxWalls(const ShearBoxWallsOptions& o) {
  EllipsoidSoilOptions soil_options;
  soil_options.lo = {o.cavity_x[0] - o.shear - 10, o.cavity_y[0] - 10, -10};
  soil_options.hi = {o.cavity_x[1] + 10, o.cavity_y[1] + 10, static_cast<double>(o.dims.nz) + 10};
  soil_options.seed = o.seed;
  const EllipsoidSoil soil(soil_options);
  const double plane = o.plane_z;
  // The share of the shear and the dilation a soil point at reference height z has taken.
  const auto across = [&](double z) { return std::clamp((z - (plane - 0.5 * o.band)) / o.band, 0.0, 1.0); };
  // Plates of one half in its own frame, with their grey (machining marks along z and x, bolts).
  const auto plates = [&](double x, double y, double z, int half, double* grey) {
    const double z0 = half == 0 ? -100.0 : plane + 0.5 * o.gap;
    const double z1 = half == 0 ? plane - 0.5 * o.gap : o.dims.nz + 100.0;
    const double s = 0.8;
    const double t = o.thickness;
    const double sides = SoftBox(x, o.cavity_x[0] - t, o.cavity_x[0], s) + SoftBox(x, o.cavity_x[1], o.cavity_x[1] + t, s);
    const double ends = SoftBox(y, o.cavity_y[0] - t, o.cavity_y[0], s) + SoftBox(y, o.cavity_y[1], o.cavity_y[1] + t, s);
    const double occupied =
        std::min(1.0, sides * SoftBox(y, o.cavity_y[0] - t, o.cavity_y[1] + t, s) +
                          ends * SoftBox(x, o.cavity_x[0] - t, o.cavity_x[1] + t, s)) *
        SoftBox(z, z0, z1, s);
    *grey = o.plate_grey + o.machining * (std::sin(6.283185307179586 * z / 9.0 + half) +
                                          std::sin(6.283185307179586 * x / 6.5)) +
            1.5 * ValueNoise(x / 3.0, y / 3.0, z / 3.0, o.seed + 11 + static_cast<uint64_t>(half));
    if (o.bolts) {
      // Two bolts through each side plate, their axes along x.
      const double heights[2] = {half == 0 ? 0.35 * plane : plane + 0.5 * (o.dims.nz - plane) - 8,
                                 half == 0 ? 0.7 * plane : plane + 0.5 * (o.dims.nz - plane) + 12};
      for (double bz : heights) {
        for (double by : {o.cavity_y[0] + 15.0, o.cavity_y[1] - 15.0}) {
          const double r = std::hypot(y - by, z - bz);
          const double bolt = 0.5 * std::erfc((r - 2.5) / (s * std::sqrt(2.0))) * std::min(1.0, sides);
          *grey = *grey * (1.0 - bolt) + 230.0 * bolt;
        }
      }
    }
    return occupied;
  };
  const auto grey_at = [&](double x, double y, double z, bool moved) {
    // The soil here: its reference position (the dilation solved by fixed point: it is small).
    double zr = z;
    double xr = x;
    if (moved) {
      for (int it = 0; it < 30; ++it) zr = z - o.dilation * across(zr);
      xr = x - o.shear * (1.0 - across(zr));
    }
    const double in_cavity = SoftBox(xr, o.cavity_x[0], o.cavity_x[1], 0.8) * SoftBox(y, o.cavity_y[0], o.cavity_y[1], 0.8);
    double v = soil_options.grey_air + (soil(xr, y, zr) - soil_options.grey_air) * in_cavity;
    if (o.walls) {
      for (int half = 0; half < 2; ++half) {
        double plate_grey = 0.0;
        const double occupied = plates(moved && half == 0 ? x - o.shear : x, y, z, half, &plate_grey);
        v = v * (1.0 - occupied) + plate_grey * occupied;
      }
    }
    return moved ? o.gain * v + o.offset : v;
  };
  ShearBoxWallsScene scene;
  scene.options = o;
  int64_t x0 = 0, y0 = 0;
  dic::Dims dims = o.dims;
  if (o.window) {
    x0 = (*o.window)[0];
    y0 = (*o.window)[2];
    dims = {(*o.window)[1] - x0, (*o.window)[3] - y0, o.dims.nz};
  }
  const auto dx = static_cast<double>(x0);
  const auto dy = static_cast<double>(y0);
  scene.reference = SampleScene(
      dims, [&](double x, double y, double z) { return grey_at(x + dx, y + dy, z, false); }, o.noise_sigma, o.seed * 2);
  scene.deformed = SampleScene(
      dims, [&](double x, double y, double z) { return grey_at(x + dx, y + dy, z, true); }, o.noise_sigma, o.seed * 2 + 1);
  return scene;
}

}  // namespace ctdic_test
