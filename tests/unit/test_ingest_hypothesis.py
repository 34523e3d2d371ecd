"""Property: rejected input leaves the learner's state as it was (issue 17, part A).

Hypothesis drives the decoder and the ingest path (the real IngestPipeline, ControlState and StatusTracker
the service composes) with extreme finite values, huge and negative shapes, far-off sequence numbers and
long or odd ids. Each mutation makes the fragment invalid; the test asserts it is refused with DataError
and that normaliser moments, counters and the sizes of every per-id dict are unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from learner.service.control import ControlState
from learner.service.ingest import MAX_SEQ, SEEN_WINDOW, FragmentDims, IngestLimits, IngestPipeline
from learner.service.status.tracker import StatusTracker
from learner.service.synthetic import synthetic_fragment
from physhsi.config import ServiceConfig
from physhsi.errors import DataError
from physhsi.models import RunningNorm
from protos.physhsi.v1 import fragment_pb2
from transport.codec import EPISODE_TENSORS, decode_fragment, encode_fragment, encode_tensor
from transport.ids import MAX_ID_CHARS

OBS, AMP, T, M = 6, 8, 3, 2
Mutation = Callable[[fragment_pb2.TrajectoryFragment], None]
FLOAT_FIELDS = ("obs", "amp_obs", "actions", "logp", "task_rewards", "episode_stats.returns")
TENSOR_FIELDS = ("obs", "amp_obs", "actions", "logp", "task_rewards", "terminations", "timeouts")
WINDOW = 64  # a small seq window for the first-seq property
SETTINGS = settings(
    max_examples=50, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


def _msg(seq: int, actor: str = "a0") -> fragment_pb2.TrajectoryFragment:
    frag = synthetic_fragment(np.random.default_rng(seq), actor_id=actor, incarnation="i0", seq=seq,
                              steps=T, envs=M, obs_dim=OBS, amp_dim=AMP, timeout_prob=0.3)  # fmt: skip
    return encode_fragment(frag)


def _tensor(msg: fragment_pb2.TrajectoryFragment, field: str) -> fragment_pb2.Tensor:
    owner: Any = msg
    for part in field.split("."):
        owner = getattr(owner, part)
    return owner


def _extreme_value(field: str, index: int, value: float) -> Mutation:
    def mutate(msg: fragment_pb2.TrajectoryFragment) -> None:
        tensor = _tensor(msg, field)
        arr = np.frombuffer(tensor.data, np.float32).copy()
        assert arr.size, f"{field} is empty in this fragment: nothing to corrupt"
        arr[index % arr.size] = value
        tensor.data = arr.tobytes()

    return mutate


def _shape(field: str, shape: list[int]) -> Mutation:
    def mutate(msg: fragment_pb2.TrajectoryFragment) -> None:
        _tensor(msg, field).shape[:] = shape

    return mutate


def _episodes(msg: fragment_pb2.TrajectoryFragment) -> int:
    """Returns the number of finished episodes in `msg` (the length of its returns vector)."""
    count = len(msg.episode_stats.returns.data) // 4
    assert count >= 2, "too few finished episodes in this fragment to corrupt"
    return count


def _episode_entry(field: str, index: int, value: float) -> Mutation:
    """Fills episode_stats.<field> with valid ones (a fine value for every episode vector) but one `value`."""

    def mutate(msg: fragment_pb2.TrajectoryFragment) -> None:
        arr = np.ones(_episodes(msg), EPISODE_TENSORS[field][2])
        arr[index % arr.size] = value
        encode_tensor(arr, getattr(msg.episode_stats, field))

    return mutate


def _episode_shape(field: str, delta: int) -> Mutation:
    """Makes episode_stats.<field> `delta` (non-zero, > -E) entries longer or shorter than the others."""

    def mutate(msg: fragment_pb2.TrajectoryFragment) -> None:
        dtype = EPISODE_TENSORS[field][2]
        encode_tensor(np.ones(_episodes(msg) + delta, dtype), getattr(msg.episode_stats, field))

    return mutate


def _both_flags(index: int) -> Mutation:
    """Marks one step as both terminated and timed out (and keeps timeout_obs consistent with timeouts)."""

    def mutate(msg: fragment_pb2.TrajectoryFragment) -> None:
        term = np.frombuffer(msg.terminations.data, np.bool_).copy()
        timeouts = np.frombuffer(msg.timeouts.data, np.bool_).copy()
        hit = np.flatnonzero(timeouts)
        assert hit.size, "no timed-out step in this fragment"
        term[hit[index % hit.size]] = True
        msg.terminations.data = term.tobytes()

    return mutate


def _set(name: str, value: object) -> Mutation:
    return lambda msg: setattr(msg, name, value)


_magnitude = st.floats(min_value=1.01e6, max_value=3.4e38)  # beyond every default bound, still finite
_extremes = st.builds(
    _extreme_value, st.sampled_from(FLOAT_FIELDS), st.integers(0, 1000),
    st.one_of(_magnitude, _magnitude.map(lambda x: -x)),
)  # fmt: skip
_dims = st.integers(-(2**63), 2**63 - 1) | st.integers(-3, 3) | st.just(2**31 + 1)
_shapes = st.builds(_shape, st.sampled_from(TENSOR_FIELDS), st.lists(_dims, max_size=9))
_seqs = st.builds(_set, st.just("seq"), st.integers(4096 + 1, 2**64 - 1))  # newest seen is 0
_bad_ids = st.one_of(
    st.text(min_size=MAX_ID_CHARS + 1, max_size=4 * MAX_ID_CHARS),  # too long
    st.text(max_size=20).map(lambda s: s + "\x1b[31m"),  # escape sequence
    st.text(st.characters(blacklist_characters="a0"), min_size=1, max_size=8).filter(
        lambda s: any(not (c.isascii() and (c.isalnum() or c in "._:@/-")) for c in s)
    ),
    st.from_regex(r"[A-Za-z0-9._:@/-]{1,128}", fullmatch=True).filter(lambda s: s != "a0"),  # unregistered
)
_ids = st.builds(_set, st.sampled_from(["actor_id", "incarnation"]), _bad_ids)
_not_a_flag = st.floats(allow_nan=False, allow_infinity=False, width=32).filter(lambda x: x not in (0.0, 1.0))
_flags = st.builds(_episode_entry, st.sampled_from(["successes", "falls"]), st.integers(0, 1000), _not_a_flag)
_bad_lengths = st.integers(-(2**31), 0) | st.integers(10**7 + 1, 2**31 - 1)  # [1, 1e7] steps is the rule
_lengths = st.builds(_episode_entry, st.just("lengths"), st.integers(0, 1000), _bad_lengths)
_step_flags = st.builds(_both_flags, st.integers(0, T * M - 1))
_episode_shapes = st.builds(
    _episode_shape, st.sampled_from(list(EPISODE_TENSORS)), st.integers(-1, 3).filter(bool)
)


class IngestSide:
    """The ingest side of one service plus the obs normalizer its accepted fragments would feed."""

    def __init__(self, window: int = SEEN_WINDOW) -> None:
        self.control = ControlState(1, max_registered=8)
        self.tracker = StatusTracker()
        service = ServiceConfig(
            max_fragments_per_second_per_actor=0.0, seq_window=window, ingest_queue_fragments=64
        )
        limits = IngestLimits(FragmentDims(OBS, AMP), service)
        self.pipeline = IngestPipeline(limits, self.control, self.tracker, lambda: 0)
        self.norm = RunningNorm(OBS)
        self.control.register("a0", "h", M, "i0")

    def submit(self, msg: fragment_pb2.TrajectoryFragment) -> int | None:
        """Submits `msg`; moves whatever the pipeline queued into the normalizer, as training would."""
        try:
            return self.pipeline.submit(msg, lambda: True)
        finally:
            while (frag := self.pipeline.get(timeout=0.0)) is not None:
                self.norm.update(torch.from_numpy(frag.obs.reshape(-1, OBS)))

    def snapshot(self) -> dict[str, Any]:
        """Returns every piece of state rejected input must not touch (copies)."""
        totals = {
            k: v for k, v in vars(self.tracker.totals).items() if k not in ("fragments_received", "rejected")
        }
        actors = {
            key: {k: v for k, v in vars(st_).items() if k not in ("window", "rejects", "last_reject")}
            for key, st_ in self.tracker.actor_stats().items()
        }
        return {
            "totals": totals,
            "actors": actors,
            "registry": [(r.actor_id, r.incarnation) for r in self.control.actors()],
            "sizes": self.pipeline.state_sizes(),
            "norm": [t.clone() for t in (self.norm.mean, self.norm.var, self.norm.count)],
            "episodes": self.tracker.episodes.section(),
        }


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    norm_a, norm_b = a.pop("norm"), b.pop("norm")
    return a == b and all(torch.equal(x, y) for x, y in zip(norm_a, norm_b, strict=True))


@SETTINGS
@given(st.one_of(_extremes, _shapes, _seqs, _ids, _flags, _lengths, _step_flags, _episode_shapes))
def test_rejected_input_leaves_the_learner_state_unchanged(mutate: Mutation) -> None:
    learner = IngestSide()
    assert learner.submit(_msg(0)) is not None  # a valid fragment first: the state to protect
    before = learner.snapshot()
    bad = _msg(1)
    mutate(bad)
    with pytest.raises(DataError):
        learner.submit(bad)
    after = learner.snapshot()
    assert _same(before, after), (before, after)
    assert learner.tracker.totals.rejected == 1 and len(learner.tracker.actor_stats()) == 1
    assert learner.submit(_msg(1)) is not None  # the honest fragment with that seq still gets in
    assert learner.tracker.totals.fragments_accepted == 2


@SETTINGS
@given(
    first=st.integers(0, 2**20) | st.just(MAX_SEQ),
    seq=st.integers(0, 2**64 - 1) | st.integers(0, 2**20 + 2 * WINDOW) | st.just(MAX_SEQ),
)
def test_a_first_seq_is_accepted_only_within_the_window_of_the_registered_next_seq(
    first: int, seq: int
) -> None:
    """The first fragment of an incarnation: before the fix any seq up to MAX_SEQ was taken, and a first
    2^53-1 made every later normal seq of the incarnation a duplicate."""
    learner = IngestSide(window=WINDOW)
    learner.control.register("a0", "h", M, "i0", next_seq=first)
    before = learner.snapshot()
    msg = _msg(0)
    msg.seq = seq
    if seq < first + WINDOW and seq <= MAX_SEQ:
        assert learner.submit(msg) is not None
        return
    with pytest.raises(DataError, match="fragment field 'seq'"):
        learner.submit(msg)
    after = learner.snapshot()
    assert learner.tracker.actor_stats()["a0"].rejects == 1  # a registered id's row counts the reject
    after.pop("actors"), before.pop("actors")
    assert _same(before, after) and learner.pipeline.state_sizes()["seq_windows"] == 0
    msg.seq = first  # where the actor said it stands
    assert learner.submit(msg) is not None and learner.tracker.totals.fragments_accepted == 1


@SETTINGS
@given(st.one_of(_extremes, _shapes, _flags, _lengths, _step_flags, _episode_shapes))
def test_the_decoder_refuses_extreme_values_and_bad_shapes(mutate: Mutation) -> None:
    msg = _msg(1)
    mutate(msg)
    with pytest.raises(DataError, match=r"fragment fields? '[a-z_.]+'"):
        decode_fragment(msg, OBS, AMP)


@SETTINGS
@given(_extremes)
def test_the_same_values_within_the_bounds_are_accepted(mutate: Mutation) -> None:
    """Controls the property above: the probes do see a change when a fragment is accepted."""
    learner = IngestSide()
    learner.pipeline.limits = IngestLimits(FragmentDims(OBS, AMP), _unbounded())
    before = learner.snapshot()
    msg = _msg(0)
    mutate(msg)
    assert learner.submit(msg) is not None
    assert not _same(before, learner.snapshot())
    assert torch.all(learner.norm.mean.abs() <= 1e6)  # the normalizer clips what got through


def _unbounded() -> ServiceConfig:
    big = 3.5e38  # above float32's largest finite value: nothing finite is out of bounds
    return ServiceConfig(
        max_fragments_per_second_per_actor=0.0, max_abs_obs=big, max_abs_amp_obs=big, max_abs_action=big,
        max_abs_logp=big, max_abs_reward=big, max_abs_episode_return=big, ingest_queue_fragments=64,
    )  # fmt: skip
