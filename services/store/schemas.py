"""Which schema a bus key's messages carry in a recording, and each message's hub time (its log time)."""

from __future__ import annotations

from functools import cache

from mcap_protobuf.schema import build_file_descriptor_set

from imocap.bus import keys
from imocap.bus.codec import DECODERS, first_hub_time
from imocap.core.store import foxglove as fox
from imocap.core.store.mcap_file import SchemaSpec


@cache
def schema_of_message(name: str) -> SchemaSpec:
    """The SchemaSpec of protobuf message ``name`` (e.g. "ImuBatch"): its FileDescriptorSet embedded."""
    cls = DECODERS[name][1]
    return SchemaSpec(cls.DESCRIPTOR.full_name, build_file_descriptor_set(cls).SerializeToString())


SKELETON = SchemaSpec(fox.SCHEMA_NAME, fox.SCHEMA_DATA, encoding="jsonschema", message_encoding="json")


@cache
def schema_for(topic: str) -> SchemaSpec | None:
    """SchemaSpec of the messages on bus key ``topic`` (or the skeleton channel); None for keys with no
    message of ours."""
    if topic.startswith("foxglove/"):
        return SKELETON
    name = keys.message_for_key(topic)
    return schema_of_message(name) if name else None


def hub_time(name: str, msg) -> int | None:
    """Hub time of a decoded protobuf message (the first sample's ``t_ns`` of a batch), or None.

    A batch is stamped with its first sample, a bundle with its batches' earliest, so a message's log time is
    when its data begins.
    Events carry hub time only when known (``t_ns`` ≠ 0); Status has none.
    """
    if name in ("ImuBatch", "OrientationBatch"):
        return first_hub_time(msg)  # either array layout
    if name in ("ImuBundle", "OrientationBundle"):
        times = [t for b in msg.batches if (t := first_hub_time(b)) is not None]
        return min(times) if times else None
    if name in ("SegmentFrames", "JointAngles"):
        return int(msg.t_ns[0]) if len(msg.t_ns) else None
    if name == "PoseFrame":
        return int(msg.t_ns)
    if name == "Event":
        return int(msg.t_ns) or None
    return None
