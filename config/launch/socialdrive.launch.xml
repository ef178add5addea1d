<?xml version="1.0"?>
<!-- The socialdrive set for users with a ROS 2 Jazzy install: simulator, DPL node, planner
     (rule-based or a learned policy) and a recorder, as separate processes (what
     `socialdrive launch` runs in one process). Run from the repository root with the
     `socialdrive` binary on PATH:
       ros2 launch config/launch/socialdrive.launch.xml episodes:=3 policy:=models/policy/pa-ppo/policy.safetensors
     Watch with `ros2 topic echo /simulator/step`; the bag lands in $(var bag). -->
<launch>
  <arg name="config" default="config" description="directory holding sim.yaml, simulator.yaml, planner.yaml"/>
  <arg name="episodes" default="3" description="episodes the simulator runs before it exits"/>
  <arg name="seed" default="0" description="seed of the first episode"/>
  <arg name="real_time_factor" default="1.0" description="simulated seconds per wall-clock second; 0 = as fast as possible"/>
  <arg name="bag" default="bags/runs/launch" description="bag directory the recorder writes"/>
  <arg name="policy" default="rule" description="`rule`, or learned policy weights the planner drives with (and hot-reloads)"/>
  <arg name="dpl_weights" default="models/dpl/dpl.safetensors" description="DPL weights the DPL node encodes the HVs' windows with"/>

  <executable name="dpl" output="screen"
      cmd="socialdrive dpl node --ros-args --params-file $(var config)/dpl.yaml -p node.weights:=$(var dpl_weights)"/>
  <executable name="planner" output="screen"
      cmd="socialdrive planner --ros-args --params-file $(var config)/sim.yaml --params-file $(var config)/planner.yaml -p node.policy:=$(var policy)"/>
  <executable name="recorder" output="screen"
      cmd="socialdrive record -o $(var bag) /clock /simulator/vehicle_states /simulator/hv_trajectories /simulator/step /simulator/ground_truth /planner/control /planner/action /dpl/latents /simulator/markers /simulator/map_markers /planner/attention_markers"/>
  <executable name="simulator" output="screen"
      cmd="socialdrive simulator --ros-args --params-file $(var config)/sim.yaml --params-file $(var config)/simulator.yaml -p seed:=$(var seed) -p node.episodes:=$(var episodes) -p node.real_time_factor:=$(var real_time_factor)"/>
</launch>
