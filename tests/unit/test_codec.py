"""Fragment / weight codec: exact round trips and a DataError naming the field for every malformed input."""

from __future__ import annotations

import numpy as np
import pytest

from learner.service.synthetic import synthetic_fragment
from physhsi.errors import DataError
from physhsi.fragment import Fragment
from protos.physhsi.v1 import fragment_pb2
from transport.codec import (
    FRAGMENT_SCHEMA_VERSION,
    decode_fragment,
    decode_fragment_bytes,
    decode_tensor,
    decode_weights,
    decode_weights_bytes,
    encode_fragment,
    encode_tensor,
    encode_weights,
)

OBS, AMP = 12, 20


def _frag(rng: np.random.Generator, **kw: object) -> Fragment:
    return synthetic_fragment(rng, steps=5, envs=3, obs_dim=OBS, amp_dim=AMP, timeout_prob=0.2, **kw)  # type: ignore[arg-type]


def test_fragment_round_trip_is_exact(rng: np.random.Generator) -> None:
    frag = _frag(rng, seq=7, policy_version=3)
    assert frag.timeouts.any()  # timeout_obs non-empty, so its [K, Do] layout is exercised
    data = encode_fragment(frag).SerializeToString()
    back = decode_fragment_bytes(data, OBS, AMP)
    assert (back.actor_id, back.incarnation, back.seq, back.policy_version, back.task) == (
        "actor-0",
        "inc-0",
        7,
        3,
        "sit",
    )
    for name in ("obs", "amp_obs", "actions", "logp", "task_rewards", "terminations", "timeouts", "timeout_obs",
                 "episode_returns", "episode_successes", "episode_lengths", "episode_falls"):  # fmt: skip
        a, b = getattr(frag, name), getattr(back, name)
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), name
    assert back.obs.flags.writeable


def test_float64_fields_are_sent_as_float32(rng: np.random.Generator) -> None:
    frag = _frag(rng)
    wide = Fragment(**{**vars(frag), "task_rewards": frag.task_rewards.astype(np.float64)})
    msg = encode_fragment(wide)
    assert msg.task_rewards.dtype == fragment_pb2.DTYPE_FLOAT32
    assert decode_fragment(msg, OBS, AMP).task_rewards.dtype == np.float32


def test_encoder_refuses_float_terminations(rng: np.random.Generator) -> None:
    frag = _frag(rng)
    bad = Fragment(**{**vars(frag), "terminations": frag.terminations.astype(np.float32)})
    with pytest.raises(DataError, match="'terminations'"):
        encode_fragment(bad)


def _encoded(rng: np.random.Generator) -> fragment_pb2.TrajectoryFragment:
    return encode_fragment(_frag(rng))


def test_wrong_byte_count_names_field(rng: np.random.Generator) -> None:
    msg = _encoded(rng)
    msg.actions.data = msg.actions.data[:-4]
    with pytest.raises(DataError, match=r"'actions'.*bytes"):
        decode_fragment(msg, OBS, AMP)


def test_wrong_dtype_names_field(rng: np.random.Generator) -> None:
    msg = _encoded(rng)
    arr = np.zeros((5, 3), np.float64)
    encode_tensor(arr, msg.logp)
    with pytest.raises(DataError, match=r"'logp'.*DTYPE_FLOAT32.*DTYPE_FLOAT64"):
        decode_fragment(msg, OBS, AMP)


def test_unknown_dtype_code(rng: np.random.Generator) -> None:
    tensor = fragment_pb2.Tensor(dtype=99, shape=[2], data=b"ab")  # type: ignore[arg-type]
    with pytest.raises(DataError, match=r"'x'.*unknown dtype DTYPE_99"):
        decode_tensor(tensor, "x")


def test_nan_reward_is_rejected(rng: np.random.Generator) -> None:
    frag = _frag(rng)
    rewards = frag.task_rewards.copy()
    rewards[2, 1] = np.nan
    msg = encode_fragment(Fragment(**{**vars(frag), "task_rewards": rewards}))
    with pytest.raises(DataError, match=r"'task_rewards'.*NaN"):
        decode_fragment(msg, OBS, AMP)


def test_unknown_schema_version(rng: np.random.Generator) -> None:
    msg = _encoded(rng)
    msg.schema_version = FRAGMENT_SCHEMA_VERSION + 1
    with pytest.raises(DataError, match="'schema_version'"):
        decode_fragment(msg, OBS, AMP)


@pytest.mark.parametrize(("obs_dim", "amp_dim", "field"), [(OBS + 1, AMP, "obs"), (OBS, AMP - 1, "amp_obs")])
def test_dims_must_match_the_learner(
    rng: np.random.Generator, obs_dim: int, amp_dim: int, field: str
) -> None:
    with pytest.raises(DataError, match=f"'{field}'"):
        decode_fragment(_encoded(rng), obs_dim, amp_dim)


def test_bool_bytes_must_be_zero_or_one(rng: np.random.Generator) -> None:
    msg = _encoded(rng)
    msg.timeouts.data = bytes([2]) + msg.timeouts.data[1:]
    with pytest.raises(DataError, match="'timeouts'"):
        decode_fragment(msg, OBS, AMP)


@pytest.mark.parametrize("field", ["actor_id", "incarnation", "task"])
def test_empty_identifiers(rng: np.random.Generator, field: str) -> None:
    msg = _encoded(rng)
    setattr(msg, field, "")
    with pytest.raises(DataError, match=f"'{field}'"):
        decode_fragment(msg, OBS, AMP)


def test_negative_and_huge_shapes(rng: np.random.Generator) -> None:
    with pytest.raises(DataError, match="invalid shape"):
        decode_tensor(fragment_pb2.Tensor(dtype=fragment_pb2.DTYPE_FLOAT32, shape=[-1], data=b""), "x")
    huge = fragment_pb2.Tensor(dtype=fragment_pb2.DTYPE_UINT8, shape=[0, 2**62, 2**62], data=b"")
    with pytest.raises(DataError, match="'x'"):
        decode_tensor(huge, "x")


def test_garbage_bytes_raise_data_error() -> None:
    with pytest.raises(DataError, match="TrajectoryFragment"):
        decode_fragment_bytes(b"\xff\xff\xff\xff\x0f")


def test_weights_round_trip_any_byte_order(rng: np.random.Generator) -> None:
    arrays = {
        "w": rng.standard_normal((4, 3)).astype(">f4"),  # big-endian input is normalized on the wire
        "version": np.asarray(5, np.int64),
        "mask": np.array([True, False]),
    }
    version, back = decode_weights_bytes(encode_weights(5, arrays).SerializeToString())
    assert version == 5 and sorted(back) == ["mask", "version", "w"]
    assert np.array_equal(back["w"], arrays["w"]) and back["w"].dtype == np.float32
    assert back["version"].shape == () and int(back["version"]) == 5
    msg = encode_weights(1, {"a": np.zeros(2, np.float32)})
    msg.tensors.add(name="a").tensor.CopyFrom(msg.tensors[0].tensor)
    with pytest.raises(DataError, match="repeated"):
        decode_weights(msg)


def _with_episode_stats(frag: Fragment) -> Fragment:
    """Returns `frag` with episode lengths [E] int32 and falls [E] 0/1 matching its finished episodes."""
    e = len(frag.episode_returns)
    lengths = np.arange(1, e + 1, dtype=np.int32) * 7
    falls = (np.arange(e) % 2).astype(np.float32)
    return Fragment(**{**vars(frag), "episode_lengths": lengths, "episode_falls": falls})


def test_episode_lengths_and_falls_round_trip(rng: np.random.Generator) -> None:
    frag = _with_episode_stats(_frag(rng))
    assert len(frag.episode_lengths) > 1
    back = decode_fragment_bytes(encode_fragment(frag).SerializeToString(), OBS, AMP)
    assert back.episode_lengths.dtype == np.int32 and np.array_equal(
        back.episode_lengths, frag.episode_lengths
    )
    assert back.episode_falls.dtype == np.float32 and np.array_equal(back.episode_falls, frag.episode_falls)
    msg = encode_fragment(frag)
    assert msg.episode_stats.lengths.dtype == fragment_pb2.DTYPE_INT32


def test_message_without_lengths_and_falls_decodes_to_empty(rng: np.random.Generator) -> None:
    msg = encode_fragment(_frag(rng))  # an older actor: never sets the two fields
    msg.episode_stats.ClearField("lengths")
    msg.episode_stats.ClearField("falls")
    back = decode_fragment(msg, OBS, AMP)
    assert back.episode_lengths.shape == (0,) and back.episode_lengths.dtype == np.int32
    assert back.episode_falls.shape == (0,) and len(back.episode_returns) > 0


@pytest.mark.parametrize("wire", ["lengths", "falls"])
def test_bad_episode_vector_shape_names_the_field(rng: np.random.Generator, wire: str) -> None:
    frag = _with_episode_stats(_frag(rng))
    msg = encode_fragment(frag)
    values = getattr(frag, f"episode_{wire}")
    encode_tensor(np.stack([values, values]), getattr(msg.episode_stats, wire))  # [2, E], not [E]
    with pytest.raises(DataError, match=rf"'episode_stats\.{wire}'.*\[E\] vector.*shape \[2, "):
        decode_fragment(msg, OBS, AMP)
    encode_tensor(values[:-1], getattr(msg.episode_stats, wire))  # [E-1]: one per episode is required
    with pytest.raises(DataError, match=rf"'episode_{wire}': expected shape \[{len(values)}\]"):
        decode_fragment(msg, OBS, AMP)


def test_episode_vector_dtypes_and_values_are_checked(rng: np.random.Generator) -> None:
    frag = _with_episode_stats(_frag(rng))
    msg = encode_fragment(frag)
    encode_tensor(frag.episode_lengths.astype(np.float32), msg.episode_stats.lengths)
    with pytest.raises(DataError, match=r"'episode_stats\.lengths'.*DTYPE_INT32.*DTYPE_FLOAT32"):
        decode_fragment(msg, OBS, AMP)
    encode_tensor(np.zeros_like(frag.episode_lengths), msg.episode_stats.lengths)
    with pytest.raises(DataError, match=r"'episode_lengths'.*>= 1"):
        decode_fragment(msg, OBS, AMP)
    msg = encode_fragment(frag)
    encode_tensor(frag.episode_falls + 2.0, msg.episode_stats.falls)
    with pytest.raises(DataError, match=r"'episode_falls'.*0 or 1"):
        decode_fragment(msg, OBS, AMP)
    with pytest.raises(DataError, match=r"'episode_lengths'.*integer"):
        encode_fragment(Fragment(**{**vars(frag), "episode_lengths": frag.episode_lengths + 0.5}))
