// Parameters of the simulated rope, its table and the scripted action; read from YAML with
// key=value overrides. Every key is checked: an unknown key or an out-of-range value throws
// std::invalid_argument naming the key and the value.
#pragma once

#include <string>
#include <vector>

namespace panda_bullet_sim {

struct RopeParams {
  // Rope: physical properties, SI units (defaults: a 12 mm braided cotton or nylon rope; the
  // package README says where each number comes from).
  double length_m = 1.0;                 ///< rest length, m (datasets use 0.63 to 1.25)
  double radius_m = 0.006;               ///< radius, m (contact margin and rendering)
  double linear_density_kg_per_m = 0.1;  ///< mass per metre of rope, kg/m
  double bending_stiffness_nm2 = 5e-4;   ///< bending stiffness EI, N m^2
  double friction_coefficient = 0.4;     ///< Coulomb friction coefficient against the table
  double damping_per_s = 10.0;           ///< velocity damping rate, 1/s (v decays as e^(-c t))
  // Numerics
  int num_nodes = 65;  ///< simulation nodes (>= 65; the state is always 65 points)
  /// Bullet steps per time_step_s; each applies the bending and friction forces once.
  int substeps = 2;
  // World
  double workspace_m = 1.0;        ///< side of the square workspace centred on the table origin
  double table_size_m = 2.0;       ///< side of the square table top centred on the table origin, m
  double time_step_s = 1.0 / 240;  ///< physics step, seconds
  // Scripted action (grasp, lift, move, lower, release, settle)
  double grasp_height_m = 0.02;     ///< lift of the grasped node above its resting height
  double max_speed_mps = 0.25;      ///< peak gripper speed on every leg, m/s
  double dwell_s = 0.1;             ///< time the lowered node is held before release, seconds
  double max_displacement_m = 0.2;  ///< larger planar displacements are rejected, metres
  double settle_speed_mps = 0.01;   ///< settled when every node is slower than this, m/s
  double settle_timeout_s = 2.0;    ///< longest settling, seconds (then it stops settling)
  double max_stretch = 0.05;        ///< relative stretch of the rope that counts as unstable

  /// Throws std::invalid_argument naming the first parameter out of its range.
  void validate() const;
  /// Sets one parameter from text ("length_m", "0.8"). Throws for an unknown key or bad value.
  void set(const std::string& key, const std::string& value);
  /// Every key with its current value, in declaration order ("key: value" lines as YAML).
  std::string toYaml() const;
  /// Names of all keys.
  static std::vector<std::string> keys();
};

/// Reads a YAML mapping of parameter names to values (missing keys keep their defaults), then
/// applies `overrides` ("key=value"), then validates. Throws std::invalid_argument (bad key,
/// value or file) naming the file, the key and the value.
RopeParams loadRopeParams(const std::string& yaml_file,
                          const std::vector<std::string>& overrides = {});

}  // namespace panda_bullet_sim
