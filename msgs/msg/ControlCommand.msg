# Low-level control of the autonomous vehicle.

std_msgs/Header header   # stamp: simulated time the command applies from
float64 acceleration     # [m/s^2] longitudinal acceleration (negative brakes)
float64 steering         # [rad] front-wheel steering angle, positive left
