// Neighbour lists (cell grid, Verlet) and contact forces between spheres and with the walls.
#include <algorithm>
#include <cmath>

#include "detail/contact_spring.hpp"
#include "detail/world_impl.hpp"

namespace dem {

double World::Impl::MaxRadius() const {
  double r = 0.0;
  for (double value : rad) r = std::max(r, value);
  return r;
}

void World::Impl::BuildVerlet(double skin) {
  ++rebuilds;
  const auto ns = static_cast<int64_t>(sx.size());
  Vec3 lo = {1e300, 1e300, 1e300};
  Vec3 hi = {-1e300, -1e300, -1e300};
  for (const Vec3& p : sx) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], p[a]);
      hi[a] = std::max(hi[a], p[a]);
    }
  }
  const double cell = 2.0 * MaxRadius() + skin;
  std::array<int64_t, 3> n{};
  for (int a = 0; a < 3; ++a) n[a] = std::max<int64_t>(1, static_cast<int64_t>((hi[a] - lo[a]) / cell) + 1);
  const auto cell_of = [&](const Vec3& p, int a) {
    return std::clamp<int64_t>(static_cast<int64_t>((p[a] - lo[a]) / cell), 0, n[a] - 1);
  };
  std::vector<int32_t> head(static_cast<std::size_t>(n[0] * n[1] * n[2]), -1);
  std::vector<int32_t> next(static_cast<std::size_t>(ns), -1);
  for (int64_t s = ns - 1; s >= 0; --s) {
    const Vec3& p = sx[static_cast<std::size_t>(s)];
    const int64_t c = cell_of(p, 0) + n[0] * (cell_of(p, 1) + n[1] * cell_of(p, 2));
    next[static_cast<std::size_t>(s)] = head[static_cast<std::size_t>(c)];
    head[static_cast<std::size_t>(c)] = static_cast<int32_t>(s);
  }
  // Candidates per sphere (j > i, other clump), sorted, then concatenated in order.
  std::vector<std::vector<int32_t>> near(static_cast<std::size_t>(ns));
#pragma omp parallel for schedule(dynamic, 64) if (ns > serial_below)
  for (int64_t s = 0; s < ns; ++s) {
    const Vec3& p = sx[static_cast<std::size_t>(s)];
    const double ri = rad[static_cast<std::size_t>(s / 2)];
    std::vector<int32_t>& out = near[static_cast<std::size_t>(s)];
    const int64_t cx = cell_of(p, 0), cy = cell_of(p, 1), cz = cell_of(p, 2);
    for (int64_t z = std::max<int64_t>(0, cz - 1); z <= std::min(n[2] - 1, cz + 1); ++z) {
      for (int64_t y = std::max<int64_t>(0, cy - 1); y <= std::min(n[1] - 1, cy + 1); ++y) {
        for (int64_t xx = std::max<int64_t>(0, cx - 1); xx <= std::min(n[0] - 1, cx + 1); ++xx) {
          for (int32_t t = head[static_cast<std::size_t>(xx + n[0] * (y + n[1] * z))]; t >= 0;
               t = next[static_cast<std::size_t>(t)]) {
            if (t <= s || t / 2 == s / 2) continue;
            const Vec3& o = sx[static_cast<std::size_t>(t)];
            const double d2 = (o[0] - p[0]) * (o[0] - p[0]) + (o[1] - p[1]) * (o[1] - p[1]) + (o[2] - p[2]) * (o[2] - p[2]);
            const double cut = ri + rad[static_cast<std::size_t>(t / 2)] + skin;
            if (d2 < cut * cut) out.push_back(t);
          }
        }
      }
    }
    std::sort(out.begin(), out.end());
  }
  std::vector<Pair> fresh;
  std::size_t total = 0;
  for (const auto& list : near) total += list.size();
  fresh.reserve(total);
  // Carry each continuing contact's springs over (both lists are sorted by (i, j)).
  std::size_t old = 0;
  for (int64_t s = 0; s < ns; ++s) {
    for (int32_t t : near[static_cast<std::size_t>(s)]) {
      Pair p{};
      p.i = static_cast<int32_t>(s);
      p.j = t;
      while (old < pairs.size() && (pairs[old].i < p.i || (pairs[old].i == p.i && pairs[old].j < p.j))) ++old;
      if (old < pairs.size() && pairs[old].i == p.i && pairs[old].j == p.j) {
        p.ft = pairs[old].ft;
        p.n = pairs[old].n;
        p.extra = pairs[old].extra;
        p.touching = pairs[old].touching;
      }
      fresh.push_back(p);
    }
  }
  pairs = std::move(fresh);
  incidence_start.assign(static_cast<std::size_t>(ns + 1), 0);
  for (const Pair& p : pairs) {
    ++incidence_start[static_cast<std::size_t>(p.i + 1)];
    ++incidence_start[static_cast<std::size_t>(p.j + 1)];
  }
  for (int64_t s = 0; s < ns; ++s) incidence_start[static_cast<std::size_t>(s + 1)] += incidence_start[static_cast<std::size_t>(s)];
  shares.assign(static_cast<std::size_t>(incidence_start.back()), PairShare{});
  std::vector<int32_t> fill(incidence_start.begin(), incidence_start.end() - 1);
  for (Pair& p : pairs) {
    p.share_i = fill[static_cast<std::size_t>(p.i)]++;
    p.share_j = fill[static_cast<std::size_t>(p.j)]++;
  }
  sx_at_build = sx;
  growth_since_build = 0.0;
}

double World::Impl::Stiffness(int a, int b, double ri, double rj) const {
  const double e = (ri * materials[static_cast<std::size_t>(a)].modulus + rj * materials[static_cast<std::size_t>(b)].modulus) / (ri + rj);
  return e * 2.0 * ri * rj / (ri + rj);
}

void World::Impl::PairForces(double dt) {
  const auto np = static_cast<int64_t>(pairs.size());
  const bool any_hook = !hooks.empty();
  // Blocks of kBlock pairs, each summed in order: the same totals for any thread count.
  const int64_t blocks = (np + kBlock - 1) / kBlock;
  pair_sums.assign(static_cast<std::size_t>(blocks) * 3, 0.0);
#pragma omp parallel for schedule(static) if (np > serial_below)
  for (int64_t blk = 0; blk < blocks; ++blk) {
    double* sums = &pair_sums[static_cast<std::size_t>(blk) * 3];
    for (int64_t k = blk * kBlock; k < std::min(np, (blk + 1) * kBlock); ++k) {
      Pair& p = pairs[static_cast<std::size_t>(k)];
      PairShare& on_i = shares[static_cast<std::size_t>(p.share_i)];
      PairShare& on_j = shares[static_cast<std::size_t>(p.share_j)];
      const int ci = p.i / 2;
      const int cj = p.j / 2;
      const Vec3& pi = sx[static_cast<std::size_t>(p.i)];
      const Vec3& pj = sx[static_cast<std::size_t>(p.j)];
      const Vec3 d = {pj[0] - pi[0], pj[1] - pi[1], pj[2] - pi[2]};
      const double d2 = Dot(d, d);
      const double ri = rad[static_cast<std::size_t>(ci)];
      const double rj = rad[static_cast<std::size_t>(cj)];
      const double reach = ri + rj;
      // A pair out of touch last step and still out of reach keeps its zeros (its springs and shares
      // were cleared when it parted, or never set): no root, no stores. The margin covers the root's
      // rounding, so exactly the pairs the test below would find apart are passed over.
      if (!p.touching && d2 > reach * reach * (1.0 + 1e-12)) continue;
      const double dist = std::sqrt(d2);
      const double overlap = reach - dist;
      if (overlap <= 0.0 || dist <= 0.0) {
        p.touching = false;
        p.ft = {0, 0, 0};
        p.extra = {0, 0, 0};
        p.dissipated = 0.0;
        on_i = PairShare{};
        on_j = PairShare{};
        continue;
      }
      const Vec3 n = {d[0] / dist, d[1] / dist, d[2] / dist};
      const int mi = mat[static_cast<std::size_t>(ci)];
      const int mj = mat[static_cast<std::size_t>(cj)];
      const double r_ij = 2.0 * ri * rj / (ri + rj);
      double kn = Stiffness(mi, mj, ri, rj);
      // The tangential spring keeps the linear stiffness (an incremental spring whose stiffness changed
      // with the overlap would not conserve the energy it stores).
      const double kt = law.tangential_ratio * kn;
      double normal_energy = 0.0;
      const double fn = detail::NormalForce(overlap, r_ij, law.hertz_overlap_ref, &kn, &normal_energy);
      // Contact point: on the line of centres, in the middle of the overlap.
      const double to_contact = ri - 0.5 * overlap;
      const Vec3 c = {pi[0] + n[0] * to_contact, pi[1] + n[1] * to_contact, pi[2] + n[2] * to_contact};
      const Vec3& xi = x[static_cast<std::size_t>(ci)];
      const Vec3& xj = x[static_cast<std::size_t>(cj)];
      const Vec3 arm_i = {c[0] - xi[0], c[1] - xi[1], c[2] - xi[2]};
      // (x of the clumps, not of the spheres: torques are about the clump centres.)
      const Vec3 arm_j = {c[0] - xj[0], c[1] - xj[1], c[2] - xj[2]};
      const Vec3& wi = w[static_cast<std::size_t>(ci)];
      const Vec3& wj = w[static_cast<std::size_t>(cj)];
      const Vec3 vi = v[static_cast<std::size_t>(ci)];
      const Vec3 vj = v[static_cast<std::size_t>(cj)];
      const Vec3 ui = Cross(wi, arm_i);
      const Vec3 uj = Cross(wj, arm_j);
      const Vec3 rel = {vj[0] + uj[0] - vi[0] - ui[0], vj[1] + uj[1] - vi[1] - ui[1],
                        vj[2] + uj[2] - vi[2] - ui[2]};
      double mu = std::min(materials[static_cast<std::size_t>(mi)].friction,
                           materials[static_cast<std::size_t>(mj)].friction);
      if (law.wear_softening > 0.0) {
        const double worn = 0.5 * (wear[static_cast<std::size_t>(ci)] + wear[static_cast<std::size_t>(cj)]);
        mu *= 1.0 - law.wear_softening * (1.0 - std::exp(-worn / law.wear_work_j));
      }
      double slip_energy = 0.0;
      // On i: dragged along with j; turned with the pair's mean spin.
      Vec3 ft = detail::StepTangentialSpring(
          p.ft, p.touching, p.n, n, {0.5 * (wi[0] + wj[0]), 0.5 * (wi[1] + wj[1]), 0.5 * (wi[2] + wj[2])},
          rel, kt, mu * fn, dt, &slip_energy);
      if (paused && law.pause_relaxation_rate > 0.0)
        detail::RelaxSpring(law.pause_relaxation_rate, dt, kt, &ft, &slip_energy);
      p.ft = ft;
      p.n = n;
      p.touching = true;
      // Force on i: the normal push away from j, plus the tangential spring; j gets the opposite.
      const Vec3 f = {-fn * n[0] + ft[0], -fn * n[1] + ft[1], -fn * n[2] + ft[2]};
      const Vec3 fj = {-f[0], -f[1], -f[2]};
      on_i.force = f;
      on_j.force = fj;
      on_i.torque = Cross(arm_i, f);
      on_j.torque = Cross(arm_j, fj);
      if (any_hook) {
        ContactKinematics kin{n, wi, wj, fn, kt, r_ij, dt};
        ContactExtra extra;
        for (const PhysicsModule* m : hooks) m->ContactHook(kin, &p.extra, &extra);
        for (int a = 0; a < 3; ++a) {
          on_i.torque[a] += extra.torque_i[a];
          on_j.torque[a] += extra.torque_j[a];
        }
        slip_energy += extra.dissipated;
      }
      p.dissipated = slip_energy;
      on_i.overlap_ratio = overlap / std::min(ri, rj);
      on_j.overlap_ratio = on_i.overlap_ratio;
      sums[0] += slip_energy;
      sums[1] += normal_energy + 0.5 * Dot(ft, ft) / kt;
      sums[2] += 1.0;
    }
  }
}

bool World::Impl::Closest(const Wall& wl, const Vec3& p, Vec3* point) {
  switch (wl.kind) {
    case Wall::Kind::kPlate: {
      if (wl.axis == 2 && wl.tilt != 0.0) {
        // A tilted plate: the nearest point of the plane through (tilt_cx, y, position) with normal
        // (-sin t, 0, cos t), within its bounds measured along it.
        const double sn = std::sin(wl.tilt), cs = std::cos(wl.tilt);
        const double dx = p[0] - wl.tilt_cx, dz = p[2] - wl.position;
        const double along = std::clamp(cs * dx + sn * dz, wl.bound_a[0] - wl.tilt_cx, wl.bound_a[1] - wl.tilt_cx);
        *point = {wl.tilt_cx + cs * along, std::clamp(p[1], wl.bound_b[0], wl.bound_b[1]), wl.position + sn * along};
        return true;
      }
      const int a = wl.axis;
      const int b = a == 0 ? 1 : 0;  // bound_a axis
      const int c = a == 2 ? 1 : 2;  // bound_b axis
      Vec3 r = p;
      r[a] = wl.position;
      r[b] = std::clamp(p[b], wl.bound_a[0], wl.bound_a[1]);
      r[c] = std::clamp(p[c], wl.bound_b[0], wl.bound_b[1]);
      if (wl.hole_radius > 0.0 && a == 2) {
        const double dx = p[0] - wl.hole_cx;
        const double dy = p[1] - wl.hole_cy;
        const double rho = std::sqrt(dx * dx + dy * dy);
        if (rho < wl.hole_radius) {  // over the hole: the nearest point is on its rim
          if (rho <= 0.0) return false;
          r[0] = wl.hole_cx + dx / rho * wl.hole_radius;
          r[1] = wl.hole_cy + dy / rho * wl.hole_radius;
        }
      }
      *point = r;
      return true;
    }
    case Wall::Kind::kCylinder:
    case Wall::Kind::kStadium: {
      // Nearest point of the axis segment (a point for the cylinder) in the xy plane.
      double ax = wl.cx;
      if (wl.kind == Wall::Kind::kStadium) ax = std::clamp(p[0], wl.cx - wl.length, wl.cx);
      const double dx = p[0] - ax;
      const double dy = p[1] - wl.cy;
      const double rho = std::sqrt(dx * dx + dy * dy);
      if (rho <= 0.0) return false;
      Vec3 r = {ax + dx / rho * wl.radius, wl.cy + dy / rho * wl.radius, std::clamp(p[2], wl.z0, wl.z1)};
      *point = r;
      return true;
    }
  }
  return false;
}

void World::Impl::WallContacts(int64_t s, double dt, Vec3* force, Vec3* torque, double* elastic, double* dissipated,
                  double* work, double* worst_overlap) {
  const int c = static_cast<int>(s / 2);
  const double r = rad[static_cast<std::size_t>(c)];
  const Vec3& p = sx[static_cast<std::size_t>(s)];
  const std::size_t nw = walls.size();
  // A wall's bit from the last step says whether its contact continues (its spring is kept); walls out of
  // reach are passed over without touching their contact's memory.
  uint64_t& touched = wall_touch[static_cast<std::size_t>(s)];
  const uint64_t touched_before = touched;
  touched = 0;
  // The walls whose plane is within r (a tilted plate or a curved wall is always tried), without a
  // branch; then each of those in order.
  uint64_t within = 0;
  for (std::size_t k = 0; k < nw; ++k) {
    const WallPlane& plane = wall_planes[k];
    within |=
        static_cast<uint64_t>(!(std::abs(p[static_cast<std::size_t>(plane.axis)] - plane.position) >= r))
        << k;
  }
  for (; within != 0; within &= within - 1) {
    const auto k = static_cast<std::size_t>(__builtin_ctzll(within));
    const Wall& wl = walls[k];
    // Cheap rejection of the walls the plane test passed over: a tilted plate farther than r along its
    // normal, a cylinder's surface farther than r. (A level plate within r is past it already.)
    bool far = false;
    if (wl.kind == Wall::Kind::kPlate) {
      if (wl.axis == 2 && wl.tilt != 0.0) {
        far = std::abs(-std::sin(wl.tilt) * (p[0] - wl.tilt_cx) + std::cos(wl.tilt) * (p[2] - wl.position)) >=
              r;
      }
    } else {
      const double ax = wl.kind == Wall::Kind::kStadium ? std::clamp(p[0], wl.cx - wl.length, wl.cx) : wl.cx;
      const double gap_to_wall = wl.radius - std::hypot(p[0] - ax, p[1] - wl.cy);
      far = gap_to_wall >= r || p[2] < wl.z0 - r || p[2] > wl.z1 + r;
    }
    if (far) continue;
    Vec3 point;
    bool touching = Closest(wl, p, &point);
    Vec3 d = {p[0] - point[0], p[1] - point[1], p[2] - point[2]};
    double dist = touching ? std::sqrt(Dot(d, d)) : 0.0;
    // The inside of a cylinder or stadium, where the centre is level with the wall: the normal points to
    // the axis. Above or below the wall, the contact is with its rim (the closest point, as for a plate).
    double overlap = r - dist;
    if (touching && (wl.kind == Wall::Kind::kCylinder || wl.kind == Wall::Kind::kStadium) && p[2] >= wl.z0 &&
        p[2] <= wl.z1) {
      const double ax = wl.kind == Wall::Kind::kStadium ? std::clamp(p[0], wl.cx - wl.length, wl.cx) : wl.cx;
      const double rho = std::hypot(p[0] - ax, p[1] - wl.cy);
      overlap = r - (wl.radius - rho);
      dist = wl.radius - rho;
      d = {ax - p[0], wl.cy - p[1], 0.0};
      const double dn = std::sqrt(Dot(d, d));
      for (double& e : d) e /= dn;
      for (double& e : d) e *= std::max(dist, 1e-30);
    }
    if (!touching || overlap <= 0.0 || dist <= 0.0) continue;
    const Vec3 n = {d[0] / dist, d[1] / dist, d[2] / dist};  // from the wall to the sphere
    const int m = mat[static_cast<std::size_t>(c)];
    double kn = materials[static_cast<std::size_t>(m)].modulus * r;
    const double kt_linear = law.tangential_ratio * kn;  // the tangential spring stays linear
    double e = 0.0;
    const double fn = detail::NormalForce(overlap, r, law.hertz_overlap_ref, &kn, &e);
    const Vec3 cp = {p[0] - n[0] * (r - 0.5 * overlap), p[1] - n[1] * (r - 0.5 * overlap), p[2] - n[2] * (r - 0.5 * overlap)};
    const Vec3 arm = {cp[0] - x[static_cast<std::size_t>(c)][0], cp[1] - x[static_cast<std::size_t>(c)][1],
                      cp[2] - x[static_cast<std::size_t>(c)][2]};
    Vec3 f = {fn * n[0], fn * n[1], fn * n[2]};
    if (law.wall_friction > 0.0) {
      WallContact& wc = wall_contacts[static_cast<std::size_t>(s) * nw + k];
      const double kt = kt_linear;
      const Vec3 u = Cross(w[static_cast<std::size_t>(c)], arm);
      const Vec3 rel = {wl.velocity[0] - v[static_cast<std::size_t>(c)][0] - u[0],
                        wl.velocity[1] - v[static_cast<std::size_t>(c)][1] - u[1],
                        wl.velocity[2] - v[static_cast<std::size_t>(c)][2] - u[2]};
      Vec3 ft = detail::StepTangentialSpring(wc.ft, ((touched_before >> k) & 1U) != 0, wc.n, n,
                                             w[static_cast<std::size_t>(c)], rel, kt, law.wall_friction * fn,
                                             dt, dissipated);
      if (paused && law.pause_relaxation_rate > 0.0) detail::RelaxSpring(law.pause_relaxation_rate, dt, kt, &ft, dissipated);
      wc.ft = ft;
      wc.n = n;
      for (int a = 0; a < 3; ++a) f[a] += ft[a];
      e += 0.5 * Dot(ft, ft) / kt;
    }
    const Vec3 t = Cross(arm, f);
    for (int a = 0; a < 3; ++a) {
      (*force)[a] += f[a];
      (*torque)[a] += t[a];
    }
    *elastic += e;
    *work += Dot(f, wl.velocity) * dt;
    wall_force[static_cast<std::size_t>(s) * nw + k] = f;
    wall_kn[static_cast<std::size_t>(s) * nw + k] = kn;
    touched |= uint64_t{1} << k;
    *worst_overlap = std::max(*worst_overlap, overlap / r);
  }
}

}  // namespace dem
