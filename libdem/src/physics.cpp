#include "dem/physics.hpp"

#include <cmath>
#include <stdexcept>

namespace dem {
namespace {

constexpr double kPi = 3.14159265358979323846;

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

class WallFriction : public PhysicsModule {
 public:
  explicit WallFriction(double angle_deg) : angle_deg_(angle_deg) {}
  const std::string& name() const override { return name_; }
  void Configure(ContactLaw* law) const override { law->wall_friction = std::tan(angle_deg_ * kPi / 180.0); }

 private:
  std::string name_ = "wall_friction";
  double angle_deg_;
};

}  // namespace

const std::vector<ModuleInfo>& PhysicsCatalogue() {
  static const std::vector<ModuleInfo> catalogue = {
      {"rolling_resistance",
       "a rolling moment at each contact resists relative rotation, elastic up to mu_r R F_n (grain angularity)",
       {{"coefficient", 0.1}, {"stiffness_ratio", 1.0}}},
      {"wall_friction", "Coulomb friction between the grains and the box walls (the base walls are lubricated)",
       {{"friction_deg", 10.0}}},
  };
  return catalogue;
}

std::vector<std::unique_ptr<PhysicsModule>> MakeModules(
    const std::map<std::string, std::map<std::string, double>>& config) {
  std::vector<std::unique_ptr<PhysicsModule>> out;
  for (const auto& [name, given] : config) {
    const ModuleInfo* info = nullptr;
    for (const ModuleInfo& m : PhysicsCatalogue()) {
      if (m.name == name) info = &m;
    }
    if (info == nullptr) {
      std::string allowed;
      for (const ModuleInfo& m : PhysicsCatalogue()) allowed += (allowed.empty() ? "" : ", ") + m.name;
      throw std::invalid_argument("unknown physics module '" + name + "' (allowed: " + allowed + ")");
    }
    std::map<std::string, double> p(info->parameters.begin(), info->parameters.end());
    p["enabled"] = 0.0;
    for (const auto& [key, value] : given) {
      if (p.count(key) == 0) {
        std::string allowed = "enabled";
        for (const auto& q : info->parameters) allowed += ", " + q.first;
        throw std::invalid_argument("physics." + name + ": unknown parameter '" + key + "' (allowed: " + allowed + ")");
      }
      p[key] = value;
    }
    if (p["enabled"] == 0.0) continue;
    if (name == "rolling_resistance") {
      if (!(p["coefficient"] >= 0.0) || !(p["stiffness_ratio"] > 0.0)) {
        throw std::invalid_argument("physics.rolling_resistance: coefficient must be >= 0 and stiffness_ratio > 0");
      }
      out.push_back(std::make_unique<RollingResistance>(p["coefficient"], p["stiffness_ratio"]));
    } else if (name == "wall_friction") {
      if (!(p["friction_deg"] >= 0.0 && p["friction_deg"] < 90.0)) {
        throw std::invalid_argument("physics.wall_friction: friction_deg must be in [0, 90)");
      }
      out.push_back(std::make_unique<WallFriction>(p["friction_deg"]));
    }
  }
  return out;
}

}  // namespace dem
