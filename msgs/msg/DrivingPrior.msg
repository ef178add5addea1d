# Latent driving prior of one human-driven vehicle, as inferred by the DPL encoder.

uint32 id          # vehicle id (as in VehicleState.id)
float32[] mu       # latent mean (dimensionless, latent size entries)
float32[] sigma    # latent standard deviation, > 0 (same length as mu)
