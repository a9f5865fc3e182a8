"""The OrientationBatch flag enum on the bus is the fusion core's Flag, bit for bit."""

from imocap.bus.proto_gen import orientation_pb2
from imocap.core.fusion.flags import Flag


def test_every_core_flag_has_the_same_bit_in_the_proto_enum():
    proto = {
        name.removeprefix("ORIENTATION_FLAG_"): value
        for name, value in orientation_pb2.OrientationFlag.items()
        if value != 0
    }
    assert proto == {f.name: int(f) for f in Flag}
