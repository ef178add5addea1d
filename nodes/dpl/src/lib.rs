//! Driving prior learning: GRU variational autoencoder over HV trajectories
