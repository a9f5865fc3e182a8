from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class ImuBatch(_message.Message):
    __slots__ = ("subject", "sensor", "node_id", "hub_id", "part", "calibrated", "layout", "t_ns", "rx_ns", "seq", "acc", "gyr", "mag", "temp", "status", "t_ns_le", "rx_ns_le", "seq_le", "acc_le", "gyr_le", "mag_le", "temp_le", "status_le")
    SUBJECT_FIELD_NUMBER: _ClassVar[int]
    SENSOR_FIELD_NUMBER: _ClassVar[int]
    NODE_ID_FIELD_NUMBER: _ClassVar[int]
    HUB_ID_FIELD_NUMBER: _ClassVar[int]
    PART_FIELD_NUMBER: _ClassVar[int]
    CALIBRATED_FIELD_NUMBER: _ClassVar[int]
    LAYOUT_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    RX_NS_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    ACC_FIELD_NUMBER: _ClassVar[int]
    GYR_FIELD_NUMBER: _ClassVar[int]
    MAG_FIELD_NUMBER: _ClassVar[int]
    TEMP_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    T_NS_LE_FIELD_NUMBER: _ClassVar[int]
    RX_NS_LE_FIELD_NUMBER: _ClassVar[int]
    SEQ_LE_FIELD_NUMBER: _ClassVar[int]
    ACC_LE_FIELD_NUMBER: _ClassVar[int]
    GYR_LE_FIELD_NUMBER: _ClassVar[int]
    MAG_LE_FIELD_NUMBER: _ClassVar[int]
    TEMP_LE_FIELD_NUMBER: _ClassVar[int]
    STATUS_LE_FIELD_NUMBER: _ClassVar[int]
    subject: str
    sensor: str
    node_id: int
    hub_id: int
    part: str
    calibrated: bool
    layout: int
    t_ns: _containers.RepeatedScalarFieldContainer[int]
    rx_ns: _containers.RepeatedScalarFieldContainer[int]
    seq: _containers.RepeatedScalarFieldContainer[int]
    acc: _containers.RepeatedScalarFieldContainer[float]
    gyr: _containers.RepeatedScalarFieldContainer[float]
    mag: _containers.RepeatedScalarFieldContainer[float]
    temp: _containers.RepeatedScalarFieldContainer[float]
    status: _containers.RepeatedScalarFieldContainer[int]
    t_ns_le: bytes
    rx_ns_le: bytes
    seq_le: bytes
    acc_le: bytes
    gyr_le: bytes
    mag_le: bytes
    temp_le: bytes
    status_le: bytes
    def __init__(self, subject: _Optional[str] = ..., sensor: _Optional[str] = ..., node_id: _Optional[int] = ..., hub_id: _Optional[int] = ..., part: _Optional[str] = ..., calibrated: _Optional[bool] = ..., layout: _Optional[int] = ..., t_ns: _Optional[_Iterable[int]] = ..., rx_ns: _Optional[_Iterable[int]] = ..., seq: _Optional[_Iterable[int]] = ..., acc: _Optional[_Iterable[float]] = ..., gyr: _Optional[_Iterable[float]] = ..., mag: _Optional[_Iterable[float]] = ..., temp: _Optional[_Iterable[float]] = ..., status: _Optional[_Iterable[int]] = ..., t_ns_le: _Optional[bytes] = ..., rx_ns_le: _Optional[bytes] = ..., seq_le: _Optional[bytes] = ..., acc_le: _Optional[bytes] = ..., gyr_le: _Optional[bytes] = ..., mag_le: _Optional[bytes] = ..., temp_le: _Optional[bytes] = ..., status_le: _Optional[bytes] = ...) -> None: ...

class ImuBundle(_message.Message):
    __slots__ = ("subject", "batches")
    SUBJECT_FIELD_NUMBER: _ClassVar[int]
    BATCHES_FIELD_NUMBER: _ClassVar[int]
    subject: str
    batches: _containers.RepeatedCompositeFieldContainer[ImuBatch]
    def __init__(self, subject: _Optional[str] = ..., batches: _Optional[_Iterable[_Union[ImuBatch, _Mapping]]] = ...) -> None: ...
