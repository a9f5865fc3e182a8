from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Event(_message.Message):
    __slots__ = ("subject", "kind", "t_ns", "wall_ns", "sensor", "source", "message", "values", "labels")
    class Kind(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
        __slots__ = ()
        KIND_UNSPECIFIED: _ClassVar[Event.Kind]
        CALIBRATION_ACCEPTED: _ClassVar[Event.Kind]
        CALIBRATION_REJECTED: _ClassVar[Event.Kind]
        DRIFT_CORRECTION_APPLIED: _ClassVar[Event.Kind]
        SENSOR_LOST: _ClassVar[Event.Kind]
        SENSOR_RECOVERED: _ClassVar[Event.Kind]
        MODE_SWITCHED: _ClassVar[Event.Kind]
        PORT_LOST: _ClassVar[Event.Kind]
        PORT_RESTORED: _ClassVar[Event.Kind]
        FILTER_INITIALISED: _ClassVar[Event.Kind]
        FILTER_RESUMED: _ClassVar[Event.Kind]
        FILTER_REINITIALISED: _ClassVar[Event.Kind]
    KIND_UNSPECIFIED: Event.Kind
    CALIBRATION_ACCEPTED: Event.Kind
    CALIBRATION_REJECTED: Event.Kind
    DRIFT_CORRECTION_APPLIED: Event.Kind
    SENSOR_LOST: Event.Kind
    SENSOR_RECOVERED: Event.Kind
    MODE_SWITCHED: Event.Kind
    PORT_LOST: Event.Kind
    PORT_RESTORED: Event.Kind
    FILTER_INITIALISED: Event.Kind
    FILTER_RESUMED: Event.Kind
    FILTER_REINITIALISED: Event.Kind
    class ValuesEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: float
        def __init__(self, key: _Optional[str] = ..., value: _Optional[float] = ...) -> None: ...
    class LabelsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
    SUBJECT_FIELD_NUMBER: _ClassVar[int]
    KIND_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    WALL_NS_FIELD_NUMBER: _ClassVar[int]
    SENSOR_FIELD_NUMBER: _ClassVar[int]
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    VALUES_FIELD_NUMBER: _ClassVar[int]
    LABELS_FIELD_NUMBER: _ClassVar[int]
    subject: str
    kind: Event.Kind
    t_ns: int
    wall_ns: int
    sensor: str
    source: str
    message: str
    values: _containers.ScalarMap[str, float]
    labels: _containers.ScalarMap[str, str]
    def __init__(self, subject: _Optional[str] = ..., kind: _Optional[_Union[Event.Kind, str]] = ..., t_ns: _Optional[int] = ..., wall_ns: _Optional[int] = ..., sensor: _Optional[str] = ..., source: _Optional[str] = ..., message: _Optional[str] = ..., values: _Optional[_Mapping[str, float]] = ..., labels: _Optional[_Mapping[str, str]] = ...) -> None: ...
