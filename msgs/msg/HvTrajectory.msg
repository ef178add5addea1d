# The most recent positions of one human-driven vehicle, the input of the DPL model.

uint32 id                 # vehicle id (as in VehicleState.id)
uint8 valid               # number of valid positions, 0..20: positions[0..valid] are valid
Position2D[20] positions  # [m] oldest first; entries from index valid on are zero
