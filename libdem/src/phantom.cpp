#include "dem/phantom.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace dem {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kWavesPerGrain = 6;
constexpr int kSupersample = 4;                 // per axis, for voxels cut by a grain surface
constexpr double kHalfDiagonal = 0.8660254038;  // half the diagonal of a unit voxel

uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// Uniform in [0, 1) from the counter `i` of stream `key`.
double Uniform(uint64_t key, uint64_t i) {
  return static_cast<double>(SplitMix64(key ^ SplitMix64(i)) >> 11) * (1.0 / 9007199254740992.0);
}

struct Wave {
  std::array<double, 3> k;  // radians per voxel
  double phase;
  double amplitude;
  double box_factor;  // prod_i sinc(k_i / 2): the wave's mean over a unit cube relative to its centre value
};

double Sinc(double x) { return std::abs(x) < 1e-8 ? 1.0 : std::sin(x) / x; }

std::array<Wave, kWavesPerGrain> MakeTexture(uint64_t seed, double rms) {
  std::array<Wave, kWavesPerGrain> waves{};
  const double amplitude = rms * std::sqrt(2.0 / kWavesPerGrain);
  for (int w = 0; w < kWavesPerGrain; ++w) {
    const uint64_t base = static_cast<uint64_t>(w) * 8;
    const double wavelength = 4.0 + 6.0 * Uniform(seed, base);  // voxels
    const double cos_theta = 2.0 * Uniform(seed, base + 1) - 1.0;
    const double azimuth = 2.0 * kPi * Uniform(seed, base + 2);
    const double sin_theta = std::sqrt(std::max(0.0, 1.0 - cos_theta * cos_theta));
    const double k = 2.0 * kPi / wavelength;
    Wave& wave = waves[static_cast<std::size_t>(w)];
    wave.k = {k * sin_theta * std::cos(azimuth), k * sin_theta * std::sin(azimuth), k * cos_theta};
    wave.phase = 2.0 * kPi * Uniform(seed, base + 3);
    wave.amplitude = amplitude;
    wave.box_factor = Sinc(wave.k[0] / 2) * Sinc(wave.k[1] / 2) * Sinc(wave.k[2] / 2);
  }
  return waves;
}

// Grey level of the grain at q (relative to its centre); `box` gives the voxel-cube average.
double Texture(const std::array<Wave, kWavesPerGrain>& waves, double qx, double qy, double qz, bool box) {
  double g = 0.0;
  for (const Wave& w : waves) {
    const double c = std::cos(w.k[0] * qx + w.k[1] * qy + w.k[2] * qz + w.phase);
    g += w.amplitude * (box ? w.box_factor * c : c);
  }
  return g;
}

void GaussianBlurAxis(dic::Volume* volume, int axis, double sigma) {
  const int radius = static_cast<int>(std::ceil(3.0 * sigma));
  std::vector<double> kernel(static_cast<std::size_t>(2 * radius + 1));
  double sum = 0.0;
  for (int i = -radius; i <= radius; ++i) {
    kernel[static_cast<std::size_t>(i + radius)] = std::exp(-0.5 * i * i / (sigma * sigma));
    sum += kernel[static_cast<std::size_t>(i + radius)];
  }
  for (double& k : kernel) k /= sum;

  const int64_t n[3] = {volume->nx(), volume->ny(), volume->nz()};
  const int64_t stride[3] = {1, n[0], n[0] * n[1]};
  const int a1 = axis == 0 ? 1 : 0;
  const int a2 = axis == 2 ? 1 : 2;
  const int64_t len = n[axis];
  float* data = volume->data();
#pragma omp parallel
  {
    std::vector<float> line(static_cast<std::size_t>(len));
#pragma omp for schedule(static)
    for (int64_t j2 = 0; j2 < n[a2]; ++j2) {
      for (int64_t j1 = 0; j1 < n[a1]; ++j1) {
        float* start = data + j1 * stride[a1] + j2 * stride[a2];
        for (int64_t i = 0; i < len; ++i) line[static_cast<std::size_t>(i)] = start[i * stride[axis]];
        for (int64_t i = 0; i < len; ++i) {
          double acc = 0.0;
          for (int t = -radius; t <= radius; ++t) {
            const int64_t s = std::clamp<int64_t>(i + t, 0, len - 1);
            acc += kernel[static_cast<std::size_t>(t + radius)] * line[static_cast<std::size_t>(s)];
          }
          start[i * stride[axis]] = static_cast<float>(acc);
        }
      }
    }
  }
}

}  // namespace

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
  return true;
}

std::vector<PhantomGrain> PlaceGrains(const PhantomOptions& o) {
  std::vector<PhantomGrain> grains;
  const double cell = 2.0 * o.radius_max;
  const int64_t cx = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(o.dims.nx / cell)));
  const int64_t cy = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(o.dims.ny / cell)));
  const int64_t cz = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(o.dims.nz / cell)));
  std::vector<std::vector<int>> cells(static_cast<std::size_t>(cx * cy * cz));
  const auto cell_of = [&](double v, int64_t count) {
    return std::clamp<int64_t>(static_cast<int64_t>(v / cell), 0, count - 1);
  };
  const uint64_t key = SplitMix64(o.seed);
  constexpr int kMaxFailures = 3000;
  int failures = 0;
  for (uint64_t attempt = 0; failures < kMaxFailures && static_cast<int>(grains.size()) < o.max_grains; ++attempt) {
    const uint64_t b = attempt * 8;
    PhantomGrain g;
    g.centre = {Uniform(key, b) * o.dims.nx - 0.5, Uniform(key, b + 1) * o.dims.ny - 0.5,
                Uniform(key, b + 2) * o.dims.nz - 0.5};
    g.radius = o.radius_min + (o.radius_max - o.radius_min) * Uniform(key, b + 3);
    const int64_t ix = cell_of(g.centre[0], cx);
    const int64_t iy = cell_of(g.centre[1], cy);
    const int64_t iz = cell_of(g.centre[2], cz);
    bool overlaps = false;
    for (int64_t z = std::max<int64_t>(0, iz - 1); z <= std::min(cz - 1, iz + 1) && !overlaps; ++z) {
      for (int64_t y = std::max<int64_t>(0, iy - 1); y <= std::min(cy - 1, iy + 1) && !overlaps; ++y) {
        for (int64_t x = std::max<int64_t>(0, ix - 1); x <= std::min(cx - 1, ix + 1) && !overlaps; ++x) {
          for (int other : cells[static_cast<std::size_t>(x + cx * (y + cy * z))]) {
            const PhantomGrain& h = grains[static_cast<std::size_t>(other)];
            const double dx = g.centre[0] - h.centre[0];
            const double dy = g.centre[1] - h.centre[1];
            const double dz = g.centre[2] - h.centre[2];
            // A gap of one voxel keeps grains apart after blur, as pores separate real grains.
            const double min_distance = g.radius + h.radius + 1.0;
            if (dx * dx + dy * dy + dz * dz < min_distance * min_distance) {
              overlaps = true;
              break;
            }
          }
        }
      }
    }
    if (overlaps) {
      ++failures;
      continue;
    }
    failures = 0;
    g.phase = Uniform(key, b + 4) < o.tire_chip_fraction ? PhantomPhase::kTireChip : PhantomPhase::kSand;
    g.texture_seed = SplitMix64(key ^ (b + 5));
    cells[static_cast<std::size_t>(ix + cx * (iy + cy * iz))].push_back(static_cast<int>(grains.size()));
    grains.push_back(g);
  }
  return grains;
}

dic::Volume RenderPhantom(const std::vector<PhantomGrain>& grains, const PhantomOptions& o, const GrainMotion& motion,
                          uint64_t noise_stream) {
  struct Placed {
    std::array<double, 3> centre;
    double radius;
    double mean;
    std::array<Wave, kWavesPerGrain> waves;
  };
  std::vector<Placed> placed;
  placed.reserve(grains.size());
  for (const PhantomGrain& g : grains) {
    Placed p;
    p.centre = g.centre;
    if (motion) {
      const std::array<double, 3> u = motion(g.centre);
      for (int a = 0; a < 3; ++a) p.centre[static_cast<std::size_t>(a)] += u[static_cast<std::size_t>(a)];
    }
    p.radius = g.radius;
    p.mean = g.phase == PhantomPhase::kSand ? o.grey_sand : o.grey_tire_chip;
    p.waves = MakeTexture(g.texture_seed, o.texture_amplitude);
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
      const double reach = g.radius + kHalfDiagonal;
      if (std::abs(static_cast<double>(z) - g.centre[2]) > reach) continue;
      const int64_t y0 = std::max<int64_t>(0, static_cast<int64_t>(std::floor(g.centre[1] - reach)));
      const int64_t y1 = std::min<int64_t>(ny - 1, static_cast<int64_t>(std::ceil(g.centre[1] + reach)));
      const int64_t x0 = std::max<int64_t>(0, static_cast<int64_t>(std::floor(g.centre[0] - reach)));
      const int64_t x1 = std::min<int64_t>(nx - 1, static_cast<int64_t>(std::ceil(g.centre[0] + reach)));
      const double qz = static_cast<double>(z) - g.centre[2];
      for (int64_t y = y0; y <= y1; ++y) {
        const double qy = static_cast<double>(y) - g.centre[1];
        for (int64_t x = x0; x <= x1; ++x) {
          const double qx = static_cast<double>(x) - g.centre[0];
          const double d = std::sqrt(qx * qx + qy * qy + qz * qz);
          if (d >= g.radius + kHalfDiagonal) continue;
          double grey = 0.0;
          double fraction = 1.0;
          if (d <= g.radius - kHalfDiagonal) {
            grey = g.mean + Texture(g.waves, qx, qy, qz, true);
          } else {
            int inside = 0;
            double sum = 0.0;
            for (int k = 0; k < kSupersample; ++k) {
              const double sz = qz + (k + 0.5) / kSupersample - 0.5;
              for (int j = 0; j < kSupersample; ++j) {
                const double sy = qy + (j + 0.5) / kSupersample - 0.5;
                for (int i = 0; i < kSupersample; ++i) {
                  const double sx = qx + (i + 0.5) / kSupersample - 0.5;
                  if (sx * sx + sy * sy + sz * sz >= g.radius * g.radius) continue;
                  ++inside;
                  sum += g.mean + Texture(g.waves, sx, sy, sz, false);
                }
              }
            }
            if (inside == 0) continue;
            fraction = static_cast<double>(inside) / (kSupersample * kSupersample * kSupersample);
            grey = sum / inside;
          }
          volume(x, y, z) += static_cast<float>(grey * fraction);
          covered(x, y, z) += static_cast<float>(fraction);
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

  if (o.blur_sigma > 0.0) {
    for (int axis = 0; axis < 3; ++axis) GaussianBlurAxis(&volume, axis, o.blur_sigma);
  }
  const uint64_t noise_key = SplitMix64(o.seed ^ SplitMix64(0x6e6f697365ull + noise_stream));
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < count; ++i) {
    double value = v[i];
    if (o.noise_sigma > 0.0) {
      // Box-Muller from two counter-based uniforms.
      const double u1 = std::max(Uniform(noise_key, 2 * static_cast<uint64_t>(i)), 1e-300);
      const double u2 = Uniform(noise_key, 2 * static_cast<uint64_t>(i) + 1);
      value += o.noise_sigma * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
    }
    v[i] = static_cast<float>(std::clamp(value, 0.0, 255.0));
  }
  volume.source_type = dic::SampleType::kUInt8;
  return volume;
}

}  // namespace dem
