"""Cyclone DDS IdlStruct types generated from the ROS 2 .msg files (field order = wire order).

`load(msgs_root)` reads `<msgs_root>/msg/*.msg` (package socialdrive_msgs) and
`<msgs_root>/std_interfaces/<pkg>/msg/*.msg`, and returns {"pkg/Type": class}.
"""
import re
import types
from dataclasses import dataclass
from pathlib import Path

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t

PRIMITIVES = {
    "bool": bool, "byte": t.uint8, "char": t.uint8, "int8": t.int8, "uint8": t.uint8,
    "int16": t.int16, "uint16": t.uint16, "int32": t.int32, "uint32": t.uint32,
    "int64": t.int64, "uint64": t.uint64, "float32": t.float32, "float64": t.float64,
    "string": str,
}
# `type name`, optionally followed by a default value (upstream's `float64 w 1`), which is
# not on the wire.
FIELD = re.compile(r"^([A-Za-z0-9_/]+)(\[(\d*)\])?\s+([a-z][a-z0-9_]*)(\s+[^=\s]+)?\s*$")


def parse(path):
    fields = []
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        m = FIELD.match(line)
        if not m:  # constants (`uint8 X=1`) are not wire fields
            if "=" in line:
                continue
            raise ValueError(f"{path}: cannot parse `{line}`")
        fields.append((m.group(1), m.group(2) is not None, m.group(3), m.group(4)))
    return fields


def load(msgs_root):
    root = Path(msgs_root)
    sources = {f"socialdrive_msgs/{p.stem}": p for p in sorted((root / "msg").glob("*.msg"))}
    for p in sorted((root / "std_interfaces").glob("*/msg/*.msg")):
        sources[f"{p.parent.parent.name}/{p.stem}"] = p
    classes = {}

    def build(full):
        if full in classes:
            return classes[full]
        pkg, name = full.split("/")
        annotations = {}
        for typ, is_array, size, field in parse(sources[full]):
            if typ in PRIMITIVES:
                base = PRIMITIVES[typ]
            else:
                dep = typ if "/" in typ else f"{pkg}/{typ}"
                base = build(dep)
            if is_array:
                base = t.array[base, int(size)] if size else t.sequence[base]
            annotations[field] = base
        cls = types.new_class(name, (IdlStruct,), {"typename": f"{pkg}::msg::dds_::{name}_"},
                              lambda ns: ns.update({"__annotations__": annotations}))
        classes[full] = dataclass(cls)
        return classes[full]

    for full in sources:
        build(full)
    return classes
