from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class PoseFlag(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    POSE_FLAG_NONE: _ClassVar[PoseFlag]
    POSE_FLAG_SENSOR_MISSING: _ClassVar[PoseFlag]
    POSE_FLAG_WARMING_UP: _ClassVar[PoseFlag]
    POSE_FLAG_LIMIT_VIOLATION: _ClassVar[PoseFlag]
    POSE_FLAG_UNCERTAIN: _ClassVar[PoseFlag]
POSE_FLAG_NONE: PoseFlag
POSE_FLAG_SENSOR_MISSING: PoseFlag
POSE_FLAG_WARMING_UP: PoseFlag
POSE_FLAG_LIMIT_VIOLATION: PoseFlag
POSE_FLAG_UNCERTAIN: PoseFlag

class PoseFrame(_message.Message):
    __slots__ = ("subject", "t_ns", "joint_rotvec", "sigma_aleatoric", "sigma_epistemic", "mode", "model_id", "latency_ns", "flags", "root_position", "uncertain_joints", "implausible_joints")
    SUBJECT_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    JOINT_ROTVEC_FIELD_NUMBER: _ClassVar[int]
    SIGMA_ALEATORIC_FIELD_NUMBER: _ClassVar[int]
    SIGMA_EPISTEMIC_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    LATENCY_NS_FIELD_NUMBER: _ClassVar[int]
    FLAGS_FIELD_NUMBER: _ClassVar[int]
    ROOT_POSITION_FIELD_NUMBER: _ClassVar[int]
    UNCERTAIN_JOINTS_FIELD_NUMBER: _ClassVar[int]
    IMPLAUSIBLE_JOINTS_FIELD_NUMBER: _ClassVar[int]
    subject: str
    t_ns: int
    joint_rotvec: _containers.RepeatedScalarFieldContainer[float]
    sigma_aleatoric: _containers.RepeatedScalarFieldContainer[float]
    sigma_epistemic: _containers.RepeatedScalarFieldContainer[float]
    mode: str
    model_id: str
    latency_ns: int
    flags: int
    root_position: _containers.RepeatedScalarFieldContainer[float]
    uncertain_joints: int
    implausible_joints: int
    def __init__(self, subject: _Optional[str] = ..., t_ns: _Optional[int] = ..., joint_rotvec: _Optional[_Iterable[float]] = ..., sigma_aleatoric: _Optional[_Iterable[float]] = ..., sigma_epistemic: _Optional[_Iterable[float]] = ..., mode: _Optional[str] = ..., model_id: _Optional[str] = ..., latency_ns: _Optional[int] = ..., flags: _Optional[int] = ..., root_position: _Optional[_Iterable[float]] = ..., uncertain_joints: _Optional[int] = ..., implausible_joints: _Optional[int] = ...) -> None: ...
