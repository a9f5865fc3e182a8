from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class ImuBatch(_message.Message):
    __slots__ = ("subject", "sensor", "node_id", "hub_id", "part", "calibrated", "t_ns", "rx_ns", "seq", "acc", "gyr", "mag", "temp", "status")
    SUBJECT_FIELD_NUMBER: _ClassVar[int]
    SENSOR_FIELD_NUMBER: _ClassVar[int]
    NODE_ID_FIELD_NUMBER: _ClassVar[int]
    HUB_ID_FIELD_NUMBER: _ClassVar[int]
    PART_FIELD_NUMBER: _ClassVar[int]
    CALIBRATED_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    RX_NS_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    ACC_FIELD_NUMBER: _ClassVar[int]
    GYR_FIELD_NUMBER: _ClassVar[int]
    MAG_FIELD_NUMBER: _ClassVar[int]
    TEMP_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    subject: str
    sensor: str
    node_id: int
    hub_id: int
    part: str
    calibrated: bool
    t_ns: _containers.RepeatedScalarFieldContainer[int]
    rx_ns: _containers.RepeatedScalarFieldContainer[int]
    seq: _containers.RepeatedScalarFieldContainer[int]
    acc: _containers.RepeatedScalarFieldContainer[float]
    gyr: _containers.RepeatedScalarFieldContainer[float]
    mag: _containers.RepeatedScalarFieldContainer[float]
    temp: _containers.RepeatedScalarFieldContainer[float]
    status: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, subject: _Optional[str] = ..., sensor: _Optional[str] = ..., node_id: _Optional[int] = ..., hub_id: _Optional[int] = ..., part: _Optional[str] = ..., calibrated: _Optional[bool] = ..., t_ns: _Optional[_Iterable[int]] = ..., rx_ns: _Optional[_Iterable[int]] = ..., seq: _Optional[_Iterable[int]] = ..., acc: _Optional[_Iterable[float]] = ..., gyr: _Optional[_Iterable[float]] = ..., mag: _Optional[_Iterable[float]] = ..., temp: _Optional[_Iterable[float]] = ..., status: _Optional[_Iterable[int]] = ...) -> None: ...
