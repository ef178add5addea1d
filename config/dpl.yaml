# Driving prior learning (DPL) parameters (ROS 2 params-file form) for `socialdrive dpl
# data|train|eval`. Every value here equals the built-in default (a test checks it); pass a
# copy with `--params-file FILE` or override with `-p key:=value`. Units are in brackets; [-]
# is dimensionless. The DPL node has parameters of its own (`node.weights`,
# `node.trajectories_topic`: nodes/ros/README.md); `dpl eval` takes the weights from --weights
# and the model from their sidecar.
/**:
  ros__parameters:
    model:
      # Width of the per-step embedding layer [-] (paper: 128; `--preset paper`).
      embedding_size: 32
      # Hidden size of every GRU layer [-] (paper: 256).
      hidden_size: 64
      # GRU layers in the encoder and in the decoder [-] (paper: 2).
      gru_layers: 2
      # Latent size m: entries of μ and σ per HV [-].
      latent_size: 16
      # Input normalisation: first_position (relative to the window's oldest position),
      # first_pose (that, rotated so the initial direction of travel is +x) or
      # intersection_centre.
      normalisation: first_pose
      # Length that divides positions before they enter the network [m].
      position_scale: 10.0
      # Implementation of the GRU layers: fused (one op per layer, hand-written backward
      # pass) or reference (op by op under candle's autograd); same weights and equations.
      gru: fused
      # What the decoder reads besides the latent: latent (z only, the paper),
      # latent_and_first_velocity (z and the window's first normalised displacement) or
      # latent_first_velocity_and_gap_ahead (also each step's gap to the nearest HV ahead).
      decoder_input: latent
      # What the encoder reads at every step: positions (the paper) or positions_and_gap_ahead
      # (also the gap to the nearest other HV ahead, from the same trajectory message).
      encoder_input: positions
      # What the decoder reconstructs at every step: positions (the paper),
      # positions_and_gap_ahead (also the gap ahead; the loss adds its squared error) or
      # positions_and_future (then also the HV's next 2 s of positions, from its next window).
      decoder_output: positions
      # Weight of the future-prediction term against the window's reconstruction, with
      # decoder_output: positions_and_future (unused otherwise) [-].
      future_weight: 1.0
    data:
      # Simulated HV-only episodes (the paper: 10⁴) [-].
      episodes: 10000
      # Seed of episode 0; episode k runs from seed + k [-].
      seed: 1
      # Length of each episode [s].
      episode_time: 20.0
      # A window is taken from every HV every this many trajectory samples (0.2 s each) [-].
      window_stride: 10
      # Windows with fewer valid positions are not used [-].
      min_valid: 5
      # Share of episodes in the validation split [-].
      validation_fraction: 0.1
      # Share of episodes in the test split [-].
      test_fraction: 0.1
    train:
      # Adam learning rate (the paper: 5e-4) [-].
      learning_rate: 0.0005
      # Windows per optimiser step (the paper: 1024) [-].
      batch_size: 1024
      # Ceiling on epochs (the paper: 500) [-].
      max_epochs: 500
      # Stop after this many epochs without a better validation loss [-].
      patience: 10
      # Weight β of the KL term against the reconstruction loss (mean squared error per
      # coordinate, in position_scale units) [-].
      kl_weight: 0.001
      # KL warm-up: training's β rises linearly to kl_weight over this many epochs;
      # validation uses kl_weight throughout (0: no warm-up) [epochs].
      kl_warmup_epochs: 0
      # Training windows per epoch, drawn anew each epoch (0: all) [-].
      max_train_windows: 50000
      # Validation windows used (0: all) [-].
      max_validation_windows: 20000
      # Stop after this much wall time, keeping the best checkpoint (0: no limit) [s].
      max_wall_time: 1320.0
      # Seed of the initial weights, the shuffling and the noise ε [-].
      seed: 7
    eval:
      # Probe training windows drawn from the training split (0: all) [-].
      probe_train_windows: 30000
      # Test windows evaluated (0: all) [-].
      test_windows: 0
      # Full-batch gradient steps of the linear probe [-].
      probe_iterations: 300
      # L2 penalty of the linear probe [-].
      probe_l2: 0.0001
      # Points drawn in the 2-D projection [-].
      projection_points: 4000
      # Neighbours of the k-NN probe [-].
      knn_k: 15
      # Reference windows of the k-NN probe, drawn at random (fixed seed) from the probe
      # training windows [-].
      knn_reference_windows: 20000
      # Test windows the k-NN probe classifies, drawn at random (fixed seed) from the test
      # windows [-].
      knn_test_windows: 10000
