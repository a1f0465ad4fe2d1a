# Default rope, table and action parameters of panda_bullet_sim (units in the names).
# Any key may be left out (it keeps the default in rope_params.h) or overridden on the command
# line with --set key=value. Lengths in metres, times in seconds, speeds in m/s.
length_m: 1.0
radius_m: 0.006
mass_kg: 0.1
num_nodes: 65
linear_stiffness: 1.0
bending_stiffness: 0.06
damping: 0.05
friction: 0.1
solver_iterations: 8
contact_hardness: 0.2
workspace_m: 1.0
time_step_s: 0.004166666666666667
grasp_height_m: 0.02
max_speed_mps: 0.25
dwell_s: 0.1
max_displacement_m: 0.2
settle_speed_mps: 0.01
settle_timeout_s: 2.0
max_stretch: 0.05
