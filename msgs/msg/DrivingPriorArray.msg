# Driving priors of all observed human-driven vehicles.

std_msgs/Header header   # stamp: the stamp of the HvTrajectoryArray they were inferred from
DrivingPrior[] priors    # one entry per human-driven vehicle
