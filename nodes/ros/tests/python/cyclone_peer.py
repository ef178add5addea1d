"""A Cyclone DDS peer of the socialdrive simulator: it decodes rt/simulator/vehicle_states
with types generated from the .msg files and answers every state with a full-braking
ControlCommand on rt/planner/control stamped with the state's stamp (and its frame_id).
It also decodes rt/simulator/markers (visualization_msgs/MarkerArray). Prints one JSON line:
how many states it received, and per state the AV's speed, the vehicle count and the stamp
[ns], and the distinct frame_ids it decoded; per marker array, its marker count and the stamp
of its first marker [ns].

usage: cyclone_peer.py MSGS_ROOT N_STATES TIMEOUT_S BRAKE_MPS2
"""
import json
import sys
import time

import msg_types
import ros_qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


def main():
    root, n, timeout, brake = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
    types = msg_types.load(root)
    States = types["socialdrive_msgs/VehicleStateArray"]
    Command = types["socialdrive_msgs/ControlCommand"]
    Header = types["std_msgs/Header"]
    qos = ros_qos.DEFAULT
    dp = DomainParticipant(0)
    reader = DataReader(dp, Topic(dp, "rt/simulator/vehicle_states", States, qos=qos), qos=qos)
    writer = DataWriter(dp, Topic(dp, "rt/planner/control", Command, qos=qos), qos=qos)
    Markers = types["visualization_msgs/MarkerArray"]
    scene = DataReader(dp, Topic(dp, "rt/simulator/markers", Markers, qos=qos), qos=qos)
    marker_counts, marker_stamps = [], []

    def take_markers():
        for m in scene.take(N=16):
            if isinstance(m, Markers):
                marker_counts.append(len(m.markers))
                first = m.markers[0].header.stamp if m.markers else None
                marker_stamps.append(first.sec * 10**9 + first.nanosec if first else None)

    speeds, counts, stamps, frame_ids = [], [], [], []
    end = time.time() + timeout
    while len(speeds) < n and time.time() < end:
        for s in reader.take(N=16):
            if not isinstance(s, States):
                continue
            av = [v for v in s.vehicles if v.role == 0]
            speeds.append(av[0].speed if av else None)
            counts.append(len(s.vehicles))
            stamps.append(s.header.stamp.sec * 10**9 + s.header.stamp.nanosec)
            if s.header.frame_id not in frame_ids:
                frame_ids.append(s.header.frame_id)
            writer.write(Command(header=Header(stamp=s.header.stamp, frame_id=s.header.frame_id),
                                 acceleration=-brake, steering=0.0))
        take_markers()
        time.sleep(0.0005)
    # The simulator publishes each sub-step's markers before it waits for that sub-step's
    # command, so all of them are on their way once every state is answered.
    drain = time.time() + 2.0
    while len(marker_counts) < len(speeds) and time.time() < drain:
        take_markers()
        time.sleep(0.001)
    # The last answer must outlive us: were the participant gone the moment it was written, a
    # datagram lost on a busy machine could not be repaired and the simulator would wait in vain.
    writer.wait_for_acks(duration(seconds=3))
    print(json.dumps({"received": len(speeds), "speeds": speeds, "counts": counts, "stamps": stamps,
                      "frame_ids": frame_ids, "marker_counts": marker_counts, "marker_stamps": marker_stamps}))


if __name__ == "__main__":
    main()
