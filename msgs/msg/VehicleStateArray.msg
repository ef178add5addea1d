# States of all vehicles at one simulation step.

std_msgs/Header header     # stamp: simulated time of the step; frame_id: intersection frame
VehicleState[] vehicles    # every vehicle present in the scene, the AV included
