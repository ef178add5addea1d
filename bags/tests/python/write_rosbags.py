"""Write a rosbag2 MCAP bag (metadata version 9) with rosbags, for socialdrive_bags to read.

Usage: write_rosbags.py OUT_DIR CONTROL_COMMAND_MSG_FILE. Writes 5 socialdrive_msgs/msg/ControlCommand
messages on /planner/control (log time 1e9 + i*1e8 ns, stamp.sec = i, acceleration = i/2,
steering = -i/4, frame_id = "f<i>") and 3 rosgraph_msgs/msg/Clock on /clock (clock.sec = 10 + i),
offered QoS reliable keep_last 7.
"""

import sys
from pathlib import Path

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def main():
    out = Path(sys.argv[1])
    msg_text = Path(sys.argv[2]).read_text()
    typestore = get_typestore(Stores.ROS2_JAZZY)
    typestore.register(get_types_from_msg(msg_text, 'socialdrive_msgs/msg/ControlCommand'))
    ControlCommand = typestore.types['socialdrive_msgs/msg/ControlCommand']
    Header = typestore.types['std_msgs/msg/Header']
    Time = typestore.types['builtin_interfaces/msg/Time']
    Clock = typestore.types['rosgraph_msgs/msg/Clock']
    inf = QosTime(9223372036, 854775807)
    qos = Qos(QosHistory.KEEP_LAST, 7, QosReliability.RELIABLE, QosDurability.VOLATILE, inf, inf,
              QosLiveliness.AUTOMATIC, inf, False)
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        control = writer.add_connection('/planner/control', ControlCommand.__msgtype__, typestore=typestore,
                                        offered_qos_profiles=[qos])
        clock = writer.add_connection('/clock', Clock.__msgtype__, typestore=typestore, offered_qos_profiles=[qos])
        for i in range(5):
            msg = ControlCommand(header=Header(stamp=Time(sec=i, nanosec=0), frame_id=f'f{i}'),
                                 acceleration=i / 2, steering=-i / 4)
            writer.write(control, 1_000_000_000 + i * 100_000_000,
                         typestore.serialize_cdr(msg, ControlCommand.__msgtype__))
        for i in range(3):
            msg = Clock(clock=Time(sec=10 + i, nanosec=0))
            writer.write(clock, 1_050_000_000 + i * 100_000_000, typestore.serialize_cdr(msg, Clock.__msgtype__))


if __name__ == '__main__':
    main()
