# A planar position in the intersection frame.

float64 x    # [m]
float64 y    # [m]
