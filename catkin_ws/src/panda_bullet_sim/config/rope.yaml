# Default rope, table and action parameters of panda_bullet_sim. Any key may be left out (it keeps
# the default in rope_params.h) or overridden on the command line with --set key=value.
# SI units throughout: lengths in m, times in s, speeds in m/s; the unit is in each name.
#
# The rope: a 12 mm braided cotton or nylon rope (the package README says where the numbers come
# from; identify_sim_params fits them to a real rope).
length_m: 1.0
radius_m: 0.006
linear_density_kg_per_m: 0.1
bending_stiffness_nm2: 0.0005
friction_coefficient: 0.4
damping_per_s: 10.0
# Numerics
num_nodes: 65
substeps: 2
time_step_s: 0.004166666666666667
# The world
workspace_m: 1.0
table_size_m: 2.0
# The scripted action
grasp_height_m: 0.02
max_speed_mps: 0.25
dwell_s: 0.1
max_displacement_m: 0.2
settle_speed_mps: 0.01
settle_timeout_s: 2.0
max_stretch: 0.05
