#include "dem/physics.hpp"

#include <cmath>
#include <functional>
#include <stdexcept>

namespace dem {
namespace {

class RollingResistance : public PhysicsModule {
 public:
  RollingResistance(double coefficient, double stiffness_ratio) : mu_r_(coefficient), beta_(stiffness_ratio) {}
  const std::string& name() const override { return name_; }
  bool HasContactHook() const override { return true; }
  void ContactHook(const ContactKinematics& k, std::array<double, 3>* m, ContactExtra* extra) const override {
    // Relative rolling: the part of omega_j - omega_i perpendicular to the normal.
    std::array<double, 3> w{};
    double wn = 0.0;
    for (int a = 0; a < 3; ++a) {
      w[a] = k.omega_j[a] - k.omega_i[a];
      wn += w[a] * k.normal[a];
    }
    for (int a = 0; a < 3; ++a) w[a] -= wn * k.normal[a];
    const double kr = beta_ * k.kt * k.radius_ij * k.radius_ij;
    // Keep the stored moment in the tangent plane, then add the elastic increment.
    double mn = 0.0;
    for (int a = 0; a < 3; ++a) mn += (*m)[a] * k.normal[a];
    double norm2 = 0.0;
    for (int a = 0; a < 3; ++a) {
      (*m)[a] += -(mn * k.normal[a]) + kr * w[a] * k.dt;  // moment on i, resisting i's rolling relative to j
      norm2 += (*m)[a] * (*m)[a];
    }
    const double limit = mu_r_ * k.radius_ij * k.normal_force;
    const double norm = std::sqrt(norm2);
    if (norm > limit && norm > 0.0) {
      extra->dissipated += (norm - limit) * limit / kr;
      for (double& v : *m) v *= limit / norm;
    }
    for (int a = 0; a < 3; ++a) {
      extra->torque_i[a] += (*m)[a];
      extra->torque_j[a] -= (*m)[a];
    }
  }

 private:
  std::string name_ = "rolling_resistance";
  double mu_r_;
  double beta_;
};

// A module that acts through the contact law alone.
class LawModule : public PhysicsModule {
 public:
  LawModule(std::string name, std::function<void(ContactLaw*)> configure)
      : name_(std::move(name)), configure_(std::move(configure)) {}
  const std::string& name() const override { return name_; }
  void Configure(ContactLaw* law) const override { configure_(law); }

 private:
  std::string name_;
  std::function<void(ContactLaw*)> configure_;
};

}  // namespace

const std::vector<ModuleInfo>& PhysicsCatalogue() {
  static const std::vector<ModuleInfo> catalogue = {
      {"rolling_resistance",
       "a rolling moment at each contact resists the grains' relative rotation, elastic up to mu_r R F_n "
       "(grain angularity that two-sphere clumps lack)",
       {{"mu_r", 0.1, "", 0.0, 0.5, false}, {"stiffness_ratio", 1.0, "", 0.1, 10.0, true}},
       "higher peak and residual shear stress, more dilation, a thicker band; grains in the band turn less"},
      {"wall_friction",
       "Coulomb friction mu_w between the grains and every wall of the box, the upper box's included as the "
       "soil rises (the base walls are lubricated)",
       {{"mu_w", 0.2, "", 0.0, 0.7, false}},
       "soil near the walls lags the centre (near-wall versus centre contrast in displacement and shear strain), "
       "less dilation, more vertical force on the upper box's walls, a slightly higher measured shear stress"},
      {"pause_relaxation",
       "while the drive is paused for a scan, the tangential contact forces creep away with relaxation time "
       "tau (contact creep; tau in the simulation's time, whose pauses are milliseconds)",
       {{"tau_ms", 5.0, "ms", 0.3, 100.0, true, -1}},
       "the shear stress drops during every scan pause (the more, the shorter tau), then recovers on reloading; "
       "a little compaction at the pauses; the fields barely change"},
      {"asperity_wear",
       "contact friction softens with the sliding work a grain has done: mu (1 - softening (1 - exp(-W / W0))), "
       "as asperities wear and surfaces polish",
       {{"softening", 0.3, "", 0.0, 0.8, false}, {"work_mj", 0.05, "mJ", 0.001, 10.0, true, -1}},
       "post-peak softening: the residual shear stress falls below the peak by more, dilation stops earlier, "
       "the band narrows and its strain grows in the later increments"},
      {"hertz_compliance",
       "non-linear (Hertz-Mindlin type) contact compliance, F_n proportional to delta^(3/2) and k_t to "
       "sqrt(delta), equal to the linear spring at the overlap overlap_ref R (soft rubber grains)",
       {{"overlap_ref", 0.01, "", 0.001, 0.3, true}},
       "a softer start (lower initial slope of the shear stress curve) and more compression under the normal "
       "stress for soft grains (tire chips), little change for sand"},
      {"platen_tilt",
       "the top platen turns about the axis across the shear direction under the moment of the contact "
       "forces, against the stiffness k_theta, instead of being held level",
       {{"stiffness_nm_per_rad", 5.0, "N m/rad", 0.1, 1000.0, true, -1}},
       "left-right asymmetry along x: the platen rises at the leading side, the volumetric strain and the "
       "vertical displacement differ between the box's two ends; a slightly lower peak"},
  };
  return catalogue;
}

const ModuleInfo* FindModule(const std::string& name) {
  for (const ModuleInfo& m : PhysicsCatalogue()) {
    if (m.name == name) return &m;
  }
  return nullptr;
}

std::vector<std::unique_ptr<PhysicsModule>> MakeModules(
    const std::map<std::string, std::map<std::string, double>>& config) {
  std::vector<std::unique_ptr<PhysicsModule>> out;
  for (const auto& [name, given] : config) {
    const ModuleInfo* info = FindModule(name);
    if (info == nullptr) {
      std::string allowed;
      for (const ModuleInfo& m : PhysicsCatalogue()) allowed += (allowed.empty() ? "" : ", ") + m.name;
      throw std::invalid_argument("unknown physics module '" + name + "' (allowed: " + allowed + ")");
    }
    std::map<std::string, double> p;
    for (const ModuleParameter& q : info->parameters) p[q.name] = q.value;
    p["enabled"] = 1.0;  // a module named in the config is on unless it says enabled = false
    for (const auto& [key, value] : given) {
      if (p.count(key) == 0) {
        std::string allowed = "enabled";
        for (const auto& q : info->parameters) allowed += ", " + q.name;
        throw std::invalid_argument("physics." + name + ": unknown parameter '" + key + "' (allowed: " + allowed + ")");
      }
      if (!std::isfinite(value)) throw std::invalid_argument("physics." + name + "." + key + " must be finite");
      p[key] = value;
    }
    if (p["enabled"] == 0.0) continue;
    // Values outside what is physical are refused; the plausible range is advice (a fit stays in it).
    const auto require = [&name](bool ok, const std::string& what) {
      if (!ok) throw std::invalid_argument("physics." + name + ": " + what);
    };
    if (name == "rolling_resistance") {
      require(p["mu_r"] >= 0.0 && p["stiffness_ratio"] > 0.0, "mu_r must be >= 0 and stiffness_ratio > 0");
      out.push_back(std::make_unique<RollingResistance>(p["mu_r"], p["stiffness_ratio"]));
    } else if (name == "wall_friction") {
      const double mu = p["mu_w"];
      require(mu >= 0.0 && mu < 2.0, "mu_w must be in [0, 2)");
      out.push_back(std::make_unique<LawModule>(name, [mu](ContactLaw* law) { law->wall_friction = mu; }));
    } else if (name == "pause_relaxation") {
      const double tau = p["tau_ms"] * 1e-3;
      require(tau > 0.0, "tau_ms must be > 0");
      out.push_back(std::make_unique<LawModule>(name, [tau](ContactLaw* law) { law->pause_relaxation_rate = 1.0 / tau; }));
    } else if (name == "asperity_wear") {
      const double s = p["softening"];
      const double w0 = p["work_mj"] * 1e-3;
      require(s >= 0.0 && s < 1.0 && w0 > 0.0, "softening must be in [0, 1) and work_mj > 0");
      out.push_back(std::make_unique<LawModule>(name, [s, w0](ContactLaw* law) {
        law->wear_softening = s;
        law->wear_work_j = w0;
      }));
    } else if (name == "hertz_compliance") {
      const double ref = p["overlap_ref"];
      require(ref > 0.0 && ref <= 1.0, "overlap_ref must be in (0, 1]");
      out.push_back(std::make_unique<LawModule>(name, [ref](ContactLaw* law) { law->hertz_overlap_ref = ref; }));
    } else if (name == "platen_tilt") {
      const double k = p["stiffness_nm_per_rad"];
      require(k > 0.0, "stiffness_nm_per_rad must be > 0");
      out.push_back(std::make_unique<LawModule>(name, [k](ContactLaw* law) { law->platen_tilt_stiffness = k; }));
    }
  }
  return out;
}

}  // namespace dem
