from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class DType(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    DTYPE_UNSPECIFIED: _ClassVar[DType]
    DTYPE_FLOAT32: _ClassVar[DType]
    DTYPE_FLOAT64: _ClassVar[DType]
    DTYPE_FLOAT16: _ClassVar[DType]
    DTYPE_INT32: _ClassVar[DType]
    DTYPE_INT64: _ClassVar[DType]
    DTYPE_UINT8: _ClassVar[DType]
    DTYPE_BOOL: _ClassVar[DType]
DTYPE_UNSPECIFIED: DType
DTYPE_FLOAT32: DType
DTYPE_FLOAT64: DType
DTYPE_FLOAT16: DType
DTYPE_INT32: DType
DTYPE_INT64: DType
DTYPE_UINT8: DType
DTYPE_BOOL: DType

class Tensor(_message.Message):
    __slots__ = ("dtype", "shape", "data")
    DTYPE_FIELD_NUMBER: _ClassVar[int]
    SHAPE_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    dtype: DType
    shape: _containers.RepeatedScalarFieldContainer[int]
    data: bytes
    def __init__(self, dtype: _Optional[_Union[DType, str]] = ..., shape: _Optional[_Iterable[int]] = ..., data: _Optional[bytes] = ...) -> None: ...

class EpisodeStats(_message.Message):
    __slots__ = ("returns", "successes", "lengths", "falls")
    RETURNS_FIELD_NUMBER: _ClassVar[int]
    SUCCESSES_FIELD_NUMBER: _ClassVar[int]
    LENGTHS_FIELD_NUMBER: _ClassVar[int]
    FALLS_FIELD_NUMBER: _ClassVar[int]
    returns: Tensor
    successes: Tensor
    lengths: Tensor
    falls: Tensor
    def __init__(self, returns: _Optional[_Union[Tensor, _Mapping]] = ..., successes: _Optional[_Union[Tensor, _Mapping]] = ..., lengths: _Optional[_Union[Tensor, _Mapping]] = ..., falls: _Optional[_Union[Tensor, _Mapping]] = ...) -> None: ...

class TrajectoryFragment(_message.Message):
    __slots__ = ("schema_version", "actor_id", "incarnation", "seq", "policy_version", "task", "obs", "amp_obs", "actions", "logp", "task_rewards", "terminations", "timeouts", "timeout_obs", "episode_stats")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    ACTOR_ID_FIELD_NUMBER: _ClassVar[int]
    INCARNATION_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    POLICY_VERSION_FIELD_NUMBER: _ClassVar[int]
    TASK_FIELD_NUMBER: _ClassVar[int]
    OBS_FIELD_NUMBER: _ClassVar[int]
    AMP_OBS_FIELD_NUMBER: _ClassVar[int]
    ACTIONS_FIELD_NUMBER: _ClassVar[int]
    LOGP_FIELD_NUMBER: _ClassVar[int]
    TASK_REWARDS_FIELD_NUMBER: _ClassVar[int]
    TERMINATIONS_FIELD_NUMBER: _ClassVar[int]
    TIMEOUTS_FIELD_NUMBER: _ClassVar[int]
    TIMEOUT_OBS_FIELD_NUMBER: _ClassVar[int]
    EPISODE_STATS_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    actor_id: str
    incarnation: str
    seq: int
    policy_version: int
    task: str
    obs: Tensor
    amp_obs: Tensor
    actions: Tensor
    logp: Tensor
    task_rewards: Tensor
    terminations: Tensor
    timeouts: Tensor
    timeout_obs: Tensor
    episode_stats: EpisodeStats
    def __init__(self, schema_version: _Optional[int] = ..., actor_id: _Optional[str] = ..., incarnation: _Optional[str] = ..., seq: _Optional[int] = ..., policy_version: _Optional[int] = ..., task: _Optional[str] = ..., obs: _Optional[_Union[Tensor, _Mapping]] = ..., amp_obs: _Optional[_Union[Tensor, _Mapping]] = ..., actions: _Optional[_Union[Tensor, _Mapping]] = ..., logp: _Optional[_Union[Tensor, _Mapping]] = ..., task_rewards: _Optional[_Union[Tensor, _Mapping]] = ..., terminations: _Optional[_Union[Tensor, _Mapping]] = ..., timeouts: _Optional[_Union[Tensor, _Mapping]] = ..., timeout_obs: _Optional[_Union[Tensor, _Mapping]] = ..., episode_stats: _Optional[_Union[EpisodeStats, _Mapping]] = ...) -> None: ...
