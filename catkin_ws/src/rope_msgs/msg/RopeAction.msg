# One manipulation action: grasp one node of the rope, move it across the table, release it.

# Index of the grasped node, 0..64 (0 and 64 are the two ends of the rope).
int16 grasp_node

# Planar displacement of the grasped node, metres, in the `table` frame (x away from the robot,
# y to its left). Datasets use 0.01 to 0.03 m; the planner's a_max defaults to 0.03 m.
float64 displacement_x_m
float64 displacement_y_m
