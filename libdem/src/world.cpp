#include "dem/world.hpp"

#include "detail/contact_spring.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace dem {
namespace {

constexpr int64_t kBlock = 512;  // fixed blocks of every global sum: thread-count independent

inline double Dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// Sum of f(k) over k in [0, n), block by block in order.
template <typename F>
double OrderedSum(int64_t n, F f, int64_t serial_below) {
  const int64_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<double> partial(static_cast<std::size_t>(blocks), 0.0);
#pragma omp parallel for schedule(static) if (blocks > 1 && n > serial_below)
  for (int64_t b = 0; b < blocks; ++b) {
    double s = 0.0;
    for (int64_t k = b * kBlock; k < std::min(n, (b + 1) * kBlock); ++k) s += f(k);
    partial[static_cast<std::size_t>(b)] = s;
  }
  double total = 0.0;
  for (double p : partial) total += p;
  return total;
}

struct Pair {
  int32_t i;  // sphere indices, i < j
  int32_t j;
  Vec3 ft;    // tangential force on i (N)
  Vec3 n;     // the contact normal of the last step
  Vec3 extra; // a module's per-contact state
  bool touching;
  // Results of this step, on sphere i (j gets the opposite force):
  Vec3 force;
  Vec3 torque_i;  // about sphere i's clump centre
  Vec3 torque_j;
  double kn;
  double elastic;     // J stored in the springs
  double overlap_ratio;  // overlap / smaller radius
  double dissipated;  // J, this step (sliding, modules)
};

struct WallContact {
  Vec3 ft{};  // tangential force on the sphere
  Vec3 n{};   // normal of the last step
  bool touching = false;
};

}  // namespace

Quat Normalised(const Quat& q) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  return {q[0] / n, q[1] / n, q[2] / n, q[3] / n};
}

struct World::Impl {
  std::vector<Material> materials;
  ContactLaw law;
  std::vector<std::unique_ptr<PhysicsModule>> modules;
  std::vector<const PhysicsModule*> hooks;
  // Clumps.
  std::vector<Vec3> x, v, L, w;  // position, velocity, angular momentum and velocity (world)
  std::vector<Quat> q;
  std::vector<int> mat;
  std::vector<double> rad, half;
  std::vector<ClumpMass> mass;
  // Spheres: 2 per clump, sphere 2c at +half, 2c + 1 at -half along the body x axis.
  std::vector<Vec3> sx;
  std::vector<Vec3> sx_at_build;
  double growth_since_build = 0.0;
  std::vector<Pair> pairs;
  std::vector<int32_t> incidence_start;  // CSR: pairs of each sphere
  std::vector<int32_t> incidence;         // pair index * 2 + (0: sphere is i, 1: sphere is j)
  // Walls.
  std::vector<Wall> walls;
  std::vector<WallLoad> loads;
  std::vector<WallContact> wall_contacts;  // sphere * walls + wall
  std::vector<Vec3> wall_force;            // sphere * walls + wall: force on the sphere this step
  std::vector<double> wall_kn;
  // Bookkeeping.
  Energy energy;
  double max_overlap = 0.0;
  int64_t contacts = 0;
  int64_t rebuilds = 0;
  double time = 0.0;

  std::size_t spheres() const { return sx.size(); }
  int64_t serial_below = 2048;

  void UpdateSpheres() {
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

  double MaxRadius() const {
    double r = 0.0;
    for (double value : rad) r = std::max(r, value);
    return r;
  }

  void BuildVerlet(double skin) {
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
    incidence.assign(static_cast<std::size_t>(incidence_start.back()), 0);
    std::vector<int32_t> fill(incidence_start.begin(), incidence_start.end() - 1);
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      incidence[static_cast<std::size_t>(fill[static_cast<std::size_t>(pairs[k].i)]++)] = static_cast<int32_t>(2 * k);
      incidence[static_cast<std::size_t>(fill[static_cast<std::size_t>(pairs[k].j)]++)] = static_cast<int32_t>(2 * k + 1);
    }
    sx_at_build = sx;
    growth_since_build = 0.0;
  }

  // Stiffness of a contact between materials a, b and radii ri, rj (eq. 4 times R_ij).
  double Stiffness(int a, int b, double ri, double rj) const {
    const double e = (ri * materials[static_cast<std::size_t>(a)].modulus + rj * materials[static_cast<std::size_t>(b)].modulus) / (ri + rj);
    return e * 2.0 * ri * rj / (ri + rj);
  }

  void PairForces(double dt) {
    const auto np = static_cast<int64_t>(pairs.size());
    const bool any_hook = !hooks.empty();
#pragma omp parallel for schedule(static) if (np > serial_below)
    for (int64_t k = 0; k < np; ++k) {
      Pair& p = pairs[static_cast<std::size_t>(k)];
      const int ci = p.i / 2;
      const int cj = p.j / 2;
      const Vec3& pi = sx[static_cast<std::size_t>(p.i)];
      const Vec3& pj = sx[static_cast<std::size_t>(p.j)];
      const Vec3 d = {pj[0] - pi[0], pj[1] - pi[1], pj[2] - pi[2]};
      const double dist = std::sqrt(Dot(d, d));
      const double ri = rad[static_cast<std::size_t>(ci)];
      const double rj = rad[static_cast<std::size_t>(cj)];
      const double overlap = ri + rj - dist;
      if (overlap <= 0.0 || dist <= 0.0) {
        p.touching = false;
        p.ft = {0, 0, 0};
        p.extra = {0, 0, 0};
        p.force = {0, 0, 0};
        p.torque_i = {0, 0, 0};
        p.torque_j = {0, 0, 0};
        p.kn = 0.0;
        p.elastic = 0.0;
        p.dissipated = 0.0;
        p.overlap_ratio = 0.0;
        continue;
      }
      const Vec3 n = {d[0] / dist, d[1] / dist, d[2] / dist};
      const int mi = mat[static_cast<std::size_t>(ci)];
      const int mj = mat[static_cast<std::size_t>(cj)];
      const double kn = Stiffness(mi, mj, ri, rj);
      const double kt = law.tangential_ratio * kn;
      const double fn = kn * overlap;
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
      Vec3 rel = {vj[0] + uj[0] - vi[0] - ui[0], vj[1] + uj[1] - vi[1] - ui[1], vj[2] + uj[2] - vi[2] - ui[2]};
      const double rn = Dot(rel, n);
      for (int a = 0; a < 3; ++a) rel[a] -= rn * n[a];
      // Rotate the stored spring into the new tangent plane: drop its normal part keeping its length,
      // then turn it with the pair's mean spin about the normal.
      Vec3 ft = p.touching ? detail::TurnSpring(p.ft, p.n, n, {0.5 * (wi[0] + wj[0]), 0.5 * (wi[1] + wj[1]), 0.5 * (wi[2] + wj[2])}, dt)
                           : Vec3{0, 0, 0};
      for (int a = 0; a < 3; ++a) ft[a] += kt * rel[a] * dt;  // on i: dragged along with j
      const double mu = std::min(materials[static_cast<std::size_t>(mi)].friction, materials[static_cast<std::size_t>(mj)].friction);
      const double limit = mu * fn;
      const double len = std::sqrt(Dot(ft, ft));
      double slip_energy = 0.0;
      if (len > limit) {
        slip_energy = (len - limit) * limit / kt;
        const double s = len > 0 ? limit / len : 0.0;
        for (double& f : ft) f *= s;
      }
      p.ft = ft;
      p.n = n;
      p.touching = true;
      p.kn = kn;
      // Force on i: the normal push away from j, plus the tangential spring.
      Vec3 f = {-fn * n[0] + ft[0], -fn * n[1] + ft[1], -fn * n[2] + ft[2]};
      p.force = f;
      p.torque_i = Cross(arm_i, f);
      const Vec3 fj = {-f[0], -f[1], -f[2]};
      p.torque_j = Cross(arm_j, fj);
      if (any_hook) {
        ContactKinematics kin{n, wi, wj, fn, kt, 2.0 * ri * rj / (ri + rj), dt};
        ContactExtra extra;
        for (const PhysicsModule* m : hooks) m->ContactHook(kin, &p.extra, &extra);
        for (int a = 0; a < 3; ++a) {
          p.torque_i[a] += extra.torque_i[a];
          p.torque_j[a] += extra.torque_j[a];
        }
        slip_energy += extra.dissipated;
      }
      p.dissipated = slip_energy;
      p.overlap_ratio = overlap / std::min(ri, rj);
      p.elastic = 0.5 * fn * fn / kn + 0.5 * Dot(ft, ft) / kt;
    }
  }



  // The closest point of wall `wl` to p; false where the wall has no point near p (over a hole's
  // centre, on a cylinder's axis).
  static bool Closest(const Wall& wl, const Vec3& p, Vec3* point) {
    switch (wl.kind) {
      case Wall::Kind::kPlate: {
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

  // Wall contacts of sphere s: force and torque on its clump, per-wall forces stored.
  void WallContacts(int64_t s, double dt, Vec3* force, Vec3* torque, double* elastic, double* dissipated,
                    double* work, double* worst_overlap) {
    const int c = static_cast<int>(s / 2);
    const double r = rad[static_cast<std::size_t>(c)];
    const Vec3& p = sx[static_cast<std::size_t>(s)];
    const std::size_t nw = walls.size();
    for (std::size_t k = 0; k < nw; ++k) {
      const Wall& wl = walls[k];
      WallContact& wc = wall_contacts[static_cast<std::size_t>(s) * nw + k];
      wall_force[static_cast<std::size_t>(s) * nw + k] = {0, 0, 0};
      wall_kn[static_cast<std::size_t>(s) * nw + k] = 0.0;
      // Cheap rejection: a plate farther than r along its normal, a cylinder's surface farther than r.
      bool far = false;
      if (wl.kind == Wall::Kind::kPlate) {
        far = std::abs(p[static_cast<std::size_t>(wl.axis)] - wl.position) >= r;
      } else {
        const double ax = wl.kind == Wall::Kind::kStadium ? std::clamp(p[0], wl.cx - wl.length, wl.cx) : wl.cx;
        const double gap_to_wall = wl.radius - std::hypot(p[0] - ax, p[1] - wl.cy);
        far = gap_to_wall >= r || p[2] < wl.z0 - r || p[2] > wl.z1 + r;
      }
      if (far) {
        wc.touching = false;
        continue;
      }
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
      if (!touching || overlap <= 0.0 || dist <= 0.0) {
        wc.touching = false;
        wc.ft = {0, 0, 0};
        continue;
      }
      const Vec3 n = {d[0] / dist, d[1] / dist, d[2] / dist};  // from the wall to the sphere
      const int m = mat[static_cast<std::size_t>(c)];
      const double kn = materials[static_cast<std::size_t>(m)].modulus * r;
      const double fn = kn * overlap;
      const Vec3 cp = {p[0] - n[0] * (r - 0.5 * overlap), p[1] - n[1] * (r - 0.5 * overlap), p[2] - n[2] * (r - 0.5 * overlap)};
      const Vec3 arm = {cp[0] - x[static_cast<std::size_t>(c)][0], cp[1] - x[static_cast<std::size_t>(c)][1],
                        cp[2] - x[static_cast<std::size_t>(c)][2]};
      Vec3 f = {fn * n[0], fn * n[1], fn * n[2]};
      double e = 0.5 * fn * fn / kn;
      if (law.wall_friction > 0.0) {
        const double kt = law.tangential_ratio * kn;
        const Vec3 u = Cross(w[static_cast<std::size_t>(c)], arm);
        Vec3 rel = {wl.velocity[0] - v[static_cast<std::size_t>(c)][0] - u[0],
                    wl.velocity[1] - v[static_cast<std::size_t>(c)][1] - u[1],
                    wl.velocity[2] - v[static_cast<std::size_t>(c)][2] - u[2]};
        const double rn = Dot(rel, n);
        for (int a = 0; a < 3; ++a) rel[a] -= rn * n[a];
        Vec3 ft = wc.touching ? detail::TurnSpring(wc.ft, wc.n, n, w[static_cast<std::size_t>(c)], dt) : Vec3{0, 0, 0};
        for (int a = 0; a < 3; ++a) ft[a] += kt * rel[a] * dt;
        const double limit = law.wall_friction * fn;
        const double len = std::sqrt(Dot(ft, ft));
        if (len > limit) {
          *dissipated += (len - limit) * limit / kt;
          for (double& q2 : ft) q2 *= len > 0 ? limit / len : 0.0;
        }
        wc.ft = ft;
        wc.n = n;
        for (int a = 0; a < 3; ++a) f[a] += ft[a];
        e += 0.5 * Dot(ft, ft) / kt;
      }
      wc.touching = true;
      const Vec3 t = Cross(arm, f);
      for (int a = 0; a < 3; ++a) {
        (*force)[a] += f[a];
        (*torque)[a] += t[a];
      }
      *elastic += e;
      *work += Dot(f, wl.velocity) * dt;
      wall_force[static_cast<std::size_t>(s) * nw + k] = f;
      wall_kn[static_cast<std::size_t>(s) * nw + k] = kn;
      *worst_overlap = std::max(*worst_overlap, overlap / r);
    }
  }

  void Step(double dt, double skin, double alpha, double g) {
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
    if (wall_contacts.size() != spheres() * nw) {
      wall_contacts.assign(spheres() * nw, WallContact{});
      wall_force.assign(spheres() * nw, Vec3{});
      wall_kn.assign(spheres() * nw, 0.0);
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
          const int32_t e = incidence[static_cast<std::size_t>(k)];
          const Pair& p = pairs[static_cast<std::size_t>(e / 2)];
          if (!p.touching) continue;
          const double sign = (e % 2 == 0) ? 1.0 : -1.0;
          const Vec3& tq = (e % 2 == 0) ? p.torque_i : p.torque_j;
          for (int a = 0; a < 3; ++a) {
            f[a] += sign * p.force[a];
            t[a] += tq[a];
          }
          overlap = std::max(overlap, p.overlap_ratio);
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
    // Totals, in fixed blocks of clumps and of pairs: one pass each, the same for any thread count.
    const auto np = static_cast<int64_t>(pairs.size());
    const int64_t clump_blocks = (nc + kBlock - 1) / kBlock;
    const int64_t pair_blocks = (np + kBlock - 1) / kBlock;
    constexpr int kClumpSums = 6;  // damping, friction at walls, boundary work, gravity work, wall elastic, -
    const std::size_t per_block = kClumpSums + 5 * nw;  // then per wall: fx, fy, fz, stiffness, contacts
    block_sums.assign(static_cast<std::size_t>(clump_blocks) * per_block, 0.0);
    pair_sums.assign(static_cast<std::size_t>(pair_blocks) * 3, 0.0);
#pragma omp parallel if (nc > serial_below / 2)
    {
#pragma omp for schedule(static) nowait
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
            for (std::size_t k = 0; k < nw; ++k) {
              const double kn = wall_kn[s * nw + k];
              if (kn <= 0.0) continue;
              double* wk = out + kClumpSums + 5 * k;
              for (int ax = 0; ax < 3; ++ax) wk[ax] -= wall_force[s * nw + k][static_cast<std::size_t>(ax)];
              wk[3] += kn;
              wk[4] += 1.0;
            }
          }
        }
      }
#pragma omp for schedule(static)
      for (int64_t blk = 0; blk < pair_blocks; ++blk) {
        double* out = &pair_sums[static_cast<std::size_t>(blk) * 3];
        for (int64_t k = blk * kBlock; k < std::min(np, (blk + 1) * kBlock); ++k) {
          const Pair& p = pairs[static_cast<std::size_t>(k)];
          if (!p.touching) continue;
          out[0] += p.dissipated;
          out[1] += p.elastic;
          out[2] += 1.0;
        }
      }
    }
    double totals[kClumpSums] = {};
    std::vector<double> wall_totals(5 * nw, 0.0);
    for (int64_t blk = 0; blk < clump_blocks; ++blk) {
      const double* in = &block_sums[static_cast<std::size_t>(blk) * per_block];
      for (int k = 0; k < kClumpSums; ++k) totals[k] += in[k];
      for (std::size_t k = 0; k < 5 * nw; ++k) wall_totals[k] += in[kClumpSums + k];
    }
    double pair_dissipated = 0.0;
    double elastic = 0.0;
    double touching = 0.0;
    for (int64_t blk = 0; blk < pair_blocks; ++blk) {
      pair_dissipated += pair_sums[static_cast<std::size_t>(blk) * 3];
      elastic += pair_sums[static_cast<std::size_t>(blk) * 3 + 1];
      touching += pair_sums[static_cast<std::size_t>(blk) * 3 + 2];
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
      for (int ax = 0; ax < 3; ++ax) load.force[static_cast<std::size_t>(ax)] = wall_totals[5 * k + static_cast<std::size_t>(ax)];
      load.stiffness = wall_totals[5 * k + 3];
      load.contacts = static_cast<int>(wall_totals[5 * k + 4]);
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
      } else {
        wl.cx += wl.velocity[0] * dt;
        wl.cy += wl.velocity[1] * dt;
        wl.z0 += wl.velocity[2] * dt;
        wl.z1 += wl.velocity[2] * dt;
      }
    }
    time += dt;
  }
  double pair_elastic = 0.0;
  std::vector<double> block_sums;
  std::vector<double> pair_sums;
  std::vector<double> clump_elastic, clump_dissipated, clump_damping, clump_work, clump_overlap, clump_moved;
  bool spheres_current = false;  // sx matches the clumps' poses
  double max_moved2 = 0.0;       // largest squared sphere displacement since the last build
};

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
  // L = R I R^T omega.
  const Quat& q = m.q.back();
  const Quat conj = {q[0], -q[1], -q[2], -q[3]};
  Vec3 wb = Rotate(conj, omega);
  wb[0] *= m.mass.back().inertia_axial;
  wb[1] *= m.mass.back().inertia_transverse;
  wb[2] *= m.mass.back().inertia_transverse;
  m.L.push_back(Rotate(q, wb));
  m.w.push_back(omega);
  m.sx.resize(2 * m.x.size());
  m.sx_at_build.clear();  // forces a rebuild
  m.spheres_current = false;
  m.wall_contacts.clear();
  return static_cast<int>(m.x.size()) - 1;
}

int World::AddWall(const Wall& wall) {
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
    r.force_on_i = p.force;
    r.tangential_on_i = p.ft;
    r.overlap = p.overlap_ratio * std::min(m.rad[static_cast<std::size_t>(r.clump_i)], m.rad[static_cast<std::size_t>(r.clump_j)]);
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
    const double k = std::max(0.5 * (e_own + e_max) * r, e_own * r);
    dt = std::min(dt, std::sqrt(m_eff / k));
  }
  return safety * dt;
}

}  // namespace dem
