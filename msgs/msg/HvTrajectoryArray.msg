# Position histories of all observed human-driven vehicles.

std_msgs/Header header          # stamp: simulated time of the newest position
float64 sample_period           # [s] time between consecutive positions
HvTrajectory[] trajectories     # one entry per human-driven vehicle
