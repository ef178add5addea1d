"""A `ros2 param` of its own on Eclipse Cyclone DDS: calls a node's rcl_interfaces parameter
services (DDS topics rq/<node>/<service>Request and rr/<node>/<service>Reply, types
rcl_interfaces::srv::dds_::<Service>_Request_ / _Response_; the request is the bare payload, as
in the "enhanced" mapping of Jazzy's default RMW) and listens to /parameter_events.

usage: param_client.py NODE TIMEOUT_S
Prints one JSON document with every answer (see main).
"""
import json
import sys
import time
from dataclasses import dataclass

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, int64, sequence, uint8, uint32, uint64
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

import ros_qos

# rcl_interfaces (Jazzy), field order = wire order.
NOT_SET, BOOL, INTEGER, DOUBLE, STRING = 0, 1, 2, 3, 4


@dataclass
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8
    bool_value: bool
    integer_value: int64
    double_value: float64
    string_value: str
    byte_array_value: sequence[uint8]
    bool_array_value: sequence[bool]
    integer_array_value: sequence[int64]
    double_array_value: sequence[float64]
    string_array_value: sequence[str]


def value(kind, v):
    return ParameterValue(type=kind, bool_value=v if kind == BOOL else False,
                          integer_value=v if kind == INTEGER else 0,
                          double_value=v if kind == DOUBLE else 0.0,
                          string_value=v if kind == STRING else "", byte_array_value=[],
                          bool_array_value=[], integer_array_value=[], double_array_value=[],
                          string_array_value=[])


def plain(v):
    return {BOOL: v.bool_value, INTEGER: v.integer_value, DOUBLE: v.double_value,
            STRING: v.string_value}.get(v.type)


@dataclass
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str
    value: ParameterValue


@dataclass
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool
    reason: str


@dataclass
class FloatingPointRange(IdlStruct, typename="rcl_interfaces::msg::dds_::FloatingPointRange_"):
    from_value: float64
    to_value: float64
    step: float64


@dataclass
class IntegerRange(IdlStruct, typename="rcl_interfaces::msg::dds_::IntegerRange_"):
    from_value: int64
    to_value: int64
    step: uint64


@dataclass
class ParameterDescriptor(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterDescriptor_"):
    name: str
    type: uint8
    description: str
    additional_constraints: str
    read_only: bool
    dynamic_typing: bool
    floating_point_range: sequence[FloatingPointRange, 1]
    integer_range: sequence[IntegerRange, 1]


@dataclass
class ListParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::ListParametersResult_"):
    names: sequence[str]
    prefixes: sequence[str]


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class ParameterEvent(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterEvent_"):
    stamp: Time
    node: str
    new_parameters: sequence[Parameter]
    changed_parameters: sequence[Parameter]
    deleted_parameters: sequence[Parameter]


def srv(name):
    t = "rcl_interfaces::srv::dds_::" + name
    return t + "_Request_", t + "_Response_"


@dataclass
class ListReq(IdlStruct, typename=srv("ListParameters")[0]):
    prefixes: sequence[str]
    depth: uint64


@dataclass
class ListResp(IdlStruct, typename=srv("ListParameters")[1]):
    result: ListParametersResult


@dataclass
class GetReq(IdlStruct, typename=srv("GetParameters")[0]):
    names: sequence[str]


@dataclass
class GetResp(IdlStruct, typename=srv("GetParameters")[1]):
    values: sequence[ParameterValue]


@dataclass
class TypesReq(IdlStruct, typename=srv("GetParameterTypes")[0]):
    names: sequence[str]


@dataclass
class TypesResp(IdlStruct, typename=srv("GetParameterTypes")[1]):
    types: sequence[uint8]


@dataclass
class DescribeReq(IdlStruct, typename=srv("DescribeParameters")[0]):
    names: sequence[str]


@dataclass
class DescribeResp(IdlStruct, typename=srv("DescribeParameters")[1]):
    descriptors: sequence[ParameterDescriptor]


@dataclass
class SetReq(IdlStruct, typename=srv("SetParameters")[0]):
    parameters: sequence[Parameter]


@dataclass
class SetResp(IdlStruct, typename=srv("SetParameters")[1]):
    results: sequence[SetParametersResult]


@dataclass
class AtomicReq(IdlStruct, typename=srv("SetParametersAtomically")[0]):
    parameters: sequence[Parameter]


@dataclass
class AtomicResp(IdlStruct, typename=srv("SetParametersAtomically")[1]):
    result: SetParametersResult


QOS = ros_qos.DEFAULT


class Service:
    def __init__(self, dp, node, name, req, resp):
        self.writer = DataWriter(dp, Topic(dp, f"rq{node}/{name}Request", req, qos=QOS), qos=QOS)
        self.reader = DataReader(dp, Topic(dp, f"rr{node}/{name}Reply", resp, qos=QOS), qos=QOS)
        self.resp = resp

    def call(self, request, deadline, resend=None):
        """Sends `request` (again every `resend` s until a reply: a request sent before
        discovery matched is lost) and returns the first reply, or None at the deadline. Late
        replies to a repeated request are drained first."""
        time.sleep(0.05)
        self.reader.take(N=16)
        sent = 0.0
        while time.time() < deadline:
            if sent == 0.0 or (resend and time.time() - sent > resend):
                self.writer.write(request)
                sent = time.time()
            for r in self.reader.take(N=4):
                if isinstance(r, self.resp):
                    return r
            time.sleep(0.005)
        return None


def param(name, kind, v):
    return Parameter(name=name, value=value(kind, v))


def main():
    node, timeout = sys.argv[1], float(sys.argv[2])
    deadline = time.time() + timeout
    dp = DomainParticipant(0)
    events = DataReader(dp, Topic(dp, "rt/parameter_events", ParameterEvent, qos=QOS), qos=QOS)
    lst = Service(dp, node, "list_parameters", ListReq, ListResp)
    get = Service(dp, node, "get_parameters", GetReq, GetResp)
    types = Service(dp, node, "get_parameter_types", TypesReq, TypesResp)
    desc = Service(dp, node, "describe_parameters", DescribeReq, DescribeResp)
    set_ = Service(dp, node, "set_parameters", SetReq, SetResp)
    atomic = Service(dp, node, "set_parameters_atomically", AtomicReq, AtomicResp)
    out = {}
    # Until discovery has matched both ways, requests are lost: resend the idempotent ones.
    r = lst.call(ListReq(prefixes=[], depth=0), deadline, resend=1.0)
    out["names"] = list(r.result.names) if r else None
    out["prefixes"] = list(r.result.prefixes) if r else None
    r = lst.call(ListReq(prefixes=["node"], depth=1), deadline, resend=1.0)
    out["node_names"] = list(r.result.names) if r else None
    asked = ["node.real_time_factor", "node.episodes", "node.control_topic", "seed", "no.such"]
    r = get.call(GetReq(names=asked), deadline, resend=1.0)
    out["values"] = [plain(v) for v in r.values] if r else None
    r = types.call(TypesReq(names=asked), deadline, resend=1.0)
    out["types"] = list(r.types) if r else None
    r = desc.call(DescribeReq(names=["node.real_time_factor", "node.episodes", "reward.phi"]), deadline,
                  resend=1.0)
    out["descriptors"] = [{
        "name": d.name, "type": d.type, "description": d.description,
        "additional_constraints": d.additional_constraints, "read_only": d.read_only,
        "floating_point_range": [[x.from_value, x.to_value] for x in d.floating_point_range],
        "integer_range": [[x.from_value, x.to_value] for x in d.integer_range],
    } for d in r.descriptors] if r else None
    # Refused: read-only, out of range, wrong type, undeclared.
    r = set_.call(SetReq(parameters=[param("node.episodes", INTEGER, 5),
                                     param("node.real_time_factor", DOUBLE, -1.0),
                                     param("node.real_time_factor", INTEGER, 2),
                                     param("no.such", DOUBLE, 1.0)]), deadline, resend=1.0)
    out["refused"] = [[x.successful, x.reason] for x in r.results] if r else None
    r = atomic.call(AtomicReq(parameters=[param("node.real_time_factor", DOUBLE, 0.0),
                                          param("seed", INTEGER, 3)]), deadline, resend=1.0)
    out["atomic_refused"] = [r.result.successful, r.result.reason] if r else None
    # Accepted: the simulator runs as fast as it can from now on.
    r = atomic.call(AtomicReq(parameters=[param("node.real_time_factor", DOUBLE, 0.0)]), deadline)
    out["accepted"] = [r.result.successful, r.result.reason] if r else None
    out["events"] = []
    while time.time() < deadline and not out["events"]:
        for e in events.take(N=8):
            if isinstance(e, ParameterEvent):
                out["events"].append({"node": e.node, "changed": [[p.name, plain(p.value)]
                                                                   for p in e.changed_parameters]})
        time.sleep(0.01)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
