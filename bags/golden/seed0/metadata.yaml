rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 12800000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 1155
  topics_with_message_count:
  - topic_metadata:
      name: /clock
      type: rosgraph_msgs/msg/Clock
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 192
  - topic_metadata:
      name: /simulator/vehicle_states
      type: socialdrive_msgs/msg/VehicleStateArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 192
  - topic_metadata:
      name: /planner/control
      type: socialdrive_msgs/msg/ControlCommand
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 192
  - topic_metadata:
      name: /planner/action
      type: socialdrive_msgs/msg/HighLevelAction
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 192
  - topic_metadata:
      name: /simulator/step
      type: socialdrive_msgs/msg/StepOutcome
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 64
  - topic_metadata:
      name: /simulator/hv_trajectories
      type: socialdrive_msgs/msg/HvTrajectoryArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 65
  - topic_metadata:
      name: /simulator/ground_truth
      type: socialdrive_msgs/msg/GroundTruthArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 65
  - topic_metadata:
      name: /simulator/markers
      type: visualization_msgs/msg/MarkerArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 192
  - topic_metadata:
      name: /simulator/map_markers
      type: visualization_msgs/msg/MarkerArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 1
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - seed0_0.mcap
  files:
  - path: seed0_0.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 12800000000
    message_count: 1155
  custom_data:
    socialdrive.command: rollout
    socialdrive.episodes: '1'
    socialdrive.params: |
      /**:
        ros__parameters:
          seed: 0
          sim_rate_hz: 15.0
          policy_rate_hz: 5.0
          max_episode_time: 20.0
          layout:
            lane_width: 4.0
            right_turn_radius: 9.0
            approach_length: 100.0
            exit_length: 100.0
          vehicle:
            length: 5.0
            width: 2.0
          styles:
            aggressive:
              desired_speed: 10.0
              time_headway: 1.0
              jam_distance: 2.0
              max_acceleration: 5.0
              comfortable_deceleration: 5.0
              exponent: 4.0
            moderate:
              desired_speed: 9.0
              time_headway: 1.5
              jam_distance: 5.0
              max_acceleration: 2.5
              comfortable_deceleration: 4.0
              exponent: 4.0
            conservative:
              desired_speed: 8.0
              time_headway: 2.0
              jam_distance: 8.0
              max_acceleration: 1.5
              comfortable_deceleration: 2.0
              exponent: 4.0
          behavior:
            prediction_horizon: 3.0
            time_margin: 0.5
            tie_window: 0.5
            stop_margin: 1.0
            commit_buffer: 1.0
            standstill_speed: 0.1
            max_braking: 8.0
          tracker:
            speed:
              kp: 1.6666666666666667
              ki: 0.0
              kd: 0.0
              integral_limit: 1.0
            lateral:
              kp: 2.5
              ki: 0.0
              kd: 0.0
              integral_limit: 1.0
            heading_gain: 5.0
            lookahead_time: 0.0
            max_heading_offset: 0.7853981633974483
            max_steering: 1.0471975511965979
          traffic:
            arrival_rate: 0.6
            initial_attempts: 9
            initial_probability: 0.6
            initial_distance_range:
            - 10.0
            - 70.0
            spawn_distance: 70.0
            despawn_distance: 60.0
            spawn_speed_mean: 8.0
            spawn_speed_std: 1.0
            min_spawn_gap: 15.0
            style_weights:
            - 1.0
            - 1.0
            - 1.0
            intention_weights:
            - 1.0
            - 1.0
            - 1.0
            warmup_time: 3.0
            av_clearance: 20.0
          av:
            enabled: true
            arm: south
            turn: left
            start_distance: 35.0
            start_distance_std: 5.0
            start_speed: 9.0
            target_speeds:
            - 0.0
            - 4.5
            - 9.0
            arrival_distance: 25.0
            max_acceleration: 5.0
            rule_based_idm:
              desired_speed: 9.0
              time_headway: 1.5
              jam_distance: 5.0
              max_acceleration: 2.5
              comfortable_deceleration: 4.0
              exponent: 4.0
          reward:
            collision_reward: -25.0
            arrival_reward: 1.0
            efficiency_speed_range:
            - 7.0
            - 9.0
            w_c: 1.0
            w_e: 1.0
            w_a: 1.0
            alpha: 1.0
            lambda: 0.1
            phi: 0.0
          observation:
            vehicles_count: 15
            range: 100.0
          trajectory:
            length: 20
            sample_period: 0.2
    socialdrive.policy: rule
    socialdrive.seed: '0'
    socialdrive.version: 0.1.0
  ros_distro: jazzy
