# The state of one rope: 65 ordered points (64 segments) along it, node 0 at one end.
# Every point is in the `table` frame (origin on the table surface at the centre of the camera's
# workspace, x away from the robot, y to its left, z up), in metres.

# stamp: the time of the image (or simulation step) the state describes; frame_id: "table".
std_msgs/Header header

# Exactly 65 points, metres, frame `table`. x and y are the state; z is the height of the rope's
# axis above the table (0 where it is unknown) and is not used by the planner.
geometry_msgs/Point[] points

# Empty, or one value per point in [0, 1]: how sure the estimator is of that point
# (1 = seen and fitted, 0 = occluded, held in place only by the chain's regulariser).
float32[] confidence
