# What the planning and execution loop is doing, published on /mppi/status.

uint8 IDLE=0        # waiting for a state and a goal
uint8 PLANNING=1    # rolling out sequences
uint8 EXECUTING=2   # the executor is running an action on the arm
uint8 REACHED=3     # the goal tolerance was met
uint8 FAILED=4      # the last step failed; `message` says why, the loop carries on when it can
uint8 STOPPED=5     # the trial ended without reaching the goal; `message` says why
uint8 STALE=6       # no fresh rope/state for ~stale_after_s of wall time: not planning until
                    # states come again

std_msgs/Header header
uint8 state
uint32 step                 # actions executed since the goal was set
float32 average_deviation_m # mean per-point distance of the current state from the goal, metres
float32 maximum_deviation_m # max per-point distance of the current state from the goal, metres
float32 planning_time_s     # wall time of the last planning step, seconds
string message              # human-readable detail (the reason, for FAILED)
