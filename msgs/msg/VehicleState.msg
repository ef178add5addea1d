# Kinematic state of one vehicle, in the intersection frame
# (origin at the intersection centre, x east, y north, z up).

# Role of the vehicle.
uint8 ROLE_AV=0  # the autonomous (ego) vehicle
uint8 ROLE_HV=1  # a human-driven vehicle

uint32 id          # vehicle id, unique within an episode
uint8 role         # ROLE_AV or ROLE_HV
float64 x          # [m] position of the vehicle centre, intersection frame
float64 y          # [m] position of the vehicle centre, intersection frame
float64 vx         # [m/s] velocity, x component, intersection frame
float64 vy         # [m/s] velocity, y component, intersection frame
float64 heading    # [rad] yaw, counter-clockwise from +x
float64 speed      # [m/s] longitudinal speed (signed)
float64 length     # [m] bounding box length
float64 width      # [m] bounding box width
