// The DEM core against analytic results: clump mass and inertia, elastic impacts, objectivity of the
// tangential spring, and thread-count independence.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "dem/clump.hpp"
#include "dem/physics.hpp"
#include "dem/world.hpp"
#include "detail/contact_spring.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(ClumpMass, AngularityZeroIsASphere) {
  const dem::ClumpMass m = dem::ClumpMassProperties(1e-3, 0.0, 2650.0);
  const double v = 4.0 / 3.0 * kPi * 1e-9;
  EXPECT_NEAR(m.volume / v, 1.0, 1e-12);
  EXPECT_NEAR(m.inertia_axial / (0.4 * m.mass * 1e-6), 1.0, 1e-12);
  EXPECT_NEAR(m.inertia_transverse / (0.4 * m.mass * 1e-6), 1.0, 1e-12);
}

TEST(ClumpMass, AngularityOneIsTwoTangentSpheres) {
  const double r = 1e-3;
  const dem::ClumpMass m = dem::ClumpMassProperties(r, r, 1000.0);
  const double ms = 1000.0 * 4.0 / 3.0 * kPi * r * r * r;
  EXPECT_NEAR(m.mass / (2 * ms), 1.0, 1e-12);
  EXPECT_NEAR(m.inertia_axial / (2 * 0.4 * ms * r * r), 1.0, 1e-12);
  EXPECT_NEAR(m.inertia_transverse / (2 * (0.4 * ms * r * r + ms * r * r)), 1.0, 1e-12);
}

TEST(ClumpMass, OverlappingSpheresMatchANumericalIntegration) {
  // Angularity 0.7: midpoint rule over a fine grid of the bounding box.
  const double r = 1.0;
  const double h = 0.7;
  const int n = 240;
  const double lo[3] = {-h - r, -r, -r};
  const double size[3] = {2 * (h + r), 2 * r, 2 * r};
  double v = 0, ix = 0, iy = 0;
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        const double x = lo[0] + (i + 0.5) * size[0] / n;
        const double y = lo[1] + (j + 0.5) * size[1] / n;
        const double z = lo[2] + (k + 0.5) * size[2] / n;
        const bool in = (x - h) * (x - h) + y * y + z * z < r * r || (x + h) * (x + h) + y * y + z * z < r * r;
        if (!in) continue;
        const double dv = size[0] * size[1] * size[2] / (double(n) * n * n);
        v += dv;
        ix += (y * y + z * z) * dv;
        iy += (x * x + z * z) * dv;
      }
    }
  }
  const dem::ClumpMass m = dem::ClumpMassProperties(r, h, 1.0);
  EXPECT_NEAR(m.volume / v, 1.0, 2e-3);
  EXPECT_NEAR(m.inertia_axial / ix, 1.0, 3e-3);
  EXPECT_NEAR(m.inertia_transverse / iy, 1.0, 3e-3);
  // The overlap lens is counted once: less than two spheres.
  EXPECT_LT(m.volume, 2 * 4.0 / 3.0 * kPi - 0.1);
}

dem::World TwoBodies(double friction, double modulus) {
  dem::Material m;
  m.density = 1000.0;
  m.friction = friction;
  m.modulus = modulus;
  dem::World w({m}, dem::ContactLaw{}, {});
  w.damping = 0.0;
  w.gravity = 0.0;
  return w;
}

TEST(DemWorld, ElasticHeadOnImpactSwapsVelocitiesAndConservesEnergy) {
  dem::World w = TwoBodies(0.5, 1e7);
  const double r = 1e-3;
  w.AddClump(0, r, 0.0, {0, 0, 0}, {1, 0, 0, 0}, {0.1, 0, 0});
  w.AddClump(0, r, 0.0, {2.2e-3, 0, 0}, {1, 0, 0, 0}, {-0.05, 0, 0});
  // A small step: the energy error of leapfrog at the onset of contact grows with dt / contact time.
  const double dt = w.CriticalTimeStep(0.01);
  const double e0 = w.energy().kinetic;
  bool met = false;
  for (int s = 0; s < 30000; ++s) {
    w.Step(dt);
    met = met || w.contact_count() > 0;
  }
  ASSERT_TRUE(met);
  EXPECT_EQ(w.contact_count(), 0);
  // Equal masses, elastic, head-on: the velocities swap.
  EXPECT_NEAR(w.velocity(0)[0], -0.05, 1e-4);
  EXPECT_NEAR(w.velocity(1)[0], 0.1, 1e-4);
  EXPECT_NEAR(w.velocity(0)[0] + w.velocity(1)[0], 0.05, 1e-12);  // momentum: exactly
  EXPECT_NEAR(w.energy().kinetic / e0, 1.0, 1e-3);
}

TEST(DemWorld, ObliqueFrictionalImpactConservesMomentumAndBalancesEnergy) {
  dem::World w = TwoBodies(0.4, 1e7);
  const double r = 1e-3;
  // Clumps (angularity 0.7) meeting off-centre: friction, rotation.
  w.AddClump(0, r, 0.7 * r, {0, 0, 0}, dem::Normalised({1, 0.2, 0.1, 0.3}), {0.1, 0.02, 0}, {0, 0, 5});
  w.AddClump(0, r, 0.7 * r, {3.6e-3, 0.9e-3, 0.3e-3}, dem::Normalised({0.7, 0, 0.7, 0.1}), {-0.1, 0, 0.01});
  const double dt = w.CriticalTimeStep(0.01);
  const auto momentum = [&w] {
    dem::Vec3 p{};
    for (int c = 0; c < 2; ++c) {
      for (int a = 0; a < 3; ++a) p[a] += w.mass(c).mass * w.velocity(c)[a];
    }
    return p;
  };
  const dem::Vec3 p0 = momentum();
  const double e0 = w.energy().kinetic;
  bool met = false;
  for (int s = 0; s < 60000; ++s) {
    w.Step(dt);
    met = met || w.contact_count() > 0;
  }
  ASSERT_TRUE(met);
  const dem::Vec3 p1 = momentum();
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(p1[a], p0[a], 1e-12 * std::abs(p0[0]) + 1e-15) << a;
  const dem::Energy e = w.energy();
  EXPECT_GT(e.friction, 0.0);
  EXPECT_NEAR((e.kinetic + e.elastic + e.friction) / e0, 1.0, 5e-3);
}

TEST(DemContact, TangentialSpringTurnsWithARigidlyRotatingContact) {
  // A contact spun rigidly about z by a quarter turn in small steps: its normal turns from +x to +y,
  // and the tangential force, at first along +y and +z, must keep its length and turn with it.
  const double omega = 2.0;
  const int steps = 2000;
  const double dt = 0.5 * kPi / omega / steps;
  dem::Vec3 ft = {0.0, 3.0, 1.0};
  dem::Vec3 n_old = {1, 0, 0};
  for (int s = 1; s <= steps; ++s) {
    const double a = omega * dt * s;
    const dem::Vec3 n = {std::cos(a), std::sin(a), 0.0};
    ft = dem::detail::TurnSpring(ft, n_old, n, {0, 0, omega}, dt);
    n_old = n;
  }
  EXPECT_NEAR(ft[0], -3.0, 1e-9);
  EXPECT_NEAR(ft[1], 0.0, 1e-9);
  EXPECT_NEAR(ft[2], 1.0, 1e-12);
  // A spin about the normal alone only twists it.
  dem::Vec3 twisted = dem::detail::TurnSpring({0, 2, 0}, {1, 0, 0}, {1, 0, 0}, {0.5 * kPi, 0, 0}, 1.0);
  EXPECT_NEAR(twisted[1], 0.0, 1e-12);
  EXPECT_NEAR(twisted[2], 2.0, 1e-12);
}

TEST(DemWorld, GivesTheSameResultForOneAndTwoThreads) {
  const auto run = [](int threads) {
    omp_set_num_threads(threads);
    dem::Material m;
    m.density = 2650;
    m.friction = 0.7;
    m.modulus = 5e7;
    // Every code path that sums: rolling resistance, wall friction, a moving wall.
    dem::World w({m}, dem::ContactLaw{},
                 dem::MakeModules({{"rolling_resistance", {{"enabled", 1.0}}}, {"wall_friction", {{"enabled", 1.0}}}}));
    w.verlet_skin = 2e-4;
    w.parallel_threshold = 0;  // every loop parallel, however short
    dem::Wall floor;
    floor.axis = 2;
    floor.position = 0.0;
    w.AddWall(floor);
    dem::Wall pusher;
    pusher.axis = 0;
    pusher.position = -0.8e-3;
    pusher.bound_a = {-1.0, 1.0};
    pusher.bound_b = {0.0, 1.0};
    pusher.velocity = {0.05, 0, 0};
    w.AddWall(pusher);
    for (int k = 0; k < 300; ++k) {
      const double x = 1e-3 * (2.1 * (k % 7));
      const double y = 1e-3 * (2.1 * ((k / 7) % 7));
      const double z = 1e-3 * (1.2 + 2.1 * (k / 49));
      w.AddClump(0, 0.5e-3, 0.3e-3, {x, y, z}, dem::Normalised({1, 0.1 * k, 0.3, -0.2}), {0, 0, 0}, {0, 0, 0});
    }
    const double dt = w.CriticalTimeStep(0.2);
    for (int s = 0; s < 1500; ++s) w.Step(dt);
    std::vector<double> out;
    for (std::size_t c = 0; c < w.clump_count(); ++c) {
      for (double v : w.position(static_cast<int>(c))) out.push_back(v);
      for (double v : w.orientation(static_cast<int>(c))) out.push_back(v);
    }
    out.push_back(w.energy().friction);
    out.push_back(w.energy().damping);
    out.push_back(w.wall_load(0).force[2]);
    out.push_back(w.wall_load(1).force[0]);
    return out;
  };
  const int before = omp_get_max_threads();
  const std::vector<double> one = run(1);
  const std::vector<double> two = run(2);
  omp_set_num_threads(before);
  ASSERT_EQ(one.size(), two.size());
  for (std::size_t k = 0; k < one.size(); ++k) ASSERT_EQ(one[k], two[k]) << k;
}

}  // namespace

namespace {

// A column of clumps settled under gravity in a box of frictionless walls, pressed sideways against
// them: the vertical force across any horizontal plane is the weight above it (walls without friction
// carry nothing vertical); with wall friction the walls carry part of the weight, so the floor less.
struct Column {
  double weight = 0.0;
  double bottom = 0.0;
  double across_mid = 0.0;  // vertical force across the plane half-way up
  double weight_above_mid = 0.0;
};

Column SettleColumn(bool wall_friction) {
  dem::Material m;
  m.density = 2650;
  m.friction = 0.5;
  m.modulus = 5e7;
  std::map<std::string, std::map<std::string, double>> modules;
  if (wall_friction) modules["wall_friction"] = {{"mu_w", std::tan(30.0 * 3.14159265358979323846 / 180.0)}};
  dem::World w({m}, dem::ContactLaw{}, dem::MakeModules(modules));
  w.verlet_skin = 1e-4;
  // Rows of three clumps lying along x fill the box's width in x, pressed 10 um together against the
  // x walls; in y the rows stand apart; layers rest sphere on sphere.
  const double r = 0.5e-3;
  const double h = 0.35e-3;
  const double side_x = 3 * 2 * (r + h) - 10e-6;
  const double side_y = 6e-3;
  const auto plate = [&w](int axis, double position) {
    dem::Wall p;
    p.axis = axis;
    p.position = position;
    p.bound_a = {-1.0, 1.0};
    p.bound_b = axis == 2 ? std::array<double, 2>{-1.0, 1.0} : std::array<double, 2>{0.0, 1.0};
    return w.AddWall(p);
  };
  const int floor = plate(2, 0.0);
  plate(0, 0.0);
  plate(0, side_x);
  plate(1, 0.0);
  plate(1, side_y);
  for (int layer = 0; layer < 8; ++layer) {
    for (int j = 0; j < 3; ++j) {
      for (int i = 0; i < 3; ++i) {
        w.AddClump(0, r, h, {(r + h) * (2 * i + 1) - 5e-6 * (i - 1), 1e-3 + 2e-3 * j, r + 2 * r * layer}, {1, 0, 0, 0});
      }
    }
  }
  w.damping = 0.5;
  const double dt = w.CriticalTimeStep(0.2);
  // Settle, then average over 20,000 steps without damping: grains still rattle (a clump lying on a
  // frictionless floor rolls on about its axis), and local damping, which opposes each grain's velocity
  // against a fixed frame, would hold part of a rattling grain's weight; without it the time-averaged
  // floor force must be the weight.
  for (int s = 0; s < 20000; ++s) w.Step(dt);
  w.damping = 0.0;
  Column c;
  double zmax = 0.0;
  for (std::size_t i = 0; i < w.clump_count(); ++i) {
    c.weight += w.mass(static_cast<int>(i)).mass * w.gravity;
    zmax = std::max(zmax, w.position(static_cast<int>(i))[2]);
  }
  const double mid = 0.5 * zmax;
  const int samples = 20000;
  for (int s = 0; s < samples; ++s) {
    w.Step(dt);
    c.bottom += -w.wall_load(floor).force[2] / samples;
    if (s % 100 != 0) continue;
    for (std::size_t i = 0; i < w.clump_count(); ++i) {
      if (w.position(static_cast<int>(i))[2] > mid) c.weight_above_mid += w.mass(static_cast<int>(i)).mass * w.gravity / (samples / 100);
    }
    for (const dem::ContactReport& contact : w.Contacts()) {
      const double zi = w.position(contact.clump_i)[2];
      const double zj = w.position(contact.clump_j)[2];
      // The force the lower clump of a pair straddling the plane gets from the upper one, downwards.
      if (zi < mid && zj > mid) c.across_mid -= contact.force_on_i[2] / (samples / 100);
      if (zj < mid && zi > mid) c.across_mid += contact.force_on_i[2] / (samples / 100);
    }
  }
  return c;
}

TEST(DemPacking, SettledColumnCarriesItsWeightDownToTheFloor) {
  const Column smooth = SettleColumn(false);
  EXPECT_NEAR(smooth.bottom / smooth.weight, 1.0, 0.01);
  // A plane cuts some clumps in two; their own weight is carried inside them, so allow a few per cent.
  EXPECT_NEAR(smooth.across_mid / smooth.weight_above_mid, 1.0, 0.08);
  const Column rough = SettleColumn(true);
  EXPECT_LT(rough.bottom / rough.weight, 0.97) << "frictional walls should carry part of the weight";
  EXPECT_GT(rough.bottom / rough.weight, 0.3);
}

}  // namespace
