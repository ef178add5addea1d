# High-level action chosen by the planner's policy.

# Actions.
uint8 SLOW_DOWN=0
uint8 CRUISE=1
uint8 SPEED_UP=2

std_msgs/Header header     # stamp: simulated time of the observation the action was chosen for
uint8 action               # one of SLOW_DOWN, CRUISE, SPEED_UP
float32[3] probabilities   # policy probabilities, indexed by action, summing to 1
float32 value              # critic value estimate V(s) (reward units)
float32 log_prob           # natural log of the chosen action's probability
uint32 policy_version      # version of the policy weights that produced the action
