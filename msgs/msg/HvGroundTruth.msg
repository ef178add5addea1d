# Hidden driving style and intention of one human-driven vehicle.
# For evaluating the DPL model only: the planner never reads it.

# Driving style (paper Table II).
uint8 STYLE_AGGRESSIVE=0
uint8 STYLE_MODERATE=1
uint8 STYLE_CONSERVATIVE=2

# Intention at the intersection.
uint8 INTENTION_LEFT=0
uint8 INTENTION_STRAIGHT=1
uint8 INTENTION_RIGHT=2

uint32 id          # vehicle id (as in VehicleState.id)
uint8 style        # one of STYLE_*
uint8 intention    # one of INTENTION_*
uint8 origin_arm   # arm the vehicle entered from: 0 south, 1 east, 2 north, 3 west
