#include "dem/world.hpp"

#include "detail/world_impl.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace dem {

Quat Normalised(const Quat& q) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  return {q[0] / n, q[1] / n, q[2] / n, q[3] / n};
}

void World::Impl::UpdateSpheres() {
  const auto n = static_cast<int64_t>(x.size());
#pragma omp parallel for schedule(static) if (n > serial_below)
  for (int64_t c = 0; c < n; ++c) {
    const Vec3 axis = Rotate(q[static_cast<std::size_t>(c)], {half[static_cast<std::size_t>(c)], 0.0, 0.0});
    for (int a = 0; a < 3; ++a) {
      sx[static_cast<std::size_t>(2 * c)][a] = x[static_cast<std::size_t>(c)][a] + axis[a];
      sx[static_cast<std::size_t>(2 * c + 1)][a] = x[static_cast<std::size_t>(c)][a] - axis[a];
    }
  }
}

void World::Impl::Step(double dt, double skin, double alpha, double g) {
  // Sphere positions are refreshed at the end of each step; after outside changes, here.
  if (!spheres_current) {
    UpdateSpheres();
    max_moved2 = 0.0;
    if (sx_at_build.size() == sx.size()) {
      for (std::size_t k = 0; k < sx.size(); ++k) {
        double d2 = 0.0;
        for (int a = 0; a < 3; ++a) d2 += (sx[k][a] - sx_at_build[k][a]) * (sx[k][a] - sx_at_build[k][a]);
        max_moved2 = std::max(max_moved2, d2);
      }
    }
  }
  if (sx_at_build.size() != sx.size() || std::sqrt(max_moved2) + growth_since_build > 0.5 * skin) BuildVerlet(skin);
  PairForces(dt);
  const auto nc = static_cast<int64_t>(x.size());
  const std::size_t nw = walls.size();
  if (wall_contacts.size() != spheres() * nw || wall_touch.size() != spheres()) {
    wall_contacts.assign(spheres() * nw, WallContact{});
    wall_force.assign(spheres() * nw, Vec3{});
    wall_kn.assign(spheres() * nw, 0.0);
    wall_touch.assign(spheres(), 0);  // no contact continues
  }
  wall_planes.resize(nw);
  for (std::size_t k = 0; k < nw; ++k) {
    const Wall& wl = walls[k];
    const bool level_plate = wl.kind == Wall::Kind::kPlate && !(wl.axis == 2 && wl.tilt != 0.0);
    wall_planes[k] = {level_plate ? wl.axis : 0,
                      level_plate ? wl.position : std::numeric_limits<double>::quiet_NaN()};
  }
  for (auto* scratch : {&clump_elastic, &clump_dissipated, &clump_damping, &clump_work, &clump_overlap, &clump_moved}) {
    scratch->assign(static_cast<std::size_t>(nc), 0.0);
  }
#pragma omp parallel for schedule(static) if (nc > serial_below / 2)
  for (int64_t c = 0; c < nc; ++c) {
    const auto ci = static_cast<std::size_t>(c);
    Vec3 f = {0.0, 0.0, -g * mass[ci].mass};
    Vec3 t = {0, 0, 0};
    double overlap = 0.0;
    for (int64_t s = 2 * c; s < 2 * c + 2; ++s) {
      for (int32_t k = incidence_start[static_cast<std::size_t>(s)]; k < incidence_start[static_cast<std::size_t>(s + 1)]; ++k) {
        // A pair out of touch has a share of zeros: adding it changes nothing (f and t are never -0 here),
        // and a branch on it would be mispredicted.
        const PairShare& share = shares[static_cast<std::size_t>(k)];
        for (int a = 0; a < 3; ++a) {
          f[a] += share.force[a];
          t[a] += share.torque[a];
        }
        overlap = std::max(overlap, share.overlap_ratio);
      }
      WallContacts(s, dt, &f, &t, &clump_elastic[ci], &clump_dissipated[ci], &clump_work[ci], &overlap);
    }
    clump_overlap[ci] = overlap;
    // Local damping, then leapfrog.
    double damp = 0.0;
    for (int a = 0; a < 3; ++a) {
      const double df = alpha * std::abs(f[a]) * (v[ci][a] > 0 ? 1.0 : (v[ci][a] < 0 ? -1.0 : 0.0));
      f[a] -= df;
      damp += std::abs(df * v[ci][a]) * dt;
      const double dtq = alpha * std::abs(t[a]) * (w[ci][a] > 0 ? 1.0 : (w[ci][a] < 0 ? -1.0 : 0.0));
      t[a] -= dtq;
      damp += std::abs(dtq * w[ci][a]) * dt;
    }
    clump_damping[ci] = damp;
    for (int a = 0; a < 3; ++a) {
      v[ci][a] += f[a] / mass[ci].mass * dt;
      x[ci][a] += v[ci][a] * dt;
      L[ci][a] += t[a] * dt;
    }
    // omega = R I^-1 R^T L, then q <- exp(omega dt / 2) q.
    const Quat& qc = q[ci];
    const Quat conj = {qc[0], -qc[1], -qc[2], -qc[3]};
    Vec3 lb = Rotate(conj, L[ci]);
    lb[0] /= mass[ci].inertia_axial;
    lb[1] /= mass[ci].inertia_transverse;
    lb[2] /= mass[ci].inertia_transverse;
    w[ci] = Rotate(qc, lb);
    const double angle2 = Dot(w[ci], w[ci]) * dt * dt;
    if (angle2 > 0.0) {
      // cos(a/2) and sin(a/2)/a by their series below a = 1e-3 rad (error under 1e-16).
      double cos_half = 0.0;
      double sin_half_over = 0.0;  // sin(a/2) / a
      if (angle2 < 1e-6) {
        cos_half = 1.0 - angle2 / 8.0 + angle2 * angle2 / 384.0;
        sin_half_over = 0.5 - angle2 / 48.0 + angle2 * angle2 / 3840.0;
      } else {
        const double angle = std::sqrt(angle2);
        cos_half = std::cos(0.5 * angle);
        sin_half_over = std::sin(0.5 * angle) / angle;
      }
      const double s = sin_half_over * dt;
      const Quat dq = {cos_half, w[ci][0] * s, w[ci][1] * s, w[ci][2] * s};
      q[ci] = Normalised({dq[0] * qc[0] - dq[1] * qc[1] - dq[2] * qc[2] - dq[3] * qc[3],
                          dq[0] * qc[1] + dq[1] * qc[0] + dq[2] * qc[3] - dq[3] * qc[2],
                          dq[0] * qc[2] - dq[1] * qc[3] + dq[2] * qc[0] + dq[3] * qc[1],
                          dq[0] * qc[3] + dq[1] * qc[2] - dq[2] * qc[1] + dq[3] * qc[0]});
    }
    // The spheres where the clump now is, and how far they moved since the neighbour lists were built.
    const Vec3 axis = Rotate(q[ci], {half[ci], 0.0, 0.0});
    double moved = 0.0;
    for (std::size_t s2 = 2 * ci; s2 < 2 * ci + 2; ++s2) {
      const double sign = s2 == 2 * ci ? 1.0 : -1.0;
      for (int a = 0; a < 3; ++a) sx[s2][a] = x[ci][a] + sign * axis[a];
      if (!sx_at_build.empty()) {
        double d2 = 0.0;
        for (int a = 0; a < 3; ++a) d2 += (sx[s2][a] - sx_at_build[s2][a]) * (sx[s2][a] - sx_at_build[s2][a]);
        moved = std::max(moved, d2);
      }
    }
    clump_moved[ci] = moved;
  }
  max_moved2 = 0.0;
  for (double d2 : clump_moved) max_moved2 = std::max(max_moved2, d2);
  spheres_current = true;
  // Totals, in fixed blocks of clumps (the pairs' blocks were summed by PairForces): the same for any
  // thread count.
  const int64_t clump_blocks = (nc + kBlock - 1) / kBlock;
  const auto pair_blocks = static_cast<int64_t>(pair_sums.size() / 3);
  constexpr int kClumpSums = 6;  // damping, friction at walls, boundary work, gravity work, wall elastic, -
  // Per wall: fx, fy, fz, stiffness, contacts, moment and tilt stiffness about y.
  constexpr std::size_t kWallSums = 7;
  const std::size_t per_block = kClumpSums + kWallSums * nw;
  block_sums.assign(static_cast<std::size_t>(clump_blocks) * per_block, 0.0);
#pragma omp parallel for schedule(static) if (nc > serial_below / 2)
  for (int64_t blk = 0; blk < clump_blocks; ++blk) {
    double* out = &block_sums[static_cast<std::size_t>(blk) * per_block];
    for (int64_t c = blk * kBlock; c < std::min(nc, (blk + 1) * kBlock); ++c) {
      const auto ci = static_cast<std::size_t>(c);
      out[0] += clump_damping[ci];
      out[1] += clump_dissipated[ci];
      out[2] += clump_work[ci];
      out[3] += -g * mass[ci].mass * v[ci][2] * dt;
      out[4] += clump_elastic[ci];
      for (std::size_t s = 2 * ci; s < 2 * ci + 2; ++s) {
        // The walls that pushed this sphere, in order (most spheres touch none).
        for (uint64_t bits = wall_touch[s]; bits != 0; bits &= bits - 1) {
          const auto k = static_cast<std::size_t>(__builtin_ctzll(bits));
          const double kn = wall_kn[s * nw + k];
          if (kn <= 0.0) continue;
          double* wk = out + kClumpSums + kWallSums * k;
          const Vec3& f = wall_force[s * nw + k];
          for (int ax = 0; ax < 3; ++ax) wk[ax] -= f[static_cast<std::size_t>(ax)];
          wk[3] += kn;
          wk[4] += 1.0;
          const Wall& wl = walls[k];
          if (wl.kind == Wall::Kind::kPlate && wl.axis == 2) {
            // The force on the wall is -f, applied about where the sphere is.
            const double rx = sx[s][0] - wl.tilt_cx, rz = sx[s][2] - wl.position;
            wk[5] += rz * -f[0] - rx * -f[2];
            wk[6] += kn * rx * rx;  // tilting the plate by d theta moves this contact by rx d theta
          }
        }
      }
    }
  }
  double totals[kClumpSums] = {};
  std::vector<double> wall_totals(kWallSums * nw, 0.0);
  for (int64_t blk = 0; blk < clump_blocks; ++blk) {
    const double* in = &block_sums[static_cast<std::size_t>(blk) * per_block];
    for (int k = 0; k < kClumpSums; ++k) totals[k] += in[k];
    for (std::size_t k = 0; k < kWallSums * nw; ++k) wall_totals[k] += in[kClumpSums + k];
  }
  double pair_dissipated = 0.0;
  double elastic = 0.0;
  double touching = 0.0;
  for (int64_t blk = 0; blk < pair_blocks; ++blk) {
    pair_dissipated += pair_sums[static_cast<std::size_t>(blk) * 3];
    elastic += pair_sums[static_cast<std::size_t>(blk) * 3 + 1];
    touching += pair_sums[static_cast<std::size_t>(blk) * 3 + 2];
  }
  // Asperity wear: each clump counts half of its contacts' sliding work, pair by pair in a fixed order.
  if (law.wear_softening > 0.0 && wear_counting) {
    for (const Pair& p : pairs) {
      if (!p.touching || p.dissipated <= 0.0) continue;
      wear[static_cast<std::size_t>(p.i / 2)] += 0.5 * p.dissipated;
      wear[static_cast<std::size_t>(p.j / 2)] += 0.5 * p.dissipated;
    }
  }
  energy.damping += totals[0];
  energy.friction += totals[1] + pair_dissipated;
  energy.boundary_work += totals[2];
  energy.gravity_work += totals[3];
  pair_elastic = elastic + totals[4];
  contacts = static_cast<int64_t>(touching);
  max_overlap = 0.0;
  for (double o : clump_overlap) max_overlap = std::max(max_overlap, o);
  for (std::size_t k = 0; k < nw; ++k) {
    WallLoad load;
    for (int ax = 0; ax < 3; ++ax) load.force[static_cast<std::size_t>(ax)] = wall_totals[kWallSums * k + static_cast<std::size_t>(ax)];
    load.stiffness = wall_totals[kWallSums * k + 3];
    load.contacts = static_cast<int>(wall_totals[kWallSums * k + 4]);
    load.moment_y = wall_totals[kWallSums * k + 5];
    load.tilt_stiffness = wall_totals[kWallSums * k + 6];
    loads[k] = load;
    Wall& wl = walls[k];
    // Move: plates along every axis, cylinders and stadiums in x and y, all in z.
    if (wl.kind == Wall::Kind::kPlate) {
      wl.position += wl.velocity[wl.axis] * dt;
      const int b = wl.axis == 0 ? 1 : 0;
      const int c = wl.axis == 2 ? 1 : 2;
      wl.bound_a[0] += wl.velocity[b] * dt;
      wl.bound_a[1] += wl.velocity[b] * dt;
      wl.bound_b[0] += wl.velocity[c] * dt;
      wl.bound_b[1] += wl.velocity[c] * dt;
      wl.hole_cx += wl.velocity[0] * dt;
      wl.hole_cy += wl.velocity[1] * dt;
      wl.tilt_cx += wl.velocity[0] * dt;
    } else {
      wl.cx += wl.velocity[0] * dt;
      wl.cy += wl.velocity[1] * dt;
      wl.z0 += wl.velocity[2] * dt;
      wl.z1 += wl.velocity[2] * dt;
    }
  }
  time += dt;
}

World::World(std::vector<Material> materials, ContactLaw law, std::vector<std::unique_ptr<PhysicsModule>> modules)
    : impl_(std::make_unique<Impl>()) {
  impl_->materials = std::move(materials);
  impl_->modules = std::move(modules);
  for (const auto& m : impl_->modules) m->Configure(&law);
  impl_->law = law;
  for (const auto& m : impl_->modules) {
    if (m->HasContactHook()) impl_->hooks.push_back(m.get());
  }
}
World::~World() = default;
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;

int World::AddClump(int material, double radius, double half_length, const Vec3& position, const Quat& orientation,
                    const Vec3& velocity, const Vec3& omega) {
  Impl& m = *impl_;
  if (material < 0 || material >= static_cast<int>(m.materials.size())) throw std::invalid_argument("AddClump: no such material");
  m.x.push_back(position);
  m.v.push_back(velocity);
  m.q.push_back(Normalised(orientation));
  m.mat.push_back(material);
  m.rad.push_back(radius);
  m.half.push_back(half_length);
  m.mass.push_back(ClumpMassProperties(radius, half_length, m.materials[static_cast<std::size_t>(material)].density));
  m.L.emplace_back();
  m.w.emplace_back();
  m.wear.push_back(0.0);
  SetOmega(static_cast<int>(m.x.size()) - 1, omega);  // L = R I R^T omega
  m.sx.resize(2 * m.x.size());
  m.sx_at_build.clear();  // forces a rebuild
  m.spheres_current = false;
  m.wall_contacts.clear();
  return static_cast<int>(m.x.size()) - 1;
}

int World::AddWall(const Wall& wall) {
  if (impl_->walls.size() >= 64) throw std::invalid_argument("AddWall: at most 64 walls");
  impl_->walls.push_back(wall);
  impl_->loads.emplace_back();
  impl_->wall_contacts.clear();
  return static_cast<int>(impl_->walls.size()) - 1;
}

void World::Step(double dt) {
  impl_->serial_below = parallel_threshold;
  impl_->Step(dt, verlet_skin, damping, gravity);
}

std::size_t World::clump_count() const { return impl_->x.size(); }
Vec3 World::position(int c) const { return impl_->x[static_cast<std::size_t>(c)]; }
Vec3 World::velocity(int c) const { return impl_->v[static_cast<std::size_t>(c)]; }
Quat World::orientation(int c) const { return impl_->q[static_cast<std::size_t>(c)]; }
Vec3 World::omega(int c) const { return impl_->w[static_cast<std::size_t>(c)]; }
int World::material(int c) const { return impl_->mat[static_cast<std::size_t>(c)]; }
double World::radius(int c) const { return impl_->rad[static_cast<std::size_t>(c)]; }
double World::half_length(int c) const { return impl_->half[static_cast<std::size_t>(c)]; }
const ClumpMass& World::mass(int c) const { return impl_->mass[static_cast<std::size_t>(c)]; }
Wall& World::wall(int k) { return impl_->walls[static_cast<std::size_t>(k)]; }
const Wall& World::wall(int k) const { return impl_->walls[static_cast<std::size_t>(k)]; }
std::size_t World::wall_count() const { return impl_->walls.size(); }
const WallLoad& World::wall_load(int k) const { return impl_->loads[static_cast<std::size_t>(k)]; }
double World::max_overlap_ratio() const { return impl_->max_overlap; }
int64_t World::contact_count() const { return impl_->contacts; }
int64_t World::verlet_rebuilds() const { return impl_->rebuilds; }
int64_t World::verlet_pairs() const { return static_cast<int64_t>(impl_->pairs.size()); }
double World::time() const { return impl_->time; }

void World::ScaleSizes(double factor) {
  Impl& m = *impl_;
  double grown = 0.0;
  for (std::size_t c = 0; c < m.x.size(); ++c) {
    grown = std::max(grown, (factor - 1.0) * (m.rad[c] + m.half[c]));
    // Keep omega: L scales with the inertia.
    const double old_axial = m.mass[c].inertia_axial;
    m.rad[c] *= factor;
    m.half[c] *= factor;
    m.mass[c] = ClumpMassProperties(m.rad[c], m.half[c], m.materials[static_cast<std::size_t>(m.mat[c])].density);
    const double s = m.mass[c].inertia_axial / old_axial;
    for (double& l : m.L[c]) l *= s;
  }
  m.growth_since_build += std::abs(grown);
  m.spheres_current = false;
}

void World::SetPaused(bool paused) { impl_->paused = paused; }
void World::ResetWear() {
  std::fill(impl_->wear.begin(), impl_->wear.end(), 0.0);
  impl_->wear_counting = true;
}
double World::wear_work(int clump) const { return impl_->wear[static_cast<std::size_t>(clump)]; }
const ContactLaw& World::law() const { return impl_->law; }
void World::SetFriction(int material, double friction) { impl_->materials[static_cast<std::size_t>(material)].friction = friction; }
void World::SetModulus(int material, double modulus) { impl_->materials[static_cast<std::size_t>(material)].modulus = modulus; }
void World::SetVelocity(int c, const Vec3& v) { impl_->v[static_cast<std::size_t>(c)] = v; }
void World::SetPosition(int c, const Vec3& x) {
  impl_->x[static_cast<std::size_t>(c)] = x;
  impl_->spheres_current = false;
}
void World::SetOmega(int c, const Vec3& w) {
  Impl& m = *impl_;
  const auto i = static_cast<std::size_t>(c);
  const Quat& q = m.q[i];
  const Quat conj = {q[0], -q[1], -q[2], -q[3]};
  Vec3 wb = Rotate(conj, w);
  wb[0] *= m.mass[i].inertia_axial;
  wb[1] *= m.mass[i].inertia_transverse;
  wb[2] *= m.mass[i].inertia_transverse;
  m.L[i] = Rotate(q, wb);
  m.w[i] = w;
}

Energy World::energy() const {
  const Impl& m = *impl_;
  Energy e = m.energy;
  const auto n = static_cast<int64_t>(m.x.size());
  e.kinetic = OrderedSum(n, [&](int64_t c) {
    const auto i = static_cast<std::size_t>(c);
    return 0.5 * m.mass[i].mass * Dot(m.v[i], m.v[i]) + 0.5 * Dot(m.w[i], m.L[i]);
  }, parallel_threshold);
  e.gravitational = gravity * OrderedSum(n, [&](int64_t c) {
    return m.mass[static_cast<std::size_t>(c)].mass * m.x[static_cast<std::size_t>(c)][2];
  }, parallel_threshold);
  e.elastic = m.pair_elastic;
  return e;
}

std::vector<ContactReport> World::Contacts() const {
  std::vector<ContactReport> out;
  const Impl& m = *impl_;
  for (const Pair& p : m.pairs) {
    if (!p.touching) continue;
    ContactReport r;
    r.clump_i = p.i / 2;
    r.clump_j = p.j / 2;
    const PairShare& on_i = m.shares[static_cast<std::size_t>(p.share_i)];
    r.force_on_i = on_i.force;
    r.tangential_on_i = p.ft;
    r.overlap = on_i.overlap_ratio * std::min(m.rad[static_cast<std::size_t>(r.clump_i)],
                                              m.rad[static_cast<std::size_t>(r.clump_j)]);
    out.push_back(r);
  }
  return out;
}

double World::CriticalTimeStep(double safety) const {
  const Impl& m = *impl_;
  double dt = std::numeric_limits<double>::infinity();
  double e_max = 0.0;  // over the materials present
  for (int mat : m.mat) e_max = std::max(e_max, m.materials[static_cast<std::size_t>(mat)].modulus);
  for (std::size_t c = 0; c < m.x.size(); ++c) {
    const double r = m.rad[c];
    const double arm = m.half[c] + r;
    const double m_eff = std::min(m.mass[c].mass, m.mass[c].inertia_transverse / (arm * arm));
    // Stiffest contact: with the stiffest material at the same radius (eq. 4), or a wall.
    const double e_own = m.materials[static_cast<std::size_t>(m.mat[c])].modulus;
    double k = std::max(0.5 * (e_own + e_max) * r, e_own * r);
    // A Hertzian contact stiffens with overlap: its tangent stiffness is 1.5 k_n sqrt(delta / delta_ref), at
    // twice the largest overlap of the last step (at least 5 % of R), so the step follows the packing.
    if (m.law.hertz_overlap_ref > 0.0) {
      const double worst = std::max(0.05, 2.0 * m.max_overlap);
      k *= std::max(1.0, 1.5 * std::sqrt(worst / m.law.hertz_overlap_ref));
    }
    dt = std::min(dt, std::sqrt(m_eff / k));
  }
  return safety * dt;
}

}  // namespace dem
