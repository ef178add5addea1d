# Parameters of the simulator node itself (ROS 2 params-file form), keyed by its name so that
# one file set can be given to every node. The scenario (sim.yaml) comes as a second file:
#   socialdrive simulator --ros-args --params-file config/sim.yaml --params-file config/simulator.yaml
# Every value here equals the built-in default (a test checks it).
/simulator:
  ros__parameters:
    # Follow /clock instead of the wall clock (the simulator is the time source anyway).
    use_sim_time: false
    node:
      # Episodes to run (seeds seed, seed+1, …); 0 = until shutdown [-].
      episodes: 1
      # Wait for the AV's command of every sub-step (stamped with the states' stamp) [-].
      synchronous: true
      # Simulated seconds per wall-clock second; 0 = as fast as possible [-].
      real_time_factor: 1.0
      # Sync: wait this long before holding the last command; a second timeout in a row brakes [s].
      sync_timeout: 1.0
      # Sync: re-publish the states while waiting, every this long [s].
      resend_period: 0.1
      # Before the first step, wait at most this long for the planner (sync: its control topic
      # matched both ways) and for min_subscribers; then start anyway, with a warning [s].
      startup_timeout: 10.0
      # Before the first step, wait until every topic the simulator publishes has this many
      # matched subscribers besides the planner's (1: a recorder started first misses nothing) [-].
      min_subscribers: 0
      # With min_subscribers above 0: then pause this long, for those subscribers to match the
      # simulator's publishers in turn (a Fast DDS reader drops what comes before) [s].
      match_settle: 1.5
      # The AV's ControlCommand topic.
      control_topic: /planner/control
      # Publish ~/ground_truth (HV styles and intentions, for evaluating the DPL only).
      publish_ground_truth: true
      # Publish the scene for RViz / Foxglove: ~/markers (vehicle boxes, HVs coloured by their
      # ground-truth style) every sub-step, ~/map_markers (lane edges, conflict zones) once.
      publish_markers: true
