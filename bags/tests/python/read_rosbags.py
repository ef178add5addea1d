"""Decode every message of a bag with rosbags' AnyReader, types built from the bag's own schemas.

Usage: read_rosbags.py BAG (a rosbag2 directory or a bare .mcap). Prints one JSON document:
{"topics": {name: type}, "messages": [{"topic", "log_time", "msg"}]}.
"""

import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from plain import plain


def main():
    bag = Path(sys.argv[1])
    # An empty typestore: every type must come from the bag's schemas.
    typestore = get_typestore(Stores.EMPTY)
    out = {'topics': {}, 'messages': []}
    with AnyReader([bag], default_typestore=typestore) as reader:
        for conn in reader.connections:
            out['topics'][conn.topic] = conn.msgtype
        for conn, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            out['messages'].append({'topic': conn.topic, 'log_time': timestamp, 'msg': plain(msg)})
    json.dump(out, sys.stdout)


if __name__ == '__main__':
    main()
