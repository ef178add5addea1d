"""What two independent readers see of a bag's custom_data.

Usage: read_custom_data.py BAG_DIR. Prints {"rosbags": custom_data as rosbags' rosbag2 reader
reads it from metadata.yaml, "mcap": {name: map} of every MCAP Metadata record of each file,
as the mcap package reads them} as JSON.
"""

import json
import sys
from pathlib import Path

from mcap.reader import make_reader
from rosbags.rosbag2 import Reader


def main():
    bag = Path(sys.argv[1])
    out = {'rosbags': None, 'mcap': {}}
    with Reader(bag) as reader:
        # rosbags 0.11 keeps custom_data with the storage's metadata (no public property).
        out['rosbags'] = reader.storage.metadata.custom
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as f:
            for record in make_reader(f).iter_metadata():
                out['mcap'][record.name] = dict(record.metadata)
    json.dump(out, sys.stdout)


if __name__ == '__main__':
    main()
