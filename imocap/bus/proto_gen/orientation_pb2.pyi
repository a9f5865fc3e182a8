from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class OrientationFlag(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ORIENTATION_FLAG_NONE: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_QUASI_STATIC: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_ACC_DISTURBED: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_MAG_DISTURBED: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_HEADING_GYRO_ONLY: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_GYR_INVALID: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_ACC_INVALID: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_MAG_INVALID: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_TIME_BACKWARDS: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_TIME_GAP: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_RATE_CHANGE: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_CONVERGING: _ClassVar[OrientationFlag]
    ORIENTATION_FLAG_MAG_REF_RESET: _ClassVar[OrientationFlag]
ORIENTATION_FLAG_NONE: OrientationFlag
ORIENTATION_FLAG_QUASI_STATIC: OrientationFlag
ORIENTATION_FLAG_ACC_DISTURBED: OrientationFlag
ORIENTATION_FLAG_MAG_DISTURBED: OrientationFlag
ORIENTATION_FLAG_HEADING_GYRO_ONLY: OrientationFlag
ORIENTATION_FLAG_GYR_INVALID: OrientationFlag
ORIENTATION_FLAG_ACC_INVALID: OrientationFlag
ORIENTATION_FLAG_MAG_INVALID: OrientationFlag
ORIENTATION_FLAG_TIME_BACKWARDS: OrientationFlag
ORIENTATION_FLAG_TIME_GAP: OrientationFlag
ORIENTATION_FLAG_RATE_CHANGE: OrientationFlag
ORIENTATION_FLAG_CONVERGING: OrientationFlag
ORIENTATION_FLAG_MAG_REF_RESET: OrientationFlag

class OrientationBatch(_message.Message):
    __slots__ = ("subject", "sensor", "filter", "layout", "t_ns", "q_world_from_sensor", "cov", "gyr_bias", "flags", "rx_ns", "t_ns_le", "q_world_from_sensor_le", "cov_le", "gyr_bias_le", "flags_le", "rx_ns_le")
    SUBJECT_FIELD_NUMBER: _ClassVar[int]
    SENSOR_FIELD_NUMBER: _ClassVar[int]
    FILTER_FIELD_NUMBER: _ClassVar[int]
    LAYOUT_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    Q_WORLD_FROM_SENSOR_FIELD_NUMBER: _ClassVar[int]
    COV_FIELD_NUMBER: _ClassVar[int]
    GYR_BIAS_FIELD_NUMBER: _ClassVar[int]
    FLAGS_FIELD_NUMBER: _ClassVar[int]
    RX_NS_FIELD_NUMBER: _ClassVar[int]
    T_NS_LE_FIELD_NUMBER: _ClassVar[int]
    Q_WORLD_FROM_SENSOR_LE_FIELD_NUMBER: _ClassVar[int]
    COV_LE_FIELD_NUMBER: _ClassVar[int]
    GYR_BIAS_LE_FIELD_NUMBER: _ClassVar[int]
    FLAGS_LE_FIELD_NUMBER: _ClassVar[int]
    RX_NS_LE_FIELD_NUMBER: _ClassVar[int]
    subject: str
    sensor: str
    filter: str
    layout: int
    t_ns: _containers.RepeatedScalarFieldContainer[int]
    q_world_from_sensor: _containers.RepeatedScalarFieldContainer[float]
    cov: _containers.RepeatedScalarFieldContainer[float]
    gyr_bias: _containers.RepeatedScalarFieldContainer[float]
    flags: _containers.RepeatedScalarFieldContainer[int]
    rx_ns: _containers.RepeatedScalarFieldContainer[int]
    t_ns_le: bytes
    q_world_from_sensor_le: bytes
    cov_le: bytes
    gyr_bias_le: bytes
    flags_le: bytes
    rx_ns_le: bytes
    def __init__(self, subject: _Optional[str] = ..., sensor: _Optional[str] = ..., filter: _Optional[str] = ..., layout: _Optional[int] = ..., t_ns: _Optional[_Iterable[int]] = ..., q_world_from_sensor: _Optional[_Iterable[float]] = ..., cov: _Optional[_Iterable[float]] = ..., gyr_bias: _Optional[_Iterable[float]] = ..., flags: _Optional[_Iterable[int]] = ..., rx_ns: _Optional[_Iterable[int]] = ..., t_ns_le: _Optional[bytes] = ..., q_world_from_sensor_le: _Optional[bytes] = ..., cov_le: _Optional[bytes] = ..., gyr_bias_le: _Optional[bytes] = ..., flags_le: _Optional[bytes] = ..., rx_ns_le: _Optional[bytes] = ...) -> None: ...

class OrientationBundle(_message.Message):
    __slots__ = ("subject", "batches")
    SUBJECT_FIELD_NUMBER: _ClassVar[int]
    BATCHES_FIELD_NUMBER: _ClassVar[int]
    subject: str
    batches: _containers.RepeatedCompositeFieldContainer[OrientationBatch]
    def __init__(self, subject: _Optional[str] = ..., batches: _Optional[_Iterable[_Union[OrientationBatch, _Mapping]]] = ...) -> None: ...
