from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class SegmentFrames(_message.Message):
    __slots__ = ("subject", "segments", "sensors", "t_ns", "q_world_from_segment", "sigma", "stale", "rx_ns", "calibration", "mag_disturbed")
    SUBJECT_FIELD_NUMBER: _ClassVar[int]
    SEGMENTS_FIELD_NUMBER: _ClassVar[int]
    SENSORS_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    Q_WORLD_FROM_SEGMENT_FIELD_NUMBER: _ClassVar[int]
    SIGMA_FIELD_NUMBER: _ClassVar[int]
    STALE_FIELD_NUMBER: _ClassVar[int]
    RX_NS_FIELD_NUMBER: _ClassVar[int]
    CALIBRATION_FIELD_NUMBER: _ClassVar[int]
    MAG_DISTURBED_FIELD_NUMBER: _ClassVar[int]
    subject: str
    segments: _containers.RepeatedScalarFieldContainer[str]
    sensors: _containers.RepeatedScalarFieldContainer[str]
    t_ns: _containers.RepeatedScalarFieldContainer[int]
    q_world_from_segment: _containers.RepeatedScalarFieldContainer[float]
    sigma: _containers.RepeatedScalarFieldContainer[float]
    stale: _containers.RepeatedScalarFieldContainer[bool]
    rx_ns: _containers.RepeatedScalarFieldContainer[int]
    calibration: str
    mag_disturbed: _containers.RepeatedScalarFieldContainer[bool]
    def __init__(self, subject: _Optional[str] = ..., segments: _Optional[_Iterable[str]] = ..., sensors: _Optional[_Iterable[str]] = ..., t_ns: _Optional[_Iterable[int]] = ..., q_world_from_segment: _Optional[_Iterable[float]] = ..., sigma: _Optional[_Iterable[float]] = ..., stale: _Optional[_Iterable[bool]] = ..., rx_ns: _Optional[_Iterable[int]] = ..., calibration: _Optional[str] = ..., mag_disturbed: _Optional[_Iterable[bool]] = ...) -> None: ...

class JointAngles(_message.Message):
    __slots__ = ("subject", "joints", "sequences", "convention", "t_ns", "angles", "sigma")
    SUBJECT_FIELD_NUMBER: _ClassVar[int]
    JOINTS_FIELD_NUMBER: _ClassVar[int]
    SEQUENCES_FIELD_NUMBER: _ClassVar[int]
    CONVENTION_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    ANGLES_FIELD_NUMBER: _ClassVar[int]
    SIGMA_FIELD_NUMBER: _ClassVar[int]
    subject: str
    joints: _containers.RepeatedScalarFieldContainer[str]
    sequences: _containers.RepeatedScalarFieldContainer[str]
    convention: str
    t_ns: _containers.RepeatedScalarFieldContainer[int]
    angles: _containers.RepeatedScalarFieldContainer[float]
    sigma: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, subject: _Optional[str] = ..., joints: _Optional[_Iterable[str]] = ..., sequences: _Optional[_Iterable[str]] = ..., convention: _Optional[str] = ..., t_ns: _Optional[_Iterable[int]] = ..., angles: _Optional[_Iterable[float]] = ..., sigma: _Optional[_Iterable[float]] = ...) -> None: ...
