"""Turn decoded ROS messages (rosbags dataclasses, mcap_ros2 dynamic classes) into JSON values."""

import dataclasses


def is_field(name):
    """ROS field names are lower-case; upper-case names are constants, dunders are metadata."""
    return not name.startswith('_') and not name.isupper()


def plain(value):
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if dataclasses.is_dataclass(value):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value) if is_field(f.name)}
    slots = getattr(type(value), '__slots__', None)
    if slots:
        return {s: plain(getattr(value, s)) for s in slots if is_field(s)}
    raise TypeError(f'cannot convert {type(value).__name__} to JSON')
