#include "dem/config.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "dem/physics.hpp"
#include "detail/toml_file.hpp"

namespace dem {
namespace {

// One settable key: its section, name, and how to set it from a number, a string or a list.
struct Key {
  std::string section;  // "" for the top level
  std::string name;
  std::function<void(const toml::node&, const std::string& where)> set;
};

double AsNumber(const toml::node& n, const std::string& where) {
  if (auto v = n.value<double>()) return *v;
  throw ConfigError(where + ": expected a number");
}

std::vector<Key> Keys(SimulationConfig* c) {
  std::vector<Key> keys;
  const auto number = [&keys](const std::string& section, const std::string& name, double* target) {
    keys.push_back({section, name, [target](const toml::node& n, const std::string& w) { *target = AsNumber(n, w); }});
  };
  keys.push_back({"", "seed", [c](const toml::node& n, const std::string& w) {
                    const double v = AsNumber(n, w);
                    if (!(v >= 0) || v != std::floor(v)) throw ConfigError(w + ": expected a whole number >= 0");
                    c->seed = static_cast<uint64_t>(v);
                  }});
  keys.push_back({"", "threads", [c](const toml::node& n, const std::string& w) {
                    c->threads = static_cast<int>(AsNumber(n, w));
                  }});
  const char* material_sections[2] = {"sand", "tire"};
  for (int m = 0; m < 2; ++m) {
    MaterialConfig* mat = &c->materials[static_cast<std::size_t>(m)];
    const std::string s = material_sections[m];
    number(s, "density_g_cm3", &mat->density_g_cm3);
    number(s, "diameter_mm", &mat->diameter_mm);
    number(s, "grading", &mat->grading);
    number(s, "angularity", &mat->angularity);
    number(s, "friction_deg", &mat->friction_deg);
    number(s, "stiffness_modulus_pa", &mat->stiffness_modulus_pa);
  }
  number("mixture", "tire_fraction", &c->tire_fraction);
  keys.push_back({"box", "kind", [c](const toml::node& n, const std::string& w) {
                    const auto v = n.value<std::string>();
                    if (v && *v == "square") {
                      c->box.kind = BoxKind::kSquare;
                    } else if (v && *v == "cylinder") {
                      c->box.kind = BoxKind::kCylinder;
                    } else {
                      throw ConfigError(w + ": expected \"square\" or \"cylinder\"");
                    }
                  }});
  number("box", "width_mm", &c->box.width_mm);
  number("box", "depth_mm", &c->box.depth_mm);
  number("box", "lower_height_mm", &c->box.lower_height_mm);
  number("box", "upper_height_mm", &c->box.upper_height_mm);
  number("box", "gap_mm", &c->box.gap_mm);
  keys.push_back({"box", "upper_box", [c](const toml::node& n, const std::string& w) {
                    const auto v = n.value<std::string>();
                    if (!v || (*v != "floating" && *v != "fixed")) throw ConfigError(w + ": expected \"floating\" or \"fixed\"");
                    c->box.upper_box = *v;
                  }});
  number("shear", "normal_stress_kpa", &c->shear.normal_stress_kpa);
  number("shear", "distance_mm", &c->shear.distance_mm);
  number("shear", "velocity_mm_s", &c->shear.velocity_mm_s);
  number("shear", "pause_s", &c->shear.pause_s);
  number("shear", "sample_every_mm", &c->shear.sample_every_mm);
  keys.push_back({"shear", "scan_points_mm", [c](const toml::node& n, const std::string& w) {
                    const toml::array* a = n.as_array();
                    std::vector<double> points;
                    if (a == nullptr && n.is_number()) {
                      points.push_back(AsNumber(n, w));  // one scan point
                    } else if (a == nullptr) {
                      // From --set: a comma-separated list in a string.
                      const auto text = n.value<std::string>();
                      if (!text) throw ConfigError(w + ": expected a list of numbers");
                      std::stringstream ss(*text);
                      std::string item;
                      while (std::getline(ss, item, ',')) {
                        try {
                          points.push_back(std::stod(item));
                        } catch (const std::exception&) {
                          throw ConfigError(w + ": '" + item + "' is not a number");
                        }
                      }
                    } else {
                      for (const auto& e : *a) points.push_back(AsNumber(e, w));
                    }
                    c->shear.scan_points_mm = points;
                  }});
  number("packing", "void_ratio", &c->packing.void_ratio);
  number("packing", "friction_deg", &c->packing.friction_deg);
  number("packing", "jitter_mm", &c->packing.jitter_mm);
  keys.push_back({"packing", "from", [c](const toml::node& n, const std::string& w) {
                    const auto v = n.value<std::string>();
                    if (!v || !n.is_string()) throw ConfigError(w + ": expected a file name (a states CSV)");
                    c->packing.from = *v;
                  }});
  number("numerics", "time_step_safety", &c->numerics.time_step_safety);
  number("numerics", "damping", &c->numerics.damping);
  number("numerics", "gravity", &c->numerics.gravity);
  number("numerics", "verlet_skin", &c->numerics.verlet_skin);
  number("numerics", "max_overlap", &c->numerics.max_overlap);
  number("numerics", "parallel_threshold", &c->numerics.parallel_threshold);
  for (const ModuleInfo& m : PhysicsCatalogue()) {
    const std::string s = "physics." + m.name;
    std::vector<std::string> params = {"enabled"};
    for (const auto& p : m.parameters) params.push_back(p.name);
    for (const std::string& p : params) {
      keys.push_back({s, p, [c, name = m.name, p](const toml::node& n, const std::string& w) {
                        double v = 0.0;
                        if (auto b = n.value<bool>(); b && n.is_boolean()) {
                          v = *b ? 1.0 : 0.0;
                        } else {
                          v = AsNumber(n, w);
                        }
                        c->physics.modules[name][p] = v;
                      }});
    }
  }
  return keys;
}

std::string Allowed(const std::vector<Key>& keys, const std::string& section) {
  std::string out;
  for (const Key& k : keys) {
    if (k.section == section) out += (out.empty() ? "" : ", ") + k.name;
  }
  // Sections nested under this one.
  for (const Key& k : keys) {
    if (k.section.size() > section.size() && k.section.rfind(section.empty() ? "" : section + ".", 0) == 0) {
      const std::string rest = k.section.substr(section.empty() ? 0 : section.size() + 1);
      const std::string first = rest.substr(0, rest.find('.'));
      if (out.find("[" + first + "]") == std::string::npos) out += (out.empty() ? "" : ", ") + ("[" + first + "]");
    }
  }
  return out;
}

void Apply(const toml::table& table, const std::string& section, const std::vector<Key>& keys,
           const std::string& origin) {
  for (const auto& [name, node] : table) {
    const std::string key(name.str());
    const std::string full = section.empty() ? key : section + "." + key;
    if (const toml::table* sub = node.as_table()) {
      bool known = false;
      for (const Key& k : keys) known = known || k.section == full || k.section.rfind(full + ".", 0) == 0;
      if (!known) {
        throw ConfigError(origin + ": unknown section [" + full + "] (allowed here: " + Allowed(keys, section) + ")");
      }
      Apply(*sub, full, keys, origin);
      continue;
    }
    const Key* found = nullptr;
    for (const Key& k : keys) {
      if (k.section == section && k.name == key) found = &k;
    }
    if (found == nullptr) {
      throw ConfigError(origin + ": unknown key '" + full + "' (allowed" + (section.empty() ? "" : " in [" + section + "]") +
                        ": " + Allowed(keys, section) + ")");
    }
    found->set(node, origin + ": " + full);
  }
}

void ApplyOverride(const std::string& text, const std::vector<Key>& keys) {
  const auto eq = text.find('=');
  if (eq == std::string::npos) throw ConfigError("--set " + text + ": expected key=value");
  const std::string full = text.substr(0, eq);
  const std::string value = text.substr(eq + 1);
  const auto dot = full.rfind('.');
  const std::string section = dot == std::string::npos ? "" : full.substr(0, dot);
  const std::string name = dot == std::string::npos ? full : full.substr(dot + 1);
  for (const Key& k : keys) {
    if (k.section != section || k.name != name) continue;
    // The value as TOML would read it: a number, a boolean, or else a string.
    toml::table parsed;
    try {
      parsed = toml::parse("v = " + value);
    } catch (const toml::parse_error&) {
      parsed = toml::table{{"v", value}};
    }
    k.set(*parsed.get("v"), "--set " + full);
    return;
  }
  std::string all;
  for (const Key& k : keys) all += (all.empty() ? "" : ", ") + (k.section.empty() ? k.name : k.section + "." + k.name);
  throw ConfigError("--set: unknown key '" + full + "' (allowed: " + all + ")");
}

}  // namespace

const char* ToString(BoxKind kind) { return kind == BoxKind::kSquare ? "square" : "cylinder"; }

SimulationConfig DefaultConfig() {
  SimulationConfig c;
  MaterialConfig sand;
  sand.name = "sand";
  MaterialConfig tire;
  tire.name = "tire";
  tire.density_g_cm3 = 1.15;
  tire.diameter_mm = 2.04;
  tire.friction_deg = 10.0;
  tire.stiffness_modulus_pa = 1.12e7;
  c.materials = {sand, tire};
  return c;
}

namespace {

// `folder`: where a relative packing.from in the text is taken from (an override's is the caller's).
SimulationConfig Parse(const std::string& text, const std::string& origin,
                       const std::vector<std::string>& overrides, const std::filesystem::path& folder) {
  SimulationConfig c = DefaultConfig();
  const std::vector<Key> keys = Keys(&c);
  const toml::table table = detail::ParseToml(text, origin);
  Apply(table, "", keys, origin);
  if (!c.packing.from.empty() && std::filesystem::path(c.packing.from).is_relative()) {
    c.packing.from = (folder / c.packing.from).lexically_normal().string();
  }
  for (const std::string& o : overrides) ApplyOverride(o, keys);
  std::string why;
  if (!c.IsValid(&why)) throw ConfigError(origin + ": " + why);
  return c;
}

}  // namespace

SimulationConfig ParseConfig(const std::string& text, const std::string& origin,
                             const std::vector<std::string>& overrides) {
  return Parse(text, origin, overrides, {});
}

SimulationConfig LoadConfig(const std::string& path, const std::vector<std::string>& overrides) {
  return Parse(detail::ReadTextFile(path), path, overrides, std::filesystem::path(path).parent_path());
}

bool SimulationConfig::IsValid(std::string* why) const {
  const auto fail = [why](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (materials.size() != 2) return fail("two materials are needed (sand, tire)");
  for (const MaterialConfig& m : materials) {
    const std::string s = "[" + m.name + "] ";
    if (!(m.density_g_cm3 > 0)) return fail(s + "density_g_cm3 must be > 0");
    if (!(m.diameter_mm > 0)) return fail(s + "diameter_mm must be > 0");
    if (!(m.grading >= 0 && m.grading < 0.5)) return fail(s + "grading must be in [0, 0.5)");
    if (!(m.angularity >= 0 && m.angularity <= 1)) return fail(s + "angularity must be in [0, 1]");
    if (!(m.friction_deg >= 0 && m.friction_deg < 90)) return fail(s + "friction_deg must be in [0, 90)");
    if (!(m.stiffness_modulus_pa > 0)) return fail(s + "stiffness_modulus_pa must be > 0");
  }
  if (!(tire_fraction >= 0 && tire_fraction <= 1)) return fail("[mixture] tire_fraction must be in [0, 1]");
  if (!(box.width_mm > 0 && box.depth_mm > 0 && box.lower_height_mm > 0 && box.upper_height_mm > 0)) {
    return fail("[box] sizes must be > 0");
  }
  if (!(box.gap_mm >= 0)) return fail("[box] gap_mm must be >= 0");
  double dmax = 0;
  for (const MaterialConfig& m : materials) dmax = std::max(dmax, m.diameter_mm * (1 + m.grading));
  if (box.gap_mm >= dmax * (1 - 0.5)) {
    return fail("[box] gap_mm must be well under the grain size (grains would fall through it)");
  }
  if (std::min(box.width_mm, box.kind == BoxKind::kSquare ? box.depth_mm : box.width_mm) < 4 * dmax) {
    return fail("[box] the box must be at least four grains wide");
  }
  if (!(shear.normal_stress_kpa > 0)) return fail("[shear] normal_stress_kpa must be > 0");
  if (!(shear.distance_mm >= 0)) return fail("[shear] distance_mm must be >= 0");
  if (!(shear.velocity_mm_s > 0)) return fail("[shear] velocity_mm_s must be > 0");
  if (!(shear.pause_s >= 0)) return fail("[shear] pause_s must be >= 0");
  if (!(shear.sample_every_mm > 0 && shear.sample_every_mm <= 0.05)) {
    return fail("[shear] sample_every_mm must be in (0, 0.05]");
  }
  for (std::size_t k = 0; k < shear.scan_points_mm.size(); ++k) {
    const double p = shear.scan_points_mm[k];
    if (!(p >= 0 && p <= shear.distance_mm + 1e-9)) return fail("[shear] scan points must lie in 0..distance_mm");
    if (k > 0 && !(p > shear.scan_points_mm[k - 1])) return fail("[shear] scan points must increase");
  }
  if (shear.scan_points_mm.size() > 26) return fail("[shear] at most 26 scan points (A-Z)");
  if (!(packing.void_ratio >= 0.3 && packing.void_ratio <= 2.0)) {
    return fail("[packing] void_ratio " + std::to_string(packing.void_ratio) +
                " cannot be packed (clumps of two spheres reach about 0.35 at the densest; allowed 0.3..2)");
  }
  if (!(packing.friction_deg >= 0 && packing.friction_deg < 90)) return fail("[packing] friction_deg must be in [0, 90)");
  if (!(packing.jitter_mm >= 0 && packing.jitter_mm <= 0.5)) {
    return fail("[packing] jitter_mm must be in [0, 0.5]");
  }
  if (!(numerics.time_step_safety > 0 && numerics.time_step_safety <= 2.0)) {
    return fail("[numerics] time_step_safety must be in (0, 2] (above 0.3 a run may go unstable)");
  }
  if (!(numerics.damping >= 0 && numerics.damping < 1)) return fail("[numerics] damping must be in [0, 1)");
  if (!(numerics.verlet_skin > 0 && numerics.verlet_skin <= 1)) return fail("[numerics] verlet_skin must be in (0, 1]");
  if (!(numerics.max_overlap > 0 && numerics.max_overlap < 1.0)) return fail("[numerics] max_overlap must be in (0, 1)");
  if (threads < 0) return fail("threads must be >= 0");
  if (!(numerics.parallel_threshold >= 0)) return fail("[numerics] parallel_threshold must be >= 0");
  try {
    MakeModules(physics.modules);
  } catch (const std::invalid_argument& e) {
    return fail(e.what());
  }
  return true;
}

}  // namespace dem
