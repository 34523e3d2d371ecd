from protos.physhsi.v1 import fragment_pb2 as _fragment_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class AckResult(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ACK_RESULT_UNSPECIFIED: _ClassVar[AckResult]
    ACK_RESULT_ACCEPTED: _ClassVar[AckResult]
    ACK_RESULT_DUPLICATE: _ClassVar[AckResult]
    ACK_RESULT_STALE: _ClassVar[AckResult]
ACK_RESULT_UNSPECIFIED: AckResult
ACK_RESULT_ACCEPTED: AckResult
ACK_RESULT_DUPLICATE: AckResult
ACK_RESULT_STALE: AckResult

class FragmentAck(_message.Message):
    __slots__ = ("actor_id", "incarnation", "seq", "result", "credit", "learner_version")
    ACTOR_ID_FIELD_NUMBER: _ClassVar[int]
    INCARNATION_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    RESULT_FIELD_NUMBER: _ClassVar[int]
    CREDIT_FIELD_NUMBER: _ClassVar[int]
    LEARNER_VERSION_FIELD_NUMBER: _ClassVar[int]
    actor_id: str
    incarnation: str
    seq: int
    result: AckResult
    credit: int
    learner_version: int
    def __init__(self, actor_id: _Optional[str] = ..., incarnation: _Optional[str] = ..., seq: _Optional[int] = ..., result: _Optional[_Union[AckResult, str]] = ..., credit: _Optional[int] = ..., learner_version: _Optional[int] = ...) -> None: ...

class WeightsRequest(_message.Message):
    __slots__ = ("actor_id", "have_version")
    ACTOR_ID_FIELD_NUMBER: _ClassVar[int]
    HAVE_VERSION_FIELD_NUMBER: _ClassVar[int]
    actor_id: str
    have_version: int
    def __init__(self, actor_id: _Optional[str] = ..., have_version: _Optional[int] = ...) -> None: ...

class NamedTensor(_message.Message):
    __slots__ = ("name", "tensor")
    NAME_FIELD_NUMBER: _ClassVar[int]
    TENSOR_FIELD_NUMBER: _ClassVar[int]
    name: str
    tensor: _fragment_pb2.Tensor
    def __init__(self, name: _Optional[str] = ..., tensor: _Optional[_Union[_fragment_pb2.Tensor, _Mapping]] = ...) -> None: ...

class WeightsUpdate(_message.Message):
    __slots__ = ("version", "tensors")
    VERSION_FIELD_NUMBER: _ClassVar[int]
    TENSORS_FIELD_NUMBER: _ClassVar[int]
    version: int
    tensors: _containers.RepeatedCompositeFieldContainer[NamedTensor]
    def __init__(self, version: _Optional[int] = ..., tensors: _Optional[_Iterable[_Union[NamedTensor, _Mapping]]] = ...) -> None: ...

class RegisterRequest(_message.Message):
    __slots__ = ("actor_id", "host", "num_envs", "incarnation", "next_seq")
    ACTOR_ID_FIELD_NUMBER: _ClassVar[int]
    HOST_FIELD_NUMBER: _ClassVar[int]
    NUM_ENVS_FIELD_NUMBER: _ClassVar[int]
    INCARNATION_FIELD_NUMBER: _ClassVar[int]
    NEXT_SEQ_FIELD_NUMBER: _ClassVar[int]
    actor_id: str
    host: str
    num_envs: int
    incarnation: str
    next_seq: int
    def __init__(self, actor_id: _Optional[str] = ..., host: _Optional[str] = ..., num_envs: _Optional[int] = ..., incarnation: _Optional[str] = ..., next_seq: _Optional[int] = ...) -> None: ...

class RegisterReply(_message.Message):
    __slots__ = ("schema_version", "weight_version", "max_unacked", "paused", "desired_actors", "obs_dim", "amp_dim", "action_dim", "restarts")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    WEIGHT_VERSION_FIELD_NUMBER: _ClassVar[int]
    MAX_UNACKED_FIELD_NUMBER: _ClassVar[int]
    PAUSED_FIELD_NUMBER: _ClassVar[int]
    DESIRED_ACTORS_FIELD_NUMBER: _ClassVar[int]
    OBS_DIM_FIELD_NUMBER: _ClassVar[int]
    AMP_DIM_FIELD_NUMBER: _ClassVar[int]
    ACTION_DIM_FIELD_NUMBER: _ClassVar[int]
    RESTARTS_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    weight_version: int
    max_unacked: int
    paused: bool
    desired_actors: int
    obs_dim: int
    amp_dim: int
    action_dim: int
    restarts: int
    def __init__(self, schema_version: _Optional[int] = ..., weight_version: _Optional[int] = ..., max_unacked: _Optional[int] = ..., paused: _Optional[bool] = ..., desired_actors: _Optional[int] = ..., obs_dim: _Optional[int] = ..., amp_dim: _Optional[int] = ..., action_dim: _Optional[int] = ..., restarts: _Optional[int] = ...) -> None: ...

class HeartbeatRequest(_message.Message):
    __slots__ = ("actor_id", "incarnation", "policy_version")
    ACTOR_ID_FIELD_NUMBER: _ClassVar[int]
    INCARNATION_FIELD_NUMBER: _ClassVar[int]
    POLICY_VERSION_FIELD_NUMBER: _ClassVar[int]
    actor_id: str
    incarnation: str
    policy_version: int
    def __init__(self, actor_id: _Optional[str] = ..., incarnation: _Optional[str] = ..., policy_version: _Optional[int] = ...) -> None: ...

class HeartbeatReply(_message.Message):
    __slots__ = ("known", "paused", "desired_actors", "weight_version")
    KNOWN_FIELD_NUMBER: _ClassVar[int]
    PAUSED_FIELD_NUMBER: _ClassVar[int]
    DESIRED_ACTORS_FIELD_NUMBER: _ClassVar[int]
    WEIGHT_VERSION_FIELD_NUMBER: _ClassVar[int]
    known: bool
    paused: bool
    desired_actors: int
    weight_version: int
    def __init__(self, known: _Optional[bool] = ..., paused: _Optional[bool] = ..., desired_actors: _Optional[int] = ..., weight_version: _Optional[int] = ...) -> None: ...

class ControlRequest(_message.Message):
    __slots__ = ("desired_actors", "paused")
    DESIRED_ACTORS_FIELD_NUMBER: _ClassVar[int]
    PAUSED_FIELD_NUMBER: _ClassVar[int]
    desired_actors: int
    paused: bool
    def __init__(self, desired_actors: _Optional[int] = ..., paused: _Optional[bool] = ...) -> None: ...

class ControlReply(_message.Message):
    __slots__ = ("desired_actors", "paused")
    DESIRED_ACTORS_FIELD_NUMBER: _ClassVar[int]
    PAUSED_FIELD_NUMBER: _ClassVar[int]
    desired_actors: int
    paused: bool
    def __init__(self, desired_actors: _Optional[int] = ..., paused: _Optional[bool] = ...) -> None: ...

class StatusRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class StatusReply(_message.Message):
    __slots__ = ("json",)
    JSON_FIELD_NUMBER: _ClassVar[int]
    json: str
    def __init__(self, json: _Optional[str] = ...) -> None: ...
