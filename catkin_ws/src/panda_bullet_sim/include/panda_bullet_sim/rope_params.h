// Parameters of the simulated rope, its table and the scripted action; read from YAML with
// key=value overrides. Every key is checked: an unknown key or an out-of-range value throws
// std::invalid_argument naming the key and the value.
#pragma once

#include <string>
#include <vector>

namespace panda_bullet_sim {

struct RopeParams {
  // Rope
  double length_m = 1.0;            ///< rest length, metres (datasets use 0.63 to 1.25)
  double radius_m = 0.006;          ///< radius, metres (collision margin and rendering)
  double mass_kg = 0.1;             ///< total mass, kilograms
  int num_nodes = 65;               ///< simulation nodes (>= 65; the state is always 65 points)
  double linear_stiffness = 1.0;    ///< Bullet kLST of the structural links, [0, 1]
  double bending_stiffness = 0.06;  ///< Bullet kLST of the links between nodes i and i+2, [0, 1]
  double damping = 0.05;            ///< Bullet kDP, [0, 1]
  /// Share of a sliding node's motion that its contact with the table removes in each solver
  /// iteration, [0, 1]: 0 is frictionless, 1 sticks (Bullet's kDF is 1 - friction).
  double friction = 0.1;
  int solver_iterations = 8;  ///< Bullet position-solver iterations per step
  /// Bullet kKHR, [0, 1]: how much of a node's penetration into the table one iteration undoes.
  /// At 0.1 (Bullet's default) nodes sank through in 3 of 5 seeded runs of 150 actions; from
  /// 0.3 on the rope bounces on the table and does not settle.
  double contact_hardness = 0.2;
  // World
  double workspace_m = 1.0;        ///< side of the square workspace centred on the table origin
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
