"""Type hashes of a rosbag2 bag, as rosbags reads and as it computes them.

Usage: digests.py BAG. Prints {topic: {"type", "digest", "rihs01"}}: `digest` is the
`type_description_hash` rosbags reads from metadata.yaml; `rihs01` is rosbags' own RIHS01 hash of
the type it built from the bag's `ros2msg` schema (an empty type store: nothing from elsewhere).
"""

import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

with AnyReader([Path(sys.argv[1])], default_typestore=get_typestore(Stores.EMPTY)) as reader:
    out = {
        c.topic: {'type': c.msgtype, 'digest': c.digest, 'rihs01': reader.typestore.hash_rihs01(c.msgtype)}
        for c in reader.connections
    }
json.dump(out, sys.stdout)
