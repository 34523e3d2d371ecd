"""Fragment shape and value validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from physhsi.errors import DataError
from physhsi.fragment import Fragment, ValueBounds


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
        ("episode_falls", np.array([0.0, 2.0], np.float32), "'episode_falls': values must be 0 or 1"),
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


def _extreme(frag: Fragment, field: str, value: float) -> Fragment:
    """Returns `frag` with one element of `field` set to `value` (finite, but absurd)."""
    arr = np.array(getattr(frag, field), copy=True)
    arr.reshape(-1)[0] = value
    return dataclasses.replace(frag, **{field: arr})


@pytest.mark.parametrize(
    ("field", "value"),
    [("obs", 3.4e38), ("obs", -3.4e38), ("timeout_obs", 2e4), ("amp_obs", -1e5), ("actions", 101.0),
     ("logp", -2e6), ("task_rewards", 1001.0), ("task_rewards", -1e9)],
)  # fmt: skip
def test_finite_but_extreme_values_are_rejected_naming_the_field(field: str, value: float) -> None:
    frag = _extreme(make_fragment(), field, value)
    with pytest.raises(DataError, match=rf"'{field}': \|value\| .* exceeds the limit"):
        frag.validate(obs_dim=5, amp_dim=6)


def test_bounds_are_configurable() -> None:
    frag = _extreme(make_fragment(), "obs", 5e4)
    frag.validate(obs_dim=5, amp_dim=6, bounds=ValueBounds(obs=1e5))  # within a wider bound
    with pytest.raises(DataError, match=r"'actions'.*limit 0\.5"):
        make_fragment().validate(obs_dim=5, amp_dim=6, bounds=ValueBounds(action=0.5))


@pytest.mark.parametrize(
    ("field", "values", "message"),
    [("episode_successes", [7.0, -3.0], "'episode_successes': values must be 0 or 1"),
     ("episode_successes", [0.5, 1.0], "'episode_successes': values must be 0 or 1"),
     ("episode_falls", [1.0, -3.0], "'episode_falls': values must be 0 or 1"),
     ("episode_returns", [1.0, 3e38], "'episode_returns': |value| 3e+38 exceeds the limit"),
     ("episode_lengths", [3, 2**31 - 1], "'episode_lengths': expected integers >= 1 and <= 10000000")],
)  # fmt: skip
def test_per_episode_values_must_be_in_range(field: str, values: list[float], message: str) -> None:
    episodes = {
        "episode_returns": np.ones(2, np.float32),
        "episode_successes": np.array([0.0, 1.0], np.float32),
        "episode_lengths": np.array([3, 4], np.int32),
        "episode_falls": np.zeros(2, np.float32),
    }
    dtype = np.int32 if field == "episode_lengths" else np.float32
    episodes[field] = np.array(values, dtype)
    frag = dataclasses.replace(make_fragment(), **episodes)
    with pytest.raises(DataError) as err:
        frag.validate(obs_dim=5, amp_dim=6)
    assert message in str(err.value)
    episodes[field] = np.array(values[:0], dtype)  # the same fragment without that vector is valid
    dataclasses.replace(make_fragment(), **episodes).validate(obs_dim=5, amp_dim=6)
