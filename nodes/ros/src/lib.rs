//! ROS 2 node runtime and the socialdrive nodes (simulator, planner) over DDS
