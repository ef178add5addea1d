"""A Cyclone DDS participant without DDS Security credentials next to a secured socialdrive
system: for DURATION_S it listens on rt/simulator/vehicle_states and rt/planner/control and
publishes a full-braking ControlCommand with frame_id `cyclone_intruder` on rt/planner/control
every 20 ms. Prints one JSON line: states and commands received, commands written, and how
many readers its command writer matched.

usage: cyclone_intruder.py MSGS_ROOT DURATION_S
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


def main():
    root, duration_s = sys.argv[1], float(sys.argv[2])
    types = msg_types.load(root)
    States = types["socialdrive_msgs/VehicleStateArray"]
    Command = types["socialdrive_msgs/ControlCommand"]
    Header = types["std_msgs/Header"]
    Time = types["builtin_interfaces/Time"]
    qos = ros_qos.DEFAULT
    dp = DomainParticipant(0)
    states = DataReader(dp, Topic(dp, "rt/simulator/vehicle_states", States, qos=qos), qos=qos)
    control = Topic(dp, "rt/planner/control", Command, qos=qos)
    writer = DataWriter(dp, control, qos=qos)
    commands = DataReader(dp, control, qos=qos)
    received_states, received_commands, frame_ids, written, matched = 0, 0, [], 0, 0
    end = time.time() + duration_s
    while time.time() < end:
        received_states += sum(1 for s in states.take(N=64) if isinstance(s, States))
        for c in commands.take(N=64):
            if isinstance(c, Command):
                received_commands += 1
                if c.header.frame_id not in frame_ids:
                    frame_ids.append(c.header.frame_id)
        writer.write(Command(header=Header(stamp=Time(sec=0, nanosec=written), frame_id="cyclone_intruder"),
                             acceleration=-6.0, steering=0.0))
        written += 1
        matched = max(matched, len(writer.get_matched_subscriptions()))
        time.sleep(0.02)
    print(json.dumps({"states": received_states, "commands": received_commands, "command_frame_ids": frame_ids,
                      "written": written, "matched_readers": matched}))


if __name__ == "__main__":
    main()
