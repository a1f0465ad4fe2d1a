# Parameters of the whole stack, loaded by scripts/start_stack with `rosparam load` at the root:
# a top-level key is a global parameter, a key named after a node holds that node's private
# parameters (~name). Every node's README lists its parameters and defaults; only what the stack
# sets differently, or what a user tunes most, is written here. Units are in the names.

workspace_m: 1.0          # side of the square top-down workspace, shared by every node
use_sim_time: true        # the simulator publishes /clock and runs as fast as it can

sim_node:
  # Simulated seconds per wall second. 0 runs as fast as the CPU allows, but then the simulator
  # keeps a core busy even while the planner thinks; 4 leaves the CPU to the other nodes.
  real_time_factor: 4.0
  publish_rate_hz: 2.0    # images and states per simulated second (8 per wall second at 4x)
  domain: plain           # plain | real (textured table, lighting, noise)
  seed: 0

rectify_node:
  size_px: 224

perception_node:
  device: cpu
  threads: 1
  tracking: true          # seed the coarse level with mppi_node's predicted state

refiner_node:
  loss: gmm
  track_predicted: true   # start from mppi_node's predicted state after each action (tracking)
  predicted_hold_s: 3.0   # sim seconds a prediction starts and warm-starts frames (> settle_time_s)

dynamics_server:
  device: auto
  threads: 0              # torch's default (every core): the planner waits for each rollout
  # Beside other heavy CPU work (a training run) use 1, or start the stack with
  # OMP_WAIT_POLICY=PASSIVE: spinning OpenMP threads made a planning step 40 s instead of 1.5 s
  # (results/planning, "Beside other CPU work").

mppi_node:
  a_max_m: 0.03
  lambda_m: 0.01
  samples_per_node: 30
  node_stride: 2          # grasp candidates: every other node (33 of 65)
  horizon: 10
  actions_per_plan: 1     # receding horizon: execute this many, observe, plan again
  goal_tolerance_m: 0.02  # done when the average deviation from the goal is below this
  max_steps: 100
  settle_time_s: 1.0      # sim seconds to wait after an action before the next observation
  # The simulator waits while the planner thinks (sim/pause; the rope lies still then anyway), so
  # the rollouts get the cores instead of the simulator and the estimators working on frames no
  # plan uses. Without a sim/pause service (a real robot) it warns once and plans unpaused.
  pause_sim_while_planning: true
