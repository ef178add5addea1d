"""RIHS01 type hashes computed by rosbags (an independent implementation of REP 2011).

Usage: rihs01.py MSG_DIR PACKAGE
Prints a JSON object {type_name: hash} for every `.msg` file in MSG_DIR (registered as PACKAGE
into rosbags' own Jazzy type store, so the standard types they use are rosbags' Jazzy
definitions, not this repository's copies) and for the standard types socialdrive uses.
"""

import json
import sys
from pathlib import Path

from rosbags.typesys import Stores, get_typestore, get_types_from_msg

msg_dir, package = Path(sys.argv[1]), sys.argv[2]
store = get_typestore(Stores.ROS2_JAZZY)
types = {}
for path in sorted(msg_dir.glob('*.msg')):
    types.update(get_types_from_msg(path.read_text(), f'{package}/msg/{path.stem}'))
store.register(types)
names = sorted(types) + ['builtin_interfaces/msg/Time', 'std_msgs/msg/Header', 'rosgraph_msgs/msg/Clock']
print(json.dumps({name: store.hash_rihs01(name) for name in names}))
