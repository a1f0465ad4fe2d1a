# Rope parameters identified by identify_sim_params from runs/sysid/bags/trial_11.bag
# (searched: bending_stiffness_nm2, friction_coefficient, damping_per_s, linear_density_kg_per_m, radius_m). Takes --params of generate_dataset, bench_sim,
# replay_motion and sim_node's ~rope_params.
length_m: 1
radius_m: 0.006134264974605455
linear_density_kg_per_m: 0.06730537389751653
bending_stiffness_nm2: 0.0010577558720422271
friction_coefficient: 0.3156190064286636
damping_per_s: 4.788440011223006
num_nodes: 65
substeps: 2
workspace_m: 1
table_size_m: 2
time_step_s: 0.004166666666666667
grasp_height_m: 0.02
max_speed_mps: 0.25
dwell_s: 0.1
max_displacement_m: 0.2
settle_speed_mps: 0.01
settle_timeout_s: 2
max_stretch: 0.05
