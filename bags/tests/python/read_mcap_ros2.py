"""Decode every message of an .mcap file with mcap + mcap-ros2-support (schemas from the file).

Usage: read_mcap_ros2.py FILE.mcap. Prints {"profile", "messages": [{"topic", "log_time",
"publish_time", "schema", "msg"}]} as JSON.
"""

import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from plain import plain


def main():
    out = {'messages': []}
    with open(sys.argv[1], 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        out['profile'] = reader.get_header().profile
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            out['messages'].append({
                'topic': channel.topic,
                'log_time': message.log_time,
                'publish_time': message.publish_time,
                'schema': schema.name,
                'msg': plain(decoded),
            })
    json.dump(out, sys.stdout)


if __name__ == '__main__':
    main()
