#include "dem/phantom.hpp"

#include "detail/blur.hpp"
#include "detail/random.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace dem {
namespace {

using detail::kPi;
constexpr int kWavesPerGrain = 6;
// A voxel's own integration over its cube, as a Gaussian of the same variance (1/12 per axis).
constexpr double kVoxelVariance = 1.0 / 12.0;

using detail::BlurredBall;
using detail::BlurredSlab;
using detail::NormalAt;
using detail::SplitMix64;
using detail::UniformAt;


struct Wave {
  std::array<double, 3> k;  // radians per voxel
  double phase;
  double amplitude;
  double blur_factor;  // exp(-|k|^2 sigma^2 / 2): the wave's gain through the Gaussian point spread
};

std::array<Wave, kWavesPerGrain> MakeTexture(uint64_t seed, double rms, double sigma) {
  std::array<Wave, kWavesPerGrain> waves{};
  const double amplitude = rms * std::sqrt(2.0 / kWavesPerGrain);
  for (int w = 0; w < kWavesPerGrain; ++w) {
    const uint64_t base = static_cast<uint64_t>(w) * 8;
    const double wavelength = 4.0 + 6.0 * UniformAt(seed, base);  // voxels
    const double cos_theta = 2.0 * UniformAt(seed, base + 1) - 1.0;
    const double azimuth = 2.0 * kPi * UniformAt(seed, base + 2);
    const double sin_theta = std::sqrt(std::max(0.0, 1.0 - cos_theta * cos_theta));
    const double k = 2.0 * kPi / wavelength;
    Wave& wave = waves[static_cast<std::size_t>(w)];
    wave.k = {k * sin_theta * std::cos(azimuth), k * sin_theta * std::sin(azimuth), k * cos_theta};
    wave.phase = 2.0 * kPi * UniformAt(seed, base + 3);
    wave.amplitude = amplitude;
    wave.blur_factor = std::exp(-0.5 * k * k * sigma * sigma);
  }
  return waves;
}

// Texture of the grain through the point spread function, at q (relative to the grain centre).
double Texture(const std::array<Wave, kWavesPerGrain>& waves, double qx, double qy, double qz) {
  double g = 0.0;
  for (const Wave& w : waves) {
    g += w.amplitude * w.blur_factor * std::cos(w.k[0] * qx + w.k[1] * qy + w.k[2] * qz + w.phase);
  }
  return g;
}

}  // namespace

std::array<double, 2> PhantomBox::CavityX(const dic::Dims& dims) const {
  return {-0.5 + margin + thickness, static_cast<double>(dims.nx) - 0.5 - margin - thickness};
}
std::array<double, 2> PhantomBox::CavityY(const dic::Dims& dims) const {
  return {-0.5 + margin + thickness, static_cast<double>(dims.ny) - 0.5 - margin - thickness};
}
double PhantomBox::PlaneZ(const dic::Dims& dims) const {
  return shear_plane_z >= 0.0 ? shear_plane_z : 0.5 * static_cast<double>(dims.nz - 1);
}

std::array<double, 9> RotationMatrix(const std::array<double, 3>& w) {
  const double theta = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  // R = I + a [w]x + b [w]x^2, with a = sin(t)/t and b = (1 - cos(t))/t^2 (series near zero).
  const double a = theta < 1e-6 ? 1.0 - theta * theta / 6.0 : std::sin(theta) / theta;
  const double b = theta < 1e-6 ? 0.5 - theta * theta / 24.0 : (1.0 - std::cos(theta)) / (theta * theta);
  const double k[9] = {0, -w[2], w[1], w[2], 0, -w[0], -w[1], w[0], 0};
  std::array<double, 9> r{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double k2 = 0.0;
      for (int m = 0; m < 3; ++m) k2 += k[3 * i + m] * k[3 * m + j];
      r[static_cast<std::size_t>(3 * i + j)] = (i == j ? 1.0 : 0.0) + a * k[3 * i + j] + b * k2;
    }
  }
  return r;
}

bool PhantomOptions::IsValid(std::string* why) const {
  const auto fail = [why](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (dims.nx <= 0 || dims.ny <= 0 || dims.nz <= 0) return fail("dimensions must be positive");
  if (!(radius_min > 0.5) || !(radius_max >= radius_min)) return fail("need 0.5 < radius_min <= radius_max");
  if (!(tire_chip_fraction >= 0.0 && tire_chip_fraction <= 1.0)) return fail("tire_chip_fraction must be in 0..1");
  if (!(blur_sigma >= 0.0) || !(noise_sigma >= 0.0)) return fail("blur and noise must be >= 0");
  if (max_grains < 0) return fail("max_grains must be >= 0");
  if (!(solid_fraction > 0.0 && solid_fraction <= 0.7)) return fail("solid_fraction must be in (0, 0.7]");
  if (box.enabled) {
    if (!(box.margin >= 0.0 && box.thickness > 0.0 && box.gap >= 0.0)) {
      return fail("box walls: margin and gap must be >= 0 and the thickness > 0");
    }
    const auto cx = box.CavityX(dims);
    const auto cy = box.CavityY(dims);
    if (cx[1] - cx[0] < 2.0 * radius_max || cy[1] - cy[0] < 2.0 * radius_max) {
      return fail("box walls: the cavity is narrower than the largest grain");
    }
    if (box.PlaneZ(dims) > static_cast<double>(dims.nz - 1)) return fail("box walls: the shear plane is outside the field of view");
  }
  return true;
}

std::vector<PhantomGrain> PlaceGrains(const PhantomOptions& o) {
  const uint64_t key = SplitMix64(o.seed);
  // Centres fill the field of view extended by the largest radius on every side, so that the packing
  // is as dense at the faces as inside (grains there are cut by the field of view).
  // With box walls, x and y span the cavity and are not periodic: centres are kept a radius from its faces.
  const double margin = o.radius_max;
  double lo_axis[3] = {-0.5 - margin, -0.5 - margin, -0.5 - margin};
  double box[3] = {static_cast<double>(o.dims.nx) + 2 * margin, static_cast<double>(o.dims.ny) + 2 * margin,
                   static_cast<double>(o.dims.nz) + 2 * margin};
  bool periodic[3] = {true, true, true};
  if (o.box.enabled) {
    const std::array<double, 2> cavity[2] = {o.box.CavityX(o.dims), o.box.CavityY(o.dims)};
    for (int a = 0; a < 2; ++a) {
      lo_axis[a] = cavity[a][0];
      box[a] = cavity[a][1] - cavity[a][0];
      periodic[a] = false;
    }
  }
  const double target = o.solid_fraction * box[0] * box[1] * box[2];
  std::vector<PhantomGrain> grains;
  double solid = 0.0;
  for (uint64_t i = 0; solid < target && static_cast<int>(grains.size()) < o.max_grains; ++i) {
    const uint64_t b = i * 8;
    PhantomGrain g;
    g.centre = {lo_axis[0] + UniformAt(key, b) * box[0], lo_axis[1] + UniformAt(key, b + 1) * box[1],
                lo_axis[2] + UniformAt(key, b + 2) * box[2]};
    g.radius = o.radius_min + (o.radius_max - o.radius_min) * UniformAt(key, b + 3);
    g.phase = UniformAt(key, b + 4) < o.tire_chip_fraction ? PhantomPhase::kTireChip : PhantomPhase::kSand;
    g.texture_seed = SplitMix64(key ^ (b + 5));
    solid += 4.0 / 3.0 * kPi * g.radius * g.radius * g.radius;
    grains.push_back(g);
  }

  // Collective rearrangement on a cell grid (cells of the largest diameter).
  const double cell = 2.0 * o.radius_max;
  int64_t cells[3];
  double cell_width[3];  // at least the largest contact distance, so contacts are in neighbouring cells
  for (int a = 0; a < 3; ++a) {
    cells[a] = std::max<int64_t>(1, static_cast<int64_t>(std::floor(box[a] / cell)));
    cell_width[a] = box[a] / static_cast<double>(cells[a]);
  }
  std::vector<std::vector<int>> grid(static_cast<std::size_t>(cells[0] * cells[1] * cells[2]));
  // The extended box is periodic, so the packing has no walls and is as dense everywhere.
  const auto cell_index = [&](const std::array<double, 3>& c, int a) {
    return std::clamp<int64_t>(static_cast<int64_t>((c[static_cast<std::size_t>(a)] - lo_axis[a]) / cell_width[a]),
                               0, cells[a] - 1);
  };
  const auto cell_of = [&](const std::array<double, 3>& c) {
    return cell_index(c, 0) + cells[0] * (cell_index(c, 1) + cells[1] * cell_index(c, 2));
  };
  // The distinct cells around c's cell (fewer than 27 when an axis has under 3 cells).
  const auto neighbour_cells = [&](const std::array<double, 3>& c) {
    std::vector<int64_t> out;
    for (int64_t dz = -1; dz <= 1; ++dz) {
      for (int64_t dy = -1; dy <= 1; ++dy) {
        for (int64_t dx = -1; dx <= 1; ++dx) {
          const int64_t x = (cell_index(c, 0) + dx + cells[0]) % cells[0];
          const int64_t y = (cell_index(c, 1) + dy + cells[1]) % cells[1];
          const int64_t z = (cell_index(c, 2) + dz + cells[2]) % cells[2];
          out.push_back(x + cells[0] * (y + cells[1] * z));
        }
      }
    }
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  };
  // Squared minimum-image distance from p to q, with the separation vector q - p in d.
  const auto separation = [&box, &periodic](const std::array<double, 3>& p, const std::array<double, 3>& q,
                                            double d[3]) {
    double dist2 = 0.0;
    for (int a = 0; a < 3; ++a) {
      d[a] = q[static_cast<std::size_t>(a)] - p[static_cast<std::size_t>(a)];
      if (periodic[a]) d[a] -= box[a] * std::round(d[a] / box[a]);
      dist2 += d[a] * d[a];
    }
    return dist2;
  };
  // Periodic axes wrap; the cavity's faces keep a grain's whole ball inside.
  const auto wrap = [&](PhantomGrain* g) {
    for (int a = 0; a < 3; ++a) {
      double& c = g->centre[static_cast<std::size_t>(a)];
      if (!periodic[a]) {
        c = std::clamp(c, lo_axis[a] + g->radius + 0.05, lo_axis[a] + box[a] - g->radius - 0.05);
        continue;
      }
      double v = std::fmod(c - lo_axis[a], box[a]);
      if (v < 0.0) v += box[a];
      c = lo_axis[a] + v;
    }
  };
  double scale = 0.6;
  constexpr int kSweeps = 1500;
  for (int sweep = 0; sweep < kSweeps; ++sweep) {
    scale = std::min(1.0, scale * 1.01);
    for (auto& c : grid) c.clear();
    for (std::size_t g = 0; g < grains.size(); ++g) {
      const auto& c = grains[g].centre;
      grid[static_cast<std::size_t>(cell_of(c))].push_back(static_cast<int>(g));
    }
    double worst = 0.0;
    for (std::size_t g = 0; g < grains.size(); ++g) {
      PhantomGrain& p = grains[g];
      for (int64_t c : neighbour_cells(p.centre)) {
            for (int other : grid[static_cast<std::size_t>(c)]) {
              if (other <= static_cast<int>(g)) continue;
              PhantomGrain& q = grains[static_cast<std::size_t>(other)];
              double d[3];
              const double dist2 = separation(p.centre, q.centre, d);
              const double dist = std::sqrt(dist2);
              // A small margin so that the final check (no overlap at all) keeps every grain.
              const double overlap = scale * (p.radius + q.radius) + 0.05 - dist;
              if (overlap <= 0.0) continue;
              worst = std::max(worst, overlap);
              const double push = 0.5 * overlap / std::max(dist, 1e-9);
              for (int a = 0; a < 3; ++a) {
                const double dx = dist > 1e-9 ? d[a] * push : (a == 0 ? 0.5 * overlap : 0.0);
                p.centre[static_cast<std::size_t>(a)] -= dx;
                q.centre[static_cast<std::size_t>(a)] += dx;
              }
            }
      }
    }
    for (PhantomGrain& p : grains) wrap(&p);
    if (scale >= 1.0 && worst < 0.04) break;
  }
  // Drop grains that still overlap another (first come, first kept), found through the cell grid.
  for (auto& c : grid) c.clear();
  std::vector<PhantomGrain> kept;
  for (const PhantomGrain& g : grains) {
    bool clear = true;
    for (int64_t c : neighbour_cells(g.centre)) {
      for (int other : grid[static_cast<std::size_t>(c)]) {
        const PhantomGrain& h = kept[static_cast<std::size_t>(other)];
        double d[3];
        if (separation(g.centre, h.centre, d) < (g.radius + h.radius) * (g.radius + h.radius)) clear = false;
      }
    }
    if (!clear) continue;
    grid[static_cast<std::size_t>(cell_of(g.centre))].push_back(static_cast<int>(kept.size()));
    kept.push_back(g);
  }
  // Grains that do not reach into the field of view are not needed.
  const double n[3] = {static_cast<double>(o.dims.nx), static_cast<double>(o.dims.ny), static_cast<double>(o.dims.nz)};
  kept.erase(std::remove_if(kept.begin(), kept.end(),
                            [&n](const PhantomGrain& g) {
                              for (int a = 0; a < 3; ++a) {
                                const double c = g.centre[static_cast<std::size_t>(a)];
                                if (c + g.radius < -0.5 || c - g.radius > n[a] - 0.5) return true;
                              }
                              return false;
                            }),
             kept.end());
  return kept;
}

dic::Volume RenderPhantom(const std::vector<PhantomGrain>& grains, const PhantomOptions& o, const GrainMotion& motion,
                          uint64_t noise_stream, const std::array<double, 9>& grain_gradient) {
  PhantomScene scene;
  scene.displacement = motion;
  scene.grain_gradient = grain_gradient;
  return RenderPhantom(grains, o, scene, noise_stream);
}

dic::Volume RenderPhantom(const std::vector<PhantomGrain>& grains, const PhantomOptions& o, const PhantomScene& scene,
                          uint64_t noise_stream) {
  // Inverse of F = I + grad u: maps a position relative to the moved centre back to the grain's frame.
  std::array<double, 9> inv{};
  {
    const auto& g = scene.grain_gradient;
    const double f[9] = {1 + g[0], g[1], g[2], g[3], 1 + g[4], g[5], g[6], g[7], 1 + g[8]};
    const double det = f[0] * (f[4] * f[8] - f[5] * f[7]) - f[1] * (f[3] * f[8] - f[5] * f[6]) +
                       f[2] * (f[3] * f[7] - f[4] * f[6]);
    inv = {(f[4] * f[8] - f[5] * f[7]) / det, (f[2] * f[7] - f[1] * f[8]) / det, (f[1] * f[5] - f[2] * f[4]) / det,
           (f[5] * f[6] - f[3] * f[8]) / det, (f[0] * f[8] - f[2] * f[6]) / det, (f[2] * f[3] - f[0] * f[5]) / det,
           (f[3] * f[7] - f[4] * f[6]) / det, (f[1] * f[6] - f[0] * f[7]) / det, (f[0] * f[4] - f[1] * f[3]) / det};
  }
  double stretch = 1.0;  // bound on how much F lengthens a vector
  for (double g : scene.grain_gradient) stretch += std::abs(g);
  struct Placed {
    std::array<double, 3> centre;
    std::array<double, 9> to_grain;  // world offset from the moved centre -> the grain's own frame
    double radius;
    double mean;
    std::array<Wave, kWavesPerGrain> waves;
  };
  // The whole point spread: the optics' Gaussian and the voxel's own integration.
  const double sigma = std::sqrt(o.blur_sigma * o.blur_sigma + kVoxelVariance);
  std::vector<Placed> placed;
  placed.reserve(grains.size());
  for (const PhantomGrain& g : grains) {
    Placed p;
    p.centre = g.centre;
    if (scene.displacement) {
      const std::array<double, 3> u = scene.displacement(g.centre);
      for (int a = 0; a < 3; ++a) p.centre[static_cast<std::size_t>(a)] += u[static_cast<std::size_t>(a)];
    }
    // Grain frame = R^T F^-1 (offset): undo the grain's rotation after the homogeneous deformation.
    const std::array<double, 9> r = scene.rotation ? RotationMatrix(scene.rotation(g.centre))
                                                   : std::array<double, 9>{1, 0, 0, 0, 1, 0, 0, 0, 1};
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        double v = 0.0;
        for (int m = 0; m < 3; ++m) v += r[static_cast<std::size_t>(3 * m + i)] * inv[static_cast<std::size_t>(3 * m + j)];
        p.to_grain[static_cast<std::size_t>(3 * i + j)] = v;
      }
    }
    p.radius = g.radius;
    p.mean = g.phase == PhantomPhase::kSand ? o.grey_sand : o.grey_tire_chip;
    p.waves = MakeTexture(g.texture_seed, o.texture_amplitude, sigma);
    placed.push_back(p);
  }

  dic::Volume volume(o.dims);
  dic::Volume covered(o.dims);  // fraction of each voxel inside some grain
  const int64_t nx = o.dims.nx;
  const int64_t ny = o.dims.ny;
  const int64_t nz = o.dims.nz;
#pragma omp parallel for schedule(dynamic, 1)
  for (int64_t z = 0; z < nz; ++z) {
    for (const Placed& g : placed) {
      const double reach = g.radius * stretch + 5.0 * sigma;
      if (std::abs(static_cast<double>(z) - g.centre[2]) > reach) continue;
      const int64_t y0 = std::max<int64_t>(0, static_cast<int64_t>(std::floor(g.centre[1] - reach)));
      const int64_t y1 = std::min<int64_t>(ny - 1, static_cast<int64_t>(std::ceil(g.centre[1] + reach)));
      const int64_t x0 = std::max<int64_t>(0, static_cast<int64_t>(std::floor(g.centre[0] - reach)));
      const int64_t x1 = std::min<int64_t>(nx - 1, static_cast<int64_t>(std::ceil(g.centre[0] + reach)));
      const double qz = static_cast<double>(z) - g.centre[2];
      for (int64_t y = y0; y <= y1; ++y) {
        const double qy = static_cast<double>(y) - g.centre[1];
        for (int64_t x = x0; x <= x1; ++x) {
          const double px = static_cast<double>(x) - g.centre[0];
          if (px * px + qy * qy + qz * qz >= reach * reach) continue;
          // Position in the grain's own (undeformed, unrotated) frame.
          const auto& m = g.to_grain;
          const double qx = m[0] * px + m[1] * qy + m[2] * qz;
          const double ry = m[3] * px + m[4] * qy + m[5] * qz;
          const double rz = m[6] * px + m[7] * qy + m[8] * qz;
          const double d = std::sqrt(qx * qx + ry * ry + rz * rz);
          // The grain's share of the voxel through the point spread function: exact for the grain's
          // outline, a smooth function of the voxel's position relative to the grain.
          const double fraction = BlurredBall(g.radius, sigma, d);
          const double grey = g.mean + Texture(g.waves, qx, ry, rz);
          volume(x, y, z) += static_cast<float>(grey * fraction);
          covered(x, y, z) += static_cast<float>(fraction);
        }
      }
    }
  }
  if (o.box.enabled) {
    // Each half's walls, in the half's own frame: a frame in x and y (the outer box minus the cavity),
    // from the far end of the field of view to the gap at the shear plane.
    const auto cx = o.box.CavityX(o.dims);
    const auto cy = o.box.CavityY(o.dims);
    const double t = o.box.thickness;
    const double plane = o.box.PlaneZ(o.dims);
    const double far = 1e6;  // walls run beyond the field of view
    struct Half {
      std::array<double, 9> rt;  // R^T
      const PhantomRigid* motion;
      double z0;
      double z1;
    };
    Half halves[2] = {{{}, &scene.lower_box, -far, plane - 0.5 * o.box.gap},
                      {{}, &scene.upper_box, plane + 0.5 * o.box.gap, far}};
    for (Half& h : halves) {
      const auto r = RotationMatrix(h.motion->rotation);
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) h.rt[static_cast<std::size_t>(3 * i + j)] = r[static_cast<std::size_t>(3 * j + i)];
      }
    }
    const double reach = 5.0 * sigma;
#pragma omp parallel for schedule(static)
    for (int64_t z = 0; z < nz; ++z) {
      for (int64_t y = 0; y < ny; ++y) {
        for (int64_t x = 0; x < nx; ++x) {
          double wall = 0.0;
          for (const Half& h : halves) {
            // The voxel in the half's reference frame: c + R^T (p - c - t).
            const auto& m = *h.motion;
            const double d[3] = {static_cast<double>(x) - m.centre[0] - m.translation[0],
                                 static_cast<double>(y) - m.centre[1] - m.translation[1],
                                 static_cast<double>(z) - m.centre[2] - m.translation[2]};
            const double bx = m.centre[0] + h.rt[0] * d[0] + h.rt[1] * d[1] + h.rt[2] * d[2];
            const double by = m.centre[1] + h.rt[3] * d[0] + h.rt[4] * d[1] + h.rt[5] * d[2];
            const double bz = m.centre[2] + h.rt[6] * d[0] + h.rt[7] * d[1] + h.rt[8] * d[2];
            if (bz < h.z0 - reach || bz > h.z1 + reach) continue;
            const bool deep_inside = bx > cx[0] + reach && bx < cx[1] - reach && by > cy[0] + reach && by < cy[1] - reach;
            const bool far_outside =
                bx < cx[0] - t - reach || bx > cx[1] + t + reach || by < cy[0] - t - reach || by > cy[1] + t + reach;
            if (deep_inside || far_outside) continue;
            const double sz = BlurredSlab(h.z0, h.z1, sigma, bz);
            const double outer =
                BlurredSlab(cx[0] - t, cx[1] + t, sigma, bx) * BlurredSlab(cy[0] - t, cy[1] + t, sigma, by);
            const double cavity = BlurredSlab(cx[0], cx[1], sigma, bx) * BlurredSlab(cy[0], cy[1], sigma, by);
            wall += sz * (outer - cavity);
          }
          if (wall <= 0.0) continue;
          volume(x, y, z) += static_cast<float>(o.box.grey * wall);
          covered(x, y, z) += static_cast<float>(wall);
        }
      }
    }
  }
  const int64_t count = volume.voxel_count();
  float* v = volume.data();
  const float* f = covered.data();
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < count; ++i) {
    v[i] += static_cast<float>(o.grey_air * std::max(0.0, 1.0 - f[i]));
  }
  covered = dic::Volume();
  const uint64_t noise_key = SplitMix64(o.seed ^ SplitMix64(0x6e6f697365ull + noise_stream));
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < count; ++i) {
    double value = v[i];
    if (o.noise_sigma > 0.0) {
      value += o.noise_sigma * NormalAt(noise_key, static_cast<uint64_t>(i));
    }
    v[i] = static_cast<float>(std::clamp(value, 0.0, 255.0));
  }
  volume.source_type = dic::SampleType::kUInt8;
  return volume;
}

}  // namespace dem
