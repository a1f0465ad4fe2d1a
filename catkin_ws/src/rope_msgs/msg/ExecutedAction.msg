# One rope action as the arm carried it out: the TCP's path (frame `table`) from the start of its
# descent to the rope until it is back up after letting go, and when the gripper closed and
# opened. mppi_node publishes it on executor/action after each action that ran to its end;
# identify_sim_params replays it in the simulator (panda_bullet_sim's replay_motion), so that the
# rope is driven as it was and not by a scripted drag.
#
# The path is what the executor commanded (its Ruckig samples, at control_rate_hz) laid on the
# ROS clock at the moment each move was sent; between moves (the gripper's service calls) the
# TCP stands where the last move ended.

# stamp: the start of the path (time 0 of time_s); frame_id: "table"
std_msgs/Header header

# Actions executed before this one (PlannerStatus.step when it started).
uint32 step

# The plan's action: the state point to grasp (0..64) and its planar displacement, metres.
rope_msgs/RopeAction action

# Sample times, seconds from header.stamp (increasing), and the TCP's position at each, metres.
float64[] time_s
geometry_msgs/Point[] tcp_m

# When the gripper closed on the rope and when it opened, seconds from header.stamp.
float64 grasp_time_s
float64 release_time_s
