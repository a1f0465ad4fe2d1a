#include "panda_bullet_sim/rope_params.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

namespace panda_bullet_sim {
namespace {

// One table of every parameter: name, a reference to the field (double or int), its range.
struct Field {
  const char* name;
  double* real = nullptr;
  int* integer = nullptr;
  double low;
  double high;
};

std::vector<Field> fields(RopeParams& p) {
  constexpr double kInf = INFINITY;
  return {
      {"length_m", &p.length_m, nullptr, 0.05, 5.0},
      {"radius_m", &p.radius_m, nullptr, 0.0005, 0.05},
      {"linear_density_kg_per_m", &p.linear_density_kg_per_m, nullptr, 1e-4, 100.0},
      {"bending_stiffness_nm2", &p.bending_stiffness_nm2, nullptr, 0.0, 1.0},
      {"friction_coefficient", &p.friction_coefficient, nullptr, 0.0, 5.0},
      {"damping_per_s", &p.damping_per_s, nullptr, 0.0, 1000.0},
      {"num_nodes", nullptr, &p.num_nodes, 65, 1025},
      {"substeps", nullptr, &p.substeps, 1, 100},
      {"workspace_m", &p.workspace_m, nullptr, 0.1, 10.0},
      {"table_size_m", &p.table_size_m, nullptr, 0.05, 100.0},
      {"time_step_s", &p.time_step_s, nullptr, 1e-5, 0.02},
      {"grasp_height_m", &p.grasp_height_m, nullptr, 0.0, 0.5},
      {"max_speed_mps", &p.max_speed_mps, nullptr, 1e-3, 2.0},
      {"dwell_s", &p.dwell_s, nullptr, 0.0, 5.0},
      {"max_displacement_m", &p.max_displacement_m, nullptr, 1e-3, 2.0},
      {"settle_speed_mps", &p.settle_speed_mps, nullptr, 1e-5, 1.0},
      {"settle_timeout_s", &p.settle_timeout_s, nullptr, 0.0, 60.0},
      {"max_stretch", &p.max_stretch, nullptr, 1e-3, kInf},
  };
}

std::string text(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

}  // namespace

void RopeParams::validate() const {
  RopeParams copy = *this;
  for (const Field& f : fields(copy)) {
    const double v = f.real ? *f.real : static_cast<double>(*f.integer);
    if (!(v >= f.low && v <= f.high))
      throw std::invalid_argument("rope parameter " + std::string(f.name) + " is " + text(v) +
                                  ", expected " + text(f.low) + " to " + text(f.high));
  }
}

void RopeParams::set(const std::string& key, const std::string& value) {
  for (const Field& f : fields(*this)) {
    if (key != f.name) continue;
    std::size_t used = 0;
    try {
      if (f.real) {
        const double v = std::stod(value, &used);
        if (used == value.size()) *f.real = v;
      } else {
        const int v = std::stoi(value, &used);
        if (used == value.size()) *f.integer = v;
      }
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != value.size() || value.empty())
      throw std::invalid_argument("rope parameter " + key + " is '" + value + "', expected " +
                                  (f.real ? "a number" : "an integer"));
    return;
  }
  std::string known;
  for (const std::string& k : keys()) known += (known.empty() ? "" : ", ") + k;
  throw std::invalid_argument("unknown rope parameter '" + key + "' (known: " + known + ")");
}

std::string RopeParams::toYaml() const {
  RopeParams copy = *this;
  std::ostringstream out;
  out.precision(17);
  for (const Field& f : fields(copy)) {
    out << f.name << ": ";
    if (f.real)
      out << *f.real;
    else
      out << *f.integer;
    out << "\n";
  }
  return out.str();
}

std::vector<std::string> RopeParams::keys() {
  RopeParams p;
  std::vector<std::string> names;
  for (const Field& f : fields(p)) names.emplace_back(f.name);
  return names;
}

RopeParams loadRopeParams(const std::string& yaml_file, const std::vector<std::string>& overrides) {
  RopeParams params;
  if (!yaml_file.empty()) {
    YAML::Node root;
    try {
      root = YAML::LoadFile(yaml_file);
    } catch (const YAML::Exception& error) {
      throw std::invalid_argument("cannot read rope parameters from " + yaml_file + ": " +
                                  error.what());
    }
    if (!root.IsNull() && !root.IsMap())
      throw std::invalid_argument(yaml_file + " is not a mapping of rope parameters");
    for (const auto& entry : root) {
      const std::string key = entry.first.as<std::string>();
      if (!entry.second.IsScalar())
        throw std::invalid_argument(yaml_file + ": rope parameter " + key + " is not a scalar");
      try {
        params.set(key, entry.second.as<std::string>());
      } catch (const std::invalid_argument& error) {
        throw std::invalid_argument(yaml_file + ": " + error.what());
      }
    }
  }
  for (const std::string& o : overrides) {
    const auto eq = o.find('=');
    if (eq == std::string::npos)
      throw std::invalid_argument("override '" + o + "' is not of the form key=value");
    params.set(o.substr(0, eq), o.substr(eq + 1));
  }
  params.validate();
  return params;
}

}  // namespace panda_bullet_sim
