"""Fragment shape and value validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from physhsi.errors import DataError
from physhsi.fragment import Fragment


def make_fragment(t: int = 4, m: int = 3, do: int = 5, da: int = 6) -> Fragment:
    rng = np.random.default_rng(0)
    timeouts = np.zeros((t, m), bool)
    timeouts[1, 2] = True
    return Fragment(
        actor_id="a",
        incarnation="i",
        seq=0,
        policy_version=0,
        task="sit",
        obs=rng.normal(size=(t + 1, m, do)).astype(np.float32),
        amp_obs=rng.normal(size=(t, m, da)).astype(np.float32),
        actions=rng.normal(size=(t, m, 28)).astype(np.float32),
        logp=rng.normal(size=(t, m)).astype(np.float32),
        task_rewards=rng.random((t, m)).astype(np.float32),
        terminations=np.zeros((t, m), bool),
        timeouts=timeouts,
        timeout_obs=rng.normal(size=(1, do)).astype(np.float32),
    )


def test_valid_fragment_passes() -> None:
    frag = make_fragment()
    frag.validate(obs_dim=5, amp_dim=6)
    assert frag.num_samples == 12


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("obs", np.zeros((4, 3, 5), np.float32), "'obs': expected shape [5, 3, 5]"),
        ("timeout_obs", np.zeros((0, 5), np.float32), "'timeout_obs': expected shape [1, 5]"),
        ("task_rewards", np.full((4, 3), np.nan, np.float32), "'task_rewards': contains NaN"),
        ("terminations", np.zeros((4, 3), np.float32), "'terminations': expected dtype bool"),
        ("episode_lengths", np.ones((2, 1), np.int32), "'episode_lengths': expected shape [2] (or [0])"),
        ("episode_lengths", np.array([3.0, 4.0]), "'episode_lengths': expected integers >= 1"),
        ("episode_lengths", np.array([3, 0], np.int32), "'episode_lengths': expected integers >= 1"),
        ("episode_falls", np.array([0.0, 2.0], np.float32), "'episode_falls': values must lie in [0, 1]"),
        ("episode_falls", np.array([np.nan], np.float32), "'episode_falls': expected finite numbers"),
    ],
)
def test_invalid_fields_are_named(field: str, value: np.ndarray, message: str) -> None:
    frag = dataclasses.replace(make_fragment(), **{field: value})
    with pytest.raises(DataError) as err:
        frag.validate(obs_dim=5, amp_dim=6)
    assert message in str(err.value)


def test_obs_dim_mismatch_is_rejected() -> None:
    with pytest.raises(DataError, match="'obs'"):
        make_fragment().validate(obs_dim=9, amp_dim=6)


def test_step_cannot_be_termination_and_timeout() -> None:
    frag = make_fragment()
    term = frag.timeouts.copy()
    with pytest.raises(DataError, match="cannot be both"):
        dataclasses.replace(frag, terminations=term).validate()
