# Simulator parameters (ROS 2 params-file form), the shipped default scenario.
# Every value here equals the built-in default (a test checks it); copy this file and edit
# it, then pass it with `--params-file FILE`, or override single values with `-p key:=value`.
# Units are in brackets. Sections without comments (styles.*, tracker.speed/lateral) share
# the fields documented at their first appearance.
/**:
  ros__parameters:
    # Seed of the first episode; episode k of a run uses `seed + k` [-].
    seed: 0
    # Physics rate [Hz].
    sim_rate_hz: 15.0
    # Decision rate of the AV's policy [Hz]; `sim_rate_hz` must be a whole multiple of it.
    policy_rate_hz: 5.0
    # An episode times out after this much simulated time [s].
    max_episode_time: 20.0
    layout:
      # Lane width [m].
      lane_width: 4.0
      # Radius of a right turn's centre line [m]; a left turn's is this plus one lane width.
      right_turn_radius: 9.0
      # Length of each approach lane, ending at the intersection [m].
      approach_length: 100.0
      # Length of each exit lane, starting at the intersection [m].
      exit_length: 100.0
    vehicle:
      # Length [m].
      length: 5.0
      # Width [m].
      width: 2.0
    styles:
      aggressive:
        # Desired speed v₀ [m/s].
        desired_speed: 10.0
        # Desired time headway T [s].
        time_headway: 1.0
        # Jam distance d₀: bumper-to-bumper gap kept at standstill [m].
        jam_distance: 2.0
        # Maximum acceleration a₀ [m/s²].
        max_acceleration: 5.0
        # Comfortable deceleration b₀ [m/s²].
        comfortable_deceleration: 5.0
        # Acceleration exponent δ [-].
        exponent: 4.0
      moderate:
        # Desired speed v₀ [m/s].
        desired_speed: 9.0
        # Desired time headway T [s].
        time_headway: 1.5
        # Jam distance d₀: bumper-to-bumper gap kept at standstill [m].
        jam_distance: 5.0
        # Maximum acceleration a₀ [m/s²].
        max_acceleration: 2.5
        # Comfortable deceleration b₀ [m/s²].
        comfortable_deceleration: 4.0
        # Acceleration exponent δ [-].
        exponent: 4.0
      conservative:
        # Desired speed v₀ [m/s].
        desired_speed: 8.0
        # Desired time headway T [s].
        time_headway: 2.0
        # Jam distance d₀: bumper-to-bumper gap kept at standstill [m].
        jam_distance: 8.0
        # Maximum acceleration a₀ [m/s²].
        max_acceleration: 1.5
        # Comfortable deceleration b₀ [m/s²].
        comfortable_deceleration: 2.0
        # Acceleration exponent δ [-].
        exponent: 4.0
    behavior:
      # Prediction horizon T_p: others entering a conflict zone later than this are ignored [s].
      prediction_horizon: 3.0
      # Safety margin added to either side of a time window [s].
      time_margin: 0.5
      # Two arrivals closer than this are a tie, settled by right-before-left [s].
      tie_window: 0.5
      # Where a yielding vehicle's centre stops, before its first conflict zone [m].
      stop_margin: 1.0
      # Extra distance added to the comfortable braking distance when deciding to commit [m].
      commit_buffer: 1.0
      # Below this speed a vehicle counts as standing still [m/s].
      standstill_speed: 0.1
      # Hardest braking any vehicle can do [m/s²].
      max_braking: 8.0
    tracker:
      # Speed loop: acceleration [m/s²] per speed error [m/s].
      speed:
        # Proportional gain [output/error].
        kp: 1.6666666666666667
        # Integral gain [output/(error·s)].
        ki: 0.0
        # Derivative gain [output·s/error].
        kd: 0.0
        # Bound on the magnitude of the integral term's contribution [output units].
        integral_limit: 1.0
      # Lateral loop: lateral speed command [m/s] per lateral error [m].
      lateral:
        # Proportional gain [output/error].
        kp: 2.5
        # Integral gain [output/(error·s)].
        ki: 0.0
        # Derivative gain [output·s/error].
        kd: 0.0
        # Bound on the magnitude of the integral term's contribution [output units].
        integral_limit: 1.0
      # Heading loop gain: heading rate [rad/s] per heading error [rad].
      heading_gain: 5.0
      # How far ahead along the route the reference heading is taken, as time at the current speed [s].
      lookahead_time: 0.0
      # Largest heading offset the lateral loop may ask for [rad].
      max_heading_offset: 0.7853981633974483
      # Steering limit [rad].
      max_steering: 1.0471975511965979
    traffic:
      # Mean arrival rate of new HVs over all four arms (a Poisson process) [veh/s].
      arrival_rate: 0.6
      # Tries to place an HV at reset [-].
      initial_attempts: 9
      # Probability that each try places an HV [-].
      initial_probability: 0.6
      # Initial HVs are placed this far before the intersection: [nearest, farthest] [m].
      initial_distance_range:
      - 10.0
      - 70.0
      # New HVs appear this far before the intersection [m].
      spawn_distance: 70.0
      # HVs leave this far down their exit lane [m].
      despawn_distance: 60.0
      # Mean speed of a new HV [m/s].
      spawn_speed_mean: 8.0
      # Standard deviation of a new HV's speed [m/s].
      spawn_speed_std: 1.0
      # A new HV needs this much clearance from every vehicle on its approach [m].
      min_spawn_gap: 15.0
      # Relative frequencies of aggressive, moderate, conservative drivers [-].
      style_weights:
      - 1.0
      - 1.0
      - 1.0
      # Relative frequencies of left, straight, right intentions [-].
      intention_weights:
      - 1.0
      - 1.0
      - 1.0
      # Simulated time the initial traffic runs before the AV enters [s].
      warmup_time: 3.0
      # HVs closer than this to the AV's start are removed when it enters [m].
      av_clearance: 20.0
    av:
      # Whether the episode has an AV (data generation for the DPL runs without).
      enabled: true
      # Arm the AV enters from.
      arm: south
      # Where the AV goes (the paper: left).
      turn: left
      # Mean distance before the intersection at which the AV starts [m].
      start_distance: 35.0
      # Standard deviation of that distance [m].
      start_distance_std: 5.0
      # Initial speed [m/s].
      start_speed: 9.0
      # Target speeds the high-level actions step between, ascending [m/s].
      target_speeds:
      - 0.0
      - 4.5
      - 9.0
      # The AV has arrived this far down its exit lane [m].
      arrival_distance: 25.0
      # The most the AV's actuators accelerate: every command is limited to it [m/s²]
      # (braking: behavior.max_braking).
      max_acceleration: 5.0
      # The rule-based AV drives with these IDM parameters (a moderate driver); their
      # max_acceleration may not exceed av.max_acceleration.
      rule_based_idm:
        # Desired speed v₀ [m/s].
        desired_speed: 9.0
        # Desired time headway T [s].
        time_headway: 1.5
        # Jam distance d₀: bumper-to-bumper gap kept at standstill [m].
        jam_distance: 5.0
        # Maximum acceleration a₀ [m/s²].
        max_acceleration: 2.5
        # Comfortable deceleration b₀ [m/s²].
        comfortable_deceleration: 4.0
        # Acceleration exponent δ [-].
        exponent: 4.0
    reward:
      # Value of r_c (and r_c^j) in a step with a collision [-]. Chosen: −200, the collision
      # weight of the same group's public MAPPO-PIS code for a task on our time scale (5 Hz
      # decisions, 20 s episodes: collision 200 against a per-step speed reward in [0, 1]).
      # The earlier −25 paid for crashing: `socialdrive reward-audit` (500 validation seeds)
      # had always-SPEED_UP out-earn the rule-based AV at every φ ≤ π/4; at −200 the
      # rule-based AV earns more (docs/results/reward_audit.json).
      collision_reward: -200.0
      # Value of r_a in the step the AV arrives [-].
      arrival_reward: 1.0
      # Speeds mapped linearly onto r_e ∈ [0, 1] (clipped): [slow, fast] [m/s].
      efficiency_speed_range:
      - 7.0
      - 9.0
      # Weight of the collision term w_c [-].
      w_c: 1.0
      # Weight of the efficiency term w_e [-].
      w_e: 1.0
      # Weight of the arrival term w_a [-].
      w_a: 1.0
      # Coefficient α of the coordination benefit [-].
      alpha: 1.0
      # Distance decay λ of the coordination benefit [1/m].
      lambda: 0.1
      # Coordination tendency φ ∈ [0, π/2] [rad].
      phi: 0.0
    observation:
      # Rows, the AV included [-].
      vehicles_count: 15
      # Vehicles farther than this from the AV are not observed [m].
      range: 100.0
    trajectory:
      # Positions kept, δ [-].
      length: 20
      # Time between two kept positions [s].
      sample_period: 0.2
