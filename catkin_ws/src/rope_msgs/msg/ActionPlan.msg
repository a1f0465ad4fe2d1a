# A plan from the MPPI planner: the action sequence it will execute first-to-last, what it expects.

# stamp: the time of the state the plan starts from; frame_id: "table".
std_msgs/Header header

# The planned actions, in execution order (the first is executed first).
rope_msgs/RopeAction[] actions

# The planner's predicted cost of the whole sequence (metres: deviation from the goal summed as
# the planner README defines it).
float32 predicted_cost

# Empty, or one predicted state per action: the state expected after that action (frame `table`).
rope_msgs/RopeState[] predicted_states
