# Ground truth of all human-driven vehicles in the scene.

std_msgs/Header header     # stamp: simulated time
HvGroundTruth[] vehicles   # one entry per human-driven vehicle
