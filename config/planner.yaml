# Parameters of the rule-based planner node (ROS 2 params-file form), keyed by its name. It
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
