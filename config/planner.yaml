# Parameters of the planner node (rule-based or learned) (ROS 2 params-file form), keyed by its name. It
# also reads the scenario (sim.yaml) for the geometry and the rates:
#   socialdrive planner --ros-args --params-file config/sim.yaml --params-file config/planner.yaml
# Every value here equals the built-in default (a test checks it).
/planner:
  ros__parameters:
    # Follow /clock instead of the wall clock.
    use_sim_time: false
    node:
      # The simulator's VehicleStateArray topic.
      states_topic: /simulator/vehicle_states
      # The simulator's StepOutcome topic (a `done` step resets the planner).
      step_topic: /simulator/step
      # An AV jump larger than this between two states is a new episode [m].
      reset_jump_distance: 10.0
      # Commanded accelerations within ± this are reported as CRUISE on ~/action [m/s²].
      cruise_acceleration_band: 0.1
      # With use_sim_time: warn when the states lag /clock by more than this [s].
      max_state_lag: 1.0
      # `rule` for the rule-based AV, or the path of learned policy weights (safetensors).
      policy: rule
      # The DPL node's DrivingPriorArray topic (learned policy).
      latents_topic: /dpl/latents
      # The simulator's HvTrajectoryArray topic (learned policy with hand-made features).
      trajectories_topic: /simulator/hv_trajectories
      # At a decision, wait at most this long for the priors of its stamp [s] (0: never wait).
      prior_wait: 1.0
      # Priors older than this, relative to the states, count as missing [s].
      max_prior_age: 0.25
      # When a decision's priors message is missing or stale as a whole (the DPL node down):
      # `advisor` (the advisor's veto decides until it returns) or `zeros` (the policy with
      # zero priors and every row's flag set).
      missing_priors: advisor
      # `greedy` (most probable action), `sample` (draws, for training rollouts) or
      # `epsilon_greedy` (DQN's exploration).
      action_selection: greedy
      # Probability of a random action with `epsilon_greedy` [-].
      epsilon: 0.05
      # Seed of the action sampler [-].
      seed: 0
      # How often the weights file is checked for a new version [s] (wall clock).
      reload_period: 0.5
      # Learned policy: publish ~/attention_markers at each decision (lines from the AV to each
      # observed HV, as wide as its attention weight) for RViz / Foxglove.
      publish_attention_markers: true
      # No states for this long (wall clock) after some arrived: brake (SLOW_DOWN) until they
      # return [s].
      state_timeout: 0.5
