# Rewards and termination flags of one policy step.

std_msgs/Header header  # stamp: simulated time at the end of the step
uint32 episode          # episode index, from 0
uint32 step             # policy steps taken in the episode, this one included (from 1)
float64 r_c             # collision reward term r_c (dimensionless)
float64 r_e             # efficiency reward term r_e (dimensionless)
float64 r_a             # arrival reward term r_a (dimensionless)
float64 r_ego           # R_E = w_c r_c + w_e r_e + w_a r_a, the ego reward
float64 r_coord         # R_C = alpha sum_j exp(-lambda d_j) (w_c r_c^j + w_e r_e^j), the coordination reward
float64 r_global        # R_global = cos(phi) R_E + sin(phi) R_C
float64 phi             # [rad] coordination tendency, in [0, pi/2]
bool collided           # the AV collided during this step
bool arrived            # the AV reached its goal during this step
bool timed_out          # the episode hit its time limit
bool done               # the episode ended with this step
