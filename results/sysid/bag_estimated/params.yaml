# Rope parameters identified by identify_sim_params from runs/sysid/bags/trial_11.bag, runs/sysid/bags/trial_12.bag, runs/sysid/bags/trial_14.bag
# (searched: bending_stiffness_nm2, friction_coefficient, damping_per_s, linear_density_kg_per_m, radius_m). Takes --params of generate_dataset, bench_sim,
# replay_motion and sim_node's ~rope_params.
length_m: 1
radius_m: 0.010001241569995187
linear_density_kg_per_m: 0.031047359536671586
bending_stiffness_nm2: 0.0008496400825498496
friction_coefficient: 0.46954156265335156
damping_per_s: 89.85951603060207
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
