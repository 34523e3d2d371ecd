"""Fragment and weight (de)serialization: numpy <-> physhsi.v1 protobuf messages, raw little-endian bytes.

Decoding is the trust boundary of the learner: every function here either returns well-formed numpy data
or raises `DataError` naming the offending field. No pickle is involved anywhere.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from google.protobuf.message import DecodeError

from physhsi.errors import DataError
from physhsi.fragment import Fragment, ValueBounds
from physhsi.humanoid.constants import NUM_DOFS
from protos.physhsi.v1 import fragment_pb2, learner_pb2
from transport.ids import check_id

FRAGMENT_SCHEMA_VERSION = 1
MAX_TENSOR_RANK = 8
MAX_DIM = 1 << 31  # per axis; keeps numpy from overflowing on zero-size tensors with absurd shapes

_DTYPES: dict[int, np.dtype] = {
    fragment_pb2.DTYPE_FLOAT32: np.dtype("<f4"),
    fragment_pb2.DTYPE_FLOAT64: np.dtype("<f8"),
    fragment_pb2.DTYPE_FLOAT16: np.dtype("<f2"),
    fragment_pb2.DTYPE_INT32: np.dtype("<i4"),
    fragment_pb2.DTYPE_INT64: np.dtype("<i8"),
    fragment_pb2.DTYPE_UINT8: np.dtype("u1"),
    fragment_pb2.DTYPE_BOOL: np.dtype("?"),
}
_ENUM_OF: dict[np.dtype, int] = {dt.newbyteorder("="): code for code, dt in _DTYPES.items()}

# Fragment tensor fields and the dtype each must carry on the wire.
FRAGMENT_TENSORS: dict[str, int] = {
    "obs": fragment_pb2.DTYPE_FLOAT32,
    "amp_obs": fragment_pb2.DTYPE_FLOAT32,
    "actions": fragment_pb2.DTYPE_FLOAT32,
    "logp": fragment_pb2.DTYPE_FLOAT32,
    "task_rewards": fragment_pb2.DTYPE_FLOAT32,
    "terminations": fragment_pb2.DTYPE_BOOL,
    "timeouts": fragment_pb2.DTYPE_BOOL,
    "timeout_obs": fragment_pb2.DTYPE_FLOAT32,
}

# Finished-episode vectors [E]: EpisodeStats field -> (Fragment field, wire dtype, numpy dtype).
EPISODE_TENSORS: dict[str, tuple[str, int, type]] = {
    "returns": ("episode_returns", fragment_pb2.DTYPE_FLOAT32, np.float32),
    "successes": ("episode_successes", fragment_pb2.DTYPE_FLOAT32, np.float32),
    "lengths": ("episode_lengths", fragment_pb2.DTYPE_INT32, np.int32),
    "falls": ("episode_falls", fragment_pb2.DTYPE_FLOAT32, np.float32),
}
OPTIONAL_EPISODE_TENSORS = ("lengths", "falls")  # added later: absent in an older actor's message


def dtype_name(code: int) -> str:
    """Returns the DType enum name for `code` (or 'DTYPE_<code>' when the code is unknown)."""
    try:
        return fragment_pb2.DType.Name(code)
    except ValueError:
        return f"DTYPE_{code}"


def encode_tensor(arr: np.ndarray, out: fragment_pb2.Tensor | None = None) -> fragment_pb2.Tensor:
    """Returns `arr` as a Tensor message (C order, little-endian); raises DataError for unsupported dtypes."""
    arr = np.asarray(arr)
    code = _ENUM_OF.get(arr.dtype.newbyteorder("="))
    if code is None:
        raise DataError(f"tensor: unsupported dtype {arr.dtype} (supported: {sorted(map(str, _ENUM_OF))})")
    msg = out if out is not None else fragment_pb2.Tensor()
    msg.dtype = code  # type: ignore[assignment]
    msg.shape[:] = list(arr.shape)
    msg.data = np.ascontiguousarray(arr, dtype=_DTYPES[code]).tobytes()
    return msg


def decode_tensor(msg: fragment_pb2.Tensor, field: str, expect_dtype: int | None = None) -> np.ndarray:
    """Returns a writable numpy array (native byte order) from `msg`; DataError names `field` on any flaw."""
    if expect_dtype is not None and msg.dtype != expect_dtype:
        raise DataError(
            f"fragment field '{field}': expected dtype {dtype_name(expect_dtype)}, got {dtype_name(msg.dtype)}"
        )
    dt = _DTYPES.get(msg.dtype)
    if dt is None:
        raise DataError(f"fragment field '{field}': unknown dtype {dtype_name(msg.dtype)}")
    shape = [int(s) for s in msg.shape]
    if len(shape) > MAX_TENSOR_RANK or any(s < 0 or s > MAX_DIM for s in shape):
        raise DataError(f"fragment field '{field}': invalid shape {shape}")
    expected = math.prod(shape) * dt.itemsize
    if len(msg.data) != expected:
        raise DataError(
            f"fragment field '{field}': {len(msg.data)} bytes for shape {shape} {dt.name} (expected {expected})"
        )
    arr = np.frombuffer(bytearray(msg.data), dtype=dt).reshape(shape)  # bytearray: one copy, writable
    if dt == np.bool_ and arr.size and arr.view(np.uint8).max() > 1:
        raise DataError(f"fragment field '{field}': bool bytes must be 0 or 1")
    return arr.astype(dt.newbyteorder("="), copy=False)


def encode_fragment(frag: Fragment) -> fragment_pb2.TrajectoryFragment:
    """Returns `frag` as a TrajectoryFragment message (float fields cast to float32, bools must be bool)."""
    msg = fragment_pb2.TrajectoryFragment(
        schema_version=FRAGMENT_SCHEMA_VERSION,
        actor_id=frag.actor_id,
        incarnation=frag.incarnation,
        seq=frag.seq,
        policy_version=frag.policy_version,
        task=frag.task,
    )
    for name, code in FRAGMENT_TENSORS.items():
        arr = np.asarray(getattr(frag, name))
        if code == fragment_pb2.DTYPE_BOOL and arr.dtype != np.bool_:
            raise DataError(f"fragment field '{name}': expected dtype bool, got {arr.dtype}")
        if code == fragment_pb2.DTYPE_FLOAT32:
            if arr.dtype.kind != "f":
                raise DataError(f"fragment field '{name}': expected a float dtype, got {arr.dtype}")
            arr = arr.astype(np.float32, copy=False)
        encode_tensor(arr, getattr(msg, name))
    for wire, (name, _, np_dtype) in EPISODE_TENSORS.items():
        arr = np.asarray(getattr(frag, name))
        if np_dtype is np.int32 and arr.size and arr.dtype.kind not in "iu":
            raise DataError(f"fragment field '{name}': expected an integer dtype, got {arr.dtype}")
        encode_tensor(arr.astype(np_dtype, copy=False), getattr(msg.episode_stats, wire))
    return msg


def _decode_episodes(stats: fragment_pb2.EpisodeStats) -> dict[str, np.ndarray]:
    """Returns the Fragment episode fields ([E] vectors) of `stats`; DataError names a malformed one.

    `lengths` / `falls` missing from the message (an older actor) decode to empty vectors.
    """
    out: dict[str, np.ndarray] = {}
    for wire, (name, code, np_dtype) in EPISODE_TENSORS.items():
        field = f"episode_stats.{wire}"
        if wire in OPTIONAL_EPISODE_TENSORS and not stats.HasField(wire):
            out[name] = np.zeros(0, np_dtype)
            continue
        arr = decode_tensor(getattr(stats, wire), field, code)
        if arr.ndim != 1 or not np.all(np.isfinite(arr)):
            raise DataError(
                f"fragment field '{field}': expected a finite [E] vector, got shape {list(arr.shape)}"
            )
        out[name] = arr
    return out


def check_header(msg: fragment_pb2.TrajectoryFragment) -> None:
    """Raises DataError when the schema version or an identifier field of `msg` is unusable.

    Identifiers follow `transport.ids` (1-128 characters of [A-Za-z0-9._:@/-]).
    """
    if msg.schema_version != FRAGMENT_SCHEMA_VERSION:
        raise DataError(
            f"fragment field 'schema_version': unsupported version {msg.schema_version} "
            f"(this learner speaks {FRAGMENT_SCHEMA_VERSION})"
        )
    for name in ("actor_id", "incarnation", "task"):
        check_id(f"fragment field '{name}'", getattr(msg, name))
    if msg.policy_version < 0:
        raise DataError(f"fragment field 'policy_version': must be >= 0, got {msg.policy_version}")


def decode_fragment(
    msg: fragment_pb2.TrajectoryFragment,
    obs_dim: int | None = None,
    amp_dim: int | None = None,
    action_dim: int = NUM_DOFS,
    bounds: ValueBounds | None = None,
) -> Fragment:
    """Returns the validated Fragment carried by `msg` (arrays [T, M, D] as in physhsi.fragment).

    Checks schema version, identifiers, dtypes, byte counts, shapes against the learner's dims and that
    every float is finite and within `bounds` (default `ValueBounds()`); raises DataError naming the
    first bad field.
    """
    check_header(msg)
    arrays = {name: decode_tensor(getattr(msg, name), name, code) for name, code in FRAGMENT_TENSORS.items()}
    arrays.update(_decode_episodes(msg.episode_stats))
    frag = Fragment(
        actor_id=msg.actor_id,
        incarnation=msg.incarnation,
        seq=int(msg.seq),
        policy_version=int(msg.policy_version),
        task=msg.task,
        **arrays,
    )
    frag.validate(obs_dim=obs_dim, amp_dim=amp_dim, action_dim=action_dim, bounds=bounds)
    return frag


def decode_fragment_bytes(
    data: bytes, obs_dim: int | None = None, amp_dim: int | None = None, action_dim: int = NUM_DOFS
) -> Fragment:
    """Returns the validated Fragment serialized in `data`; raises DataError for anything malformed."""
    msg = fragment_pb2.TrajectoryFragment()
    try:
        msg.ParseFromString(data)
    except (DecodeError, ValueError, RuntimeError) as exc:  # protobuf raises these on corrupt input
        raise DataError(f"fragment: not a valid TrajectoryFragment message ({exc})") from exc
    return decode_fragment(msg, obs_dim, amp_dim, action_dim)


def encode_weights(version: int, arrays: Mapping[str, np.ndarray]) -> learner_pb2.WeightsUpdate:
    """Returns a WeightsUpdate holding `version` and the named tensors in sorted-name order."""
    msg = learner_pb2.WeightsUpdate(version=int(version))
    for name in sorted(arrays):
        item = msg.tensors.add(name=name)
        encode_tensor(np.asarray(arrays[name]), item.tensor)
    return msg


def decode_weights(msg: learner_pb2.WeightsUpdate) -> tuple[int, dict[str, np.ndarray]]:
    """Returns (version, {name: array}) from `msg`; raises DataError on malformed or repeated tensors."""
    out: dict[str, np.ndarray] = {}
    for item in msg.tensors:
        if not item.name or item.name in out:
            raise DataError(f"weights: empty or repeated tensor name {item.name!r}")
        out[item.name] = decode_tensor(item.tensor, f"weights.{item.name}")
    return int(msg.version), out


def decode_weights_bytes(data: bytes) -> tuple[int, dict[str, np.ndarray]]:
    """Returns (version, {name: array}) from a serialized WeightsUpdate; DataError when malformed."""
    msg = learner_pb2.WeightsUpdate()
    try:
        msg.ParseFromString(data)
    except (DecodeError, ValueError, RuntimeError) as exc:
        raise DataError(f"weights: not a valid WeightsUpdate message ({exc})") from exc
    return decode_weights(msg)
