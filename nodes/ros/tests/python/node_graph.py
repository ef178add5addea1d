"""What `ros2 node list` / `ros2 node info` would show, read with Eclipse Cyclone DDS: the
nodes announced on `ros_discovery_info` (rmw_dds_common/msg/ParticipantEntitiesInfo, Jazzy:
16-byte GIDs) with the topics of their readers and writers, looked up by GID in DDS's own
built-in publication / subscription topics.

usage: node_graph.py SECONDS
Listens that long, then prints {"/ns/node": {"readers": [dds topic...], "writers": [...]}} from
the last announcement of each node while it was alive;
a GID that discovery did not name is listed as "?<hex>".
"""
import json
import sys
import time
from dataclasses import dataclass

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, sequence, uint8
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, 16]


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str
    node_name: str
    reader_gid_seq: sequence[Gid]
    writer_gid_seq: sequence[Gid]


@dataclass
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid
    node_entities_info_seq: sequence[NodeEntitiesInfo]


def main():
    seconds = float(sys.argv[1])
    dp = DomainParticipant(0)
    # The topic has no key: every participant's announcements share one instance, so keep many.
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal,
              Policy.History.KeepLast(256))
    info = DataReader(dp, Topic(dp, "ros_discovery_info", ParticipantEntitiesInfo, qos=qos), qos=qos)
    pubs = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
    subs = BuiltinDataReader(dp, BuiltinTopicDcpsSubscription)
    nodes, topics = {}, {}
    end = time.time() + seconds
    while time.time() < end:
        for s in info.take(N=64):
            if isinstance(s, ParticipantEntitiesInfo):
                # The latest announcement of each node (a participant announces an empty list
                # when its node is gone: those are kept as last seen alive).
                for n in s.node_entities_info_seq:
                    nodes[n.node_namespace.rstrip("/") + "/" + n.node_name] = n
        for rd in (pubs, subs):
            for e in rd.take(N=256):
                if getattr(e, "key", None) is not None and getattr(e, "topic_name", None):
                    topics[e.key.bytes] = e.topic_name
        time.sleep(0.02)

    def name(gid):
        key = bytes(gid.data)
        return topics.get(key, "?" + key.hex())

    out = {fqn: {"readers": sorted(name(g) for g in n.reader_gid_seq),
                 "writers": sorted(name(g) for g in n.writer_gid_seq)} for fqn, n in nodes.items()}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
