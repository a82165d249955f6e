// Synthetic CT of DEM states: a clump's volume and centroid from grey levels, rigid motion measured by the
// DVC, ground truth, walls, the platen's tilt measured from a scan, determinism, the imaging file.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "clump_packing.hpp"
#include "dem/clump.hpp"
#include "dem/config.hpp"
#include "dem/ground_truth.hpp"
#include "dem/observables.hpp"
#include "dem/phantom.hpp"
#include "dem/render.hpp"
#include "dic/correlation.hpp"
#include "test_support.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;

dem::Quat AxisAngle(dem::Vec3 axis, double angle) {
  const double n = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
  const double s = std::sin(0.5 * angle) / n;
  return {std::cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s};
}

dem::ImagingModel Plain() {
  dem::ImagingModel m;
  m.voxel_mm = {0.1, 0.1, 0.1};
  m.texture_rms = 0.0;
  m.noise = dem::NoiseKind::kNone;
  m.bits = 16;
  return m;
}

dem::FieldOfView Fov(dic::Dims dims, std::array<double, 3> voxel, std::array<double, 3> origin) {
  dem::FieldOfView f;
  f.dims = dims;
  f.voxel_mm = voxel;
  f.origin_mm = origin;
  return f;
}

// Solid volume (mm^3) and centroid (mm) from the grey levels of a scan of one material in air.
void Moments(const dic::Volume& v, const dem::FieldOfView& fov, double air, double solid, double* volume,
             std::array<double, 3>* centroid) {
  double sum = 0.0;
  std::array<double, 3> first{};
  for (int64_t z = 0; z < v.nz(); ++z) {
    for (int64_t y = 0; y < v.ny(); ++y) {
      for (int64_t x = 0; x < v.nx(); ++x) {
        const double f = (v(x, y, z) - air) / (solid - air);
        const auto p = fov.ToMm({static_cast<double>(x), static_cast<double>(y), static_cast<double>(z)});
        sum += f;
        for (int a = 0; a < 3; ++a) first[static_cast<std::size_t>(a)] += f * p[static_cast<std::size_t>(a)];
      }
    }
  }
  const double cell = fov.voxel_mm[0] * fov.voxel_mm[1] * fov.voxel_mm[2];
  *volume = sum * cell;
  for (int a = 0; a < 3; ++a) (*centroid)[static_cast<std::size_t>(a)] = first[static_cast<std::size_t>(a)] / sum;
}

TEST(Render, OneClumpHasItsExactVolumeAndCentroid) {
  // A clump of two spheres (R = 0.9 mm, L/2R = 0.7) at a sub-voxel position, turned off every axis, on
  // anisotropic voxels (slice pitch 0.09 mm): volume and centroid from the grey levels.
  dem::ScanState scan;
  dem::ParticleState p;
  p.clump = 3;
  p.material = 0;
  p.radius_mm = 0.9;
  p.half_length_mm = 0.63;
  p.position_mm = {2.013, 1.987, 2.041};
  p.orientation = AxisAngle({0.3, -0.5, 0.8}, 0.9);
  scan.particles = {p};
  dem::ImagingModel m = Plain();
  m.voxel_mm = {0.1, 0.1, 0.09};
  const dem::FieldOfView fov = Fov({41, 41, 46}, m.voxel_mm, {0.0, 0.0, 0.0});
  const dic::Volume v = dem::RenderScan(scan, m, fov, 0);
  double volume = 0.0;
  std::array<double, 3> centroid{};
  Moments(v, fov, m.grey_air * 65535, m.grey_sand * 65535, &volume, &centroid);
  const double exact = dem::ClumpMassProperties(0.9e-3, 0.63e-3, 1000.0).volume * 1e9;  // mm^3
  EXPECT_NEAR(volume / exact, 1.0, 5e-4) << volume << " vs " << exact;
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(centroid[static_cast<std::size_t>(a)], p.position_mm[static_cast<std::size_t>(a)], 0.001)
        << "axis " << a;  // 1 % of a voxel
  }
  // The sum of the two balls would overcount the lens they share by 10 % of the volume: f1 + f2 - f1 f2 does not.
  const double balls = 2 * 4.0 / 3.0 * kPi * 0.9 * 0.9 * 0.9;
  EXPECT_LT(exact, 0.95 * balls);
}

TEST(Render, AlongTheClumpAxisTheProfileIsTheBlurredEdge) {
  // Far from the neck the grey level is the exact blurred ball: half-way at the surface.
  dem::ScanState scan;
  dem::ParticleState p;
  p.radius_mm = 1.0;
  p.half_length_mm = 0.5;
  p.position_mm = {2.0, 2.0, 2.0};
  p.orientation = {1, 0, 0, 0};
  scan.particles = {p};
  const dem::ImagingModel m = Plain();
  const dem::FieldOfView fov = Fov({41, 41, 41}, m.voxel_mm, {0.0, 0.0, 0.0});
  const dic::Volume v = dem::RenderScan(scan, m, fov, 0);
  // The far end of the clump along +x: 2.0 + 0.5 + 1.0 = 3.5 mm, voxel 35. A curved surface blurs to
  // a little under half: 1/2 - s / (r sqrt(2 pi)) (1 - exp(-2 r^2 / s^2)) for the point spread s.
  const double s = std::sqrt(m.blur_mm * m.blur_mm + 0.1 * 0.1 / 12.0);
  const double share = 0.5 * std::erf(2.0 / (s * std::sqrt(2.0))) -
                       s / std::sqrt(2.0 * kPi) * (1.0 - std::exp(-2.0 / (s * s)));
  EXPECT_LT(share, 0.48);
  const double edge = (m.grey_air + share * (m.grey_sand - m.grey_air)) * 65535;
  EXPECT_NEAR(v(35, 20, 20), edge, 2.0);
  EXPECT_NEAR(v(20, 20, 20), m.grey_sand * 65535, 1.0);
  EXPECT_NEAR(v(39, 20, 20), m.grey_air * 65535, 0.01 * 65535);
}

// A loose packing of textured clumps filling a 72^3-voxel field of view.
dem::ScanState Packing(uint64_t seed) { return ctdic_test::ClumpPacking({72, 72, 72}, seed); }

TEST(Render, RigidTranslationCorrelatesWithinTwoHundredthsOfAVoxel) {
  const dem::ScanState reference = Packing(11);
  ASSERT_GT(reference.particles.size(), 60u);
  dem::ScanState moved = reference;
  const std::array<double, 3> t_voxels = {0.37, -0.62, 0.21};
  for (auto& p : moved.particles) {
    for (int a = 0; a < 3; ++a) p.position_mm[static_cast<std::size_t>(a)] += 0.1 * t_voxels[static_cast<std::size_t>(a)];
  }
  dem::ImagingModel m;
  m.voxel_mm = {0.1, 0.1, 0.1};
  const dem::FieldOfView fov = Fov({72, 72, 72}, m.voxel_mm, {0.0, 0.0, 0.0});
  const dic::Volume a = dem::RenderScan(reference, m, fov, 0);
  const dic::Volume b = dem::RenderScan(moved, m, fov, 1);
  dic::CorrelationOptions options;
  options.step = 8;
  const dic::DisplacementField field = dic::Correlate(a, b, options);
  std::vector<double> errors[3];
  for (const auto& p : field.points) {
    if (p.status != dic::PointStatus::kConverged) continue;
    for (int k = 0; k < 3; ++k) errors[k].push_back(p.displacement[static_cast<std::size_t>(k)] - t_voxels[static_cast<std::size_t>(k)]);
  }
  ASSERT_GT(errors[0].size(), 100u);
  for (int k = 0; k < 3; ++k) {
    double mean = 0.0;
    for (double e : errors[k]) mean += e;
    mean /= static_cast<double>(errors[k].size());
    std::vector<double> abs_errors;
    for (double e : errors[k]) abs_errors.push_back(std::abs(e));
    std::nth_element(abs_errors.begin(), abs_errors.begin() + static_cast<std::ptrdiff_t>(abs_errors.size() / 2), abs_errors.end());
    EXPECT_LT(std::abs(mean), 0.02) << "axis " << k;
    EXPECT_LT(abs_errors[abs_errors.size() / 2], 0.02) << "axis " << k;
  }
}

TEST(Render, TextureTurnsWithTheClump) {
  // A single clump turned about its own centre: rendered directly, and the truth's rotation predicts
  // where each texture feature goes (ground truth of a rotation is exact inside the clump).
  dem::ParticleState p;
  p.clump = 1;
  p.radius_mm = 1.2;
  p.half_length_mm = 0.0;
  p.position_mm = {2.0, 2.0, 2.0};
  p.orientation = {1, 0, 0, 0};
  dem::ParticleState q = p;
  q.orientation = AxisAngle({0, 0, 1}, 0.5);
  dem::ScanState s0, s1;
  s0.particles = {p};
  s1.particles = {q};
  dem::ImagingModel m = Plain();
  m.texture_rms = 0.1;
  const dem::FieldOfView fov = Fov({41, 41, 41}, m.voxel_mm, {0.0, 0.0, 0.0});
  const dic::Volume a = dem::RenderScan(s0, m, fov, 0);
  const dic::Volume b = dem::RenderScan(s1, m, fov, 0);
  const dem::GroundTruth truth(s0.particles, s1.particles);
  double worst = 0.0, contrast = 0.0;
  for (int64_t z = 14; z <= 26; z += 3) {
    for (int64_t y = 14; y <= 26; y += 3) {
      for (int64_t x = 14; x <= 26; x += 3) {
        const dem::Vec3 mm = {0.1 * x, 0.1 * y, 0.1 * z};
        const dem::Vec3 u = truth.Displacement(mm);
        // The moved point, sampled in b by trilinear interpolation.
        const double fx = x + u[0] / 0.1, fy = y + u[1] / 0.1, fz = z + u[2] / 0.1;
        const auto x0 = static_cast<int64_t>(std::floor(fx)), y0 = static_cast<int64_t>(std::floor(fy)),
                   z0 = static_cast<int64_t>(std::floor(fz));
        const double tx = fx - x0, ty = fy - y0, tz = fz - z0;
        double value = 0.0;
        for (int c = 0; c < 8; ++c) {
          const double w = ((c & 1) ? tx : 1 - tx) * ((c & 2) ? ty : 1 - ty) * ((c & 4) ? tz : 1 - tz);
          value += w * b(x0 + (c & 1), y0 + ((c >> 1) & 1), z0 + ((c >> 2) & 1));
        }
        worst = std::max(worst, std::abs(value - a(x, y, z)));
        contrast = std::max(contrast, std::abs(a(x, y, z) - m.grey_sand * 65535));
      }
    }
  }
  EXPECT_GT(contrast, 0.1 * 65535);      // there is texture
  EXPECT_LT(worst, 0.25 * contrast);     // and it moved where the rotation says (trilinear sampling error only)
}

TEST(Render, GroundTruthIsTheClumpsRigidMotion) {
  dem::ParticleState p;
  p.clump = 4;
  p.radius_mm = 1.0;
  p.half_length_mm = 0.6;
  p.position_mm = {1.0, 2.0, 3.0};
  p.orientation = AxisAngle({1, 0, 0}, 0.2);
  dem::ParticleState q = p;
  q.position_mm = {1.3, 2.1, 2.9};
  q.orientation = AxisAngle({0, 1, 0}, 0.4);
  const dem::GroundTruth truth({p}, {q});
  // The tip of the clump's body x axis goes where the turned body puts it.
  const dem::Vec3 tip_body = {1.4, 0.0, 0.0};
  const dem::Vec3 before = dem::Rotate(p.orientation, tip_body);
  const dem::Vec3 after = dem::Rotate(q.orientation, tip_body);
  const dem::Vec3 at = {p.position_mm[0] + before[0], p.position_mm[1] + before[1], p.position_mm[2] + before[2]};
  ASSERT_EQ(truth.ClumpAt(at), 0);
  const dem::Vec3 u = truth.Displacement(at);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(u[static_cast<std::size_t>(a)],
                q.position_mm[static_cast<std::size_t>(a)] + after[static_cast<std::size_t>(a)] - at[static_cast<std::size_t>(a)],
                1e-12);
  }
  // A pore next to the clump: interpolated, close to the clump's motion at its surface.
  const dem::Vec3 pore = {1.0, 2.0, 4.05};
  EXPECT_EQ(truth.ClumpAt(pore), -1);
  const dem::Vec3 up = truth.Displacement(pore);
  const dem::Vec3 uc = truth.ClumpDisplacement(0, pore);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(up[static_cast<std::size_t>(a)], uc[static_cast<std::size_t>(a)], 1e-12);
  // A subset over a translated clump: the translation.
  dem::ParticleState r = p;
  r.position_mm = {1.05, 1.98, 3.02};
  const dem::GroundTruth moved({p}, {r});
  const auto s = moved.SubsetDisplacement(p.position_mm, {0.7, 0.7, 0.7}, 9);
  ASSERT_TRUE(s.has_value());
  EXPECT_NEAR((*s)[0], 0.05, 1e-9);
  EXPECT_NEAR((*s)[1], -0.02, 1e-9);
  EXPECT_NEAR((*s)[2], 0.02, 1e-9);
  EXPECT_FALSE(moved.SubsetDisplacement({9.0, 9.0, 9.0}, {0.7, 0.7, 0.7}, 9).has_value());
}

TEST(Render, WallsAreDrawnWhereTheApparatusStandsAndMoveWithIt) {
  // A square box's lower wall at x = 1 mm (soil on +x), 1.5 mm thick: aluminium from x = -0.5 to 1.
  dem::ScanState scan;
  dem::ApparatusPart wall;
  wall.part = "lower_wall";
  wall.kind = dem::Wall::Kind::kPlate;
  wall.axis = 0;
  wall.outward = -1;
  wall.position_mm = 1.0;
  wall.bound_a_mm = {0.0, 4.0};
  wall.bound_b_mm = {0.0, 2.0};
  scan.apparatus = {wall};
  dem::ImagingModel m = Plain();
  const dem::FieldOfView fov = Fov({40, 40, 40}, m.voxel_mm, {-1.5, 0.0, 0.0});
  const dic::Volume v = dem::RenderScan(scan, m, fov, 0);
  const double al = m.grey_aluminium * 65535, air = m.grey_air * 65535;
  EXPECT_NEAR(v(17, 20, 10), al, 2.0);   // x = 0.2 mm: in the wall
  EXPECT_NEAR(v(25, 20, 10), 0.5 * (al + air), 0.01 * 65535);  // x = 1.0: its inner face
  EXPECT_NEAR(v(30, 20, 10), air, 2.0);  // x = 1.5: the soil's side
  EXPECT_NEAR(v(17, 20, 35), air, 2.0);  // z = 3.5 mm: above the lower box's wall
  // Moved by 0.5 mm with the box.
  scan.apparatus[0].position_mm += 0.5;
  const dic::Volume w = dem::RenderScan(scan, m, fov, 0);
  EXPECT_NEAR(w(30, 20, 10), 0.5 * (al + air), 0.01 * 65535);
}

// The platen with its underside at z (mm) over x in `x_mm` and y in `y_mm`, tilted about y through x = cx.
dem::ApparatusPart Platen(double z, std::array<double, 2> x_mm, std::array<double, 2> y_mm, double tilt,
                          double cx) {
  dem::ApparatusPart platen;
  platen.part = "platen";
  platen.axis = 2;
  platen.outward = 1;
  platen.position_mm = z;
  platen.bound_a_mm = x_mm;
  platen.bound_b_mm = y_mm;
  platen.tilt_rad = tilt;
  platen.tilt_cx_mm = cx;
  return platen;
}

TEST(Render, ATiltedPlatenIsDrawnTilted) {
  // The platen (physics.platen_tilt) at z = 2 mm, tilted 0.2 rad about y through x = 2 mm, 0.8 mm thick.
  dem::ScanState scan;
  scan.apparatus = {Platen(2.0, {0.0, 4.0}, {0.0, 4.0}, 0.2, 2.0)};
  dem::ImagingModel m = Plain();
  m.wall_thickness_mm = 0.8;
  const dem::FieldOfView fov = Fov({41, 41, 41}, m.voxel_mm, {0.0, 0.0, 0.0});
  const dic::Volume v = dem::RenderScan(scan, m, fov, 0);
  const double al = m.grey_aluminium * 65535, air = m.grey_air * 65535;
  // At x = 2 mm it spans z = 2.0-2.8; at x = 3.5 mm about 0.3 mm higher, at x = 0.5 mm 0.3 mm lower.
  EXPECT_NEAR(v(20, 20, 24), al, 0.02 * (al - air));  // z = 2.4
  EXPECT_NEAR(v(35, 20, 29), al, 0.02 * (al - air));  // z = 2.9: inside only because it is tilted
  EXPECT_NEAR(v(5, 20, 29), air, 0.02 * (al - air));  // the other end went down
}

TEST(Render, ThePlatensTiltIsMeasuredFromTheScanAsTheModelTurnedIt) {
  // Soil (a clump packing, z 0-5 mm) under a 1.5 mm platen whose underside is at z = 5.2 mm at x = 6 mm,
  // tilted about y, air above; with the default texture and noise. The tilt measured from the platen's
  // top face is the one drawn.
  const dem::ScanState soil = ctdic_test::ClumpPacking({120, 60, 50}, 7);
  dem::ImagingModel m;
  m.voxel_mm = {0.1, 0.1, 0.1};
  const dem::FieldOfView fov = Fov({120, 60, 80}, m.voxel_mm, {0.0, 0.0, 0.0});
  dem::FieldFrame frame;
  frame.voxel_mm = m.voxel_mm;
  frame.x_mm = {0.0, 12.0};
  frame.y_mm = {0.0, 6.0};
  for (double tilt : {0.0, 0.004, 0.017, -0.03, 0.06}) {
    dem::ScanState scan = soil;
    scan.apparatus = {Platen(5.2, {0.5, 11.5}, {0.5, 5.5}, tilt, 6.0)};
    const dem::PlatenTilt t = dem::MeasurePlatenTilt(dem::RenderScan(scan, m, fov, 0), frame);
    EXPECT_NEAR(t.tilt_rad, tilt, std::max(3.0 * t.sigma_rad, 1e-4));
    EXPECT_GT(t.sigma_rad, 0.0);
    EXPECT_LT(t.sigma_rad, 1e-3);
    EXPECT_NEAR(t.height_mm, 6.7, 0.02 + std::abs(tilt) * 0.1);
    EXPECT_GE(t.columns, 90);
  }
  // The soil alone: its surface is the strongest edge, but not a plate's.
  EXPECT_THROW(dem::MeasurePlatenTilt(
                   dem::RenderScan(soil, m, Fov({120, 60, 60}, m.voxel_mm, {0.0, 0.0, 0.0}), 0), frame),
               dem::ObservableError);
}

TEST(Render, SameScanForAnyThreadCountAndNoiseAsAsked) {
  const dem::ScanState scan = Packing(5);
  dem::ImagingModel m;
  m.voxel_mm = {0.1, 0.1, 0.1};
  m.ring_amplitude = 0.02;
  m.cupping = 0.1;
  const dem::FieldOfView fov = Fov({72, 72, 40}, m.voxel_mm, {0.0, 0.0, 0.0});
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const dic::Volume one = dem::RenderScan(scan, m, fov, 3);
  omp_set_num_threads(std::max(2, threads));
  const dic::Volume many = dem::RenderScan(scan, m, fov, 3);
  omp_set_num_threads(threads);
  ASSERT_EQ(one.voxel_count(), many.voxel_count());
  EXPECT_TRUE(std::equal(one.data(), one.data() + one.voxel_count(), many.data()));
  // Poisson noise: variance = mean / photons (in full-scale units), checked on a field of air.
  dem::ImagingModel pm = Plain();
  pm.bits = 16;
  pm.noise = dem::NoiseKind::kPoisson;
  pm.photons = 500;
  const dic::Volume air = dem::RenderScan(dem::ScanState{}, pm, Fov({32, 32, 32}, pm.voxel_mm, {0, 0, 0}), 0);
  double sum = 0.0, sum2 = 0.0;
  for (int64_t i = 0; i < air.voxel_count(); ++i) {
    const double f = air.data()[i] / 65535.0;
    sum += f;
    sum2 += f * f;
  }
  const double n = static_cast<double>(air.voxel_count());
  const double mean = sum / n, variance = sum2 / n - mean * mean;
  EXPECT_NEAR(mean, pm.grey_air, 0.002);
  EXPECT_NEAR(variance / (pm.grey_air / pm.photons), 1.0, 0.05);
}

TEST(Render, CuppingDarkensTheMiddleAndRingsCircleTheAxis) {
  // A slab of aluminium filling the field of view: flat without artefacts.
  dem::ScanState scan;
  dem::ApparatusPart slab;
  slab.part = "bottom";
  slab.axis = 2;
  slab.outward = -1;
  slab.position_mm = 10.0;
  slab.bound_a_mm = {-100, 100};
  slab.bound_b_mm = {-100, 100};
  scan.apparatus = {slab};
  dem::ImagingModel m = Plain();
  m.wall_thickness_mm = 20.0;
  const dem::FieldOfView fov = Fov({65, 65, 4}, m.voxel_mm, {0.0, 0.0, 1.0});
  const double al = m.grey_aluminium * 65535, air = m.grey_air * 65535;
  const dic::Volume flat = dem::RenderScan(scan, m, fov, 0);
  EXPECT_NEAR(flat(32, 32, 2), al, 1.0);
  EXPECT_NEAR(flat(0, 32, 2), al, 1.0);
  // Cupping 0.2: the contrast to air is 20 % lower on the axis, and near full at the corner.
  m.cupping = 0.2;
  const dic::Volume cupped = dem::RenderScan(scan, m, fov, 0);
  EXPECT_NEAR(cupped(32, 32, 2), air + 0.8 * (al - air), 2.0);
  EXPECT_NEAR(cupped(0, 0, 2), al, 0.01 * (al - air));
  // Rings: the same offset all round a circle about the axis, and in every slice.
  m.cupping = 0.0;
  m.ring_amplitude = 0.03;
  const dic::Volume rings = dem::RenderScan(scan, m, fov, 0);
  double spread = 0.0;
  for (int64_t x = 0; x < 65; ++x) spread = std::max(spread, std::abs(rings(x, 32, 2) - al));
  EXPECT_GT(spread, 0.01 * 65535);
  EXPECT_NEAR(rings(32 + 20, 32, 2), rings(32, 32 + 20, 2), 1.0);
  EXPECT_NEAR(rings(32 - 20, 32, 1), rings(32, 32 - 20, 3), 1.0);
}

TEST(Render, ImagingFileIsCheckedKeyByKey) {
  const dem::ImagingModel m = dem::ParseImagingModel(
      "voxel_mm = [0.1, 0.1, 0.12]\nbits = 16\n[noise]\nkind = \"poisson\"\nphotons = 800\n[fov]\nx_mm = [0, 5]\n"
      "y_mm = [0, 4]\nz_mm = [1, 3]\n",
      "imaging.toml");
  EXPECT_EQ(m.bits, 16);
  EXPECT_EQ(m.noise, dem::NoiseKind::kPoisson);
  ASSERT_TRUE(m.fov_mm.has_value());
  const dem::FieldOfView fov = dem::FieldOfViewFor({}, m);
  EXPECT_EQ(fov.dims.nx, 51);
  EXPECT_EQ(fov.dims.nz, 17);
  EXPECT_NEAR(fov.origin_mm[2], 1.04, 1e-9);  // 17 slices of 0.12 mm centred on [1, 3]
  try {
    dem::ParseImagingModel("[grey]\nrubber = 0.3\n", "bad.toml");
    ADD_FAILURE() << "an unknown key was accepted";
  } catch (const dem::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("grey.rubber"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.toml"), std::string::npos) << e.what();
  }
  EXPECT_THROW(dem::ParseImagingModel("bits = 12\n", "b.toml"), dem::ConfigError);
  EXPECT_THROW(dem::ParseImagingModel("[fov]\nx_mm = [0, 5]\n", "c.toml"), dem::ConfigError);
}

}  // namespace
