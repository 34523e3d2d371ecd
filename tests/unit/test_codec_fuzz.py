"""Fuzzing the fragment decoder: it never crashes, it returns a valid Fragment or raises DataError."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from learner.service.synthetic import synthetic_fragment
from physhsi.errors import DataError
from physhsi.fragment import Fragment
from protos.physhsi.v1 import fragment_pb2
from transport.codec import FRAGMENT_TENSORS, decode_fragment, decode_fragment_bytes, encode_fragment

OBS, AMP = 6, 8
_VALID = encode_fragment(
    synthetic_fragment(np.random.default_rng(0), steps=3, envs=2, obs_dim=OBS, amp_dim=AMP, timeout_prob=0.3)
).SerializeToString()


def _decode_or_data_error(data: bytes) -> None:
    try:
        frag = decode_fragment_bytes(data, OBS, AMP)
    except DataError:
        return
    assert isinstance(frag, Fragment)
    frag.validate(OBS, AMP)  # anything returned must be a valid fragment


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.binary(max_size=2048))
def test_random_bytes(data: bytes) -> None:
    _decode_or_data_error(data)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    st.lists(st.tuples(st.integers(0, len(_VALID) - 1), st.integers(0, 255)), max_size=8), st.integers(0, 64)
)
def test_mutated_valid_message(flips: list[tuple[int, int]], cut: int) -> None:
    data = bytearray(_VALID)
    for pos, value in flips:
        data[pos] = value
    _decode_or_data_error(bytes(data[: len(data) - cut]))


_tensor = st.builds(
    fragment_pb2.Tensor,
    dtype=st.integers(0, 9),
    shape=st.lists(st.integers(-2, 40), max_size=4),
    data=st.binary(max_size=256),
)


@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(FRAGMENT_TENSORS)), _tensor, st.integers(0, 3), st.integers(-3, 3))
def test_structured_tensor_replacement(
    field: str, tensor: fragment_pb2.Tensor, schema: int, version: int
) -> None:
    msg = fragment_pb2.TrajectoryFragment()
    msg.ParseFromString(_VALID)
    getattr(msg, field).CopyFrom(tensor)
    msg.schema_version = schema
    msg.policy_version = version
    try:
        frag = decode_fragment(msg, OBS, AMP)
    except DataError:
        return
    frag.validate(OBS, AMP)
