"""Every training metric's name, said once: from the learner's update to metrics.csv and the dashboard.

A metric's *key* is its name in `Learner.update()`'s dict (and so in the status document's `last_update`),
its metrics.csv column and its dashboard series. `STATUS_PATHS` maps a key to the status-document field
that carries it (docs/status-schema.md, "Metric names"): the status sections keep their published layout
(`discriminator.demo_accuracy`, ...), and the learner service fills the `FROM_UPDATE` fields from the last
update's metric of that key. The dashboard's JavaScript cannot import this module;
tests/unit/test_metric_keys.py checks that the page uses these keys and paths.

This module imports nothing, so every layer (learner core, service, driver, CLI, plots) can use it.
"""

from __future__ import annotations

# ---------------------------------------------------------------- Learner.update() keys
POLICY_LOSS = "policy_loss"
VALUE_LOSS = "value_loss"
BOUNDS_LOSS = "bounds_loss"
DISC_LOSS = "disc_loss"
DISC_BCE = "disc_bce"
DISC_GRAD_PENALTY = "disc_grad_penalty"
DISC_DEMO_ACC = "disc_demo_acc"
DISC_AGENT_ACC = "disc_agent_acc"
DISC_DEMO_LOGIT = "disc_demo_logit"
DISC_AGENT_LOGIT = "disc_agent_logit"
GRAD_NORM_POLICY = "grad_norm_policy"
GRAD_NORM_VALUE = "grad_norm_value"
GRAD_NORM_DISC = "grad_norm_disc"
APPROX_KL = "approx_kl"
CLIP_FRACTION = "clip_fraction"
CLIP_FRACTION_FIRST = "clip_fraction_first"
EXPLAINED_VARIANCE = "explained_variance"
LEARNING_RATE = "learning_rate"
ACTION_STD = "action_std"
IS_WEIGHT_MEAN = "is_weight_mean"
POLICY_LAG = "policy_lag"
TASK_REWARD = "task_reward"
STYLE_REWARD = "style_reward"
REWARD = "reward"
VALUE_MEAN = "value_mean"
RETURN_MEAN = "return_mean"
ADVANTAGE_STD = "advantage_std"
BATCH_SAMPLES = "batch_samples"
VERSION = "version"
EPISODE_RETURN = "episode_return"
EPISODES = "episodes"
SUCCESS_RATE = "success_rate"
EPISODE_LENGTH = "episode_length"
EPISODE_LENGTH_S = "episode_length_s"
FALL_RATE = "fall_rate"
# The learner's counters (`Learner.counters`), also in every update's dict.
FRAGMENTS_RECEIVED = "fragments_received"
SAMPLES_RECEIVED = "samples_received"
SAMPLES_TRAINED = "samples_trained"
UPDATES = "updates"
COUNTERS = (FRAGMENTS_RECEIVED, SAMPLES_RECEIVED, SAMPLES_TRAINED, UPDATES)

# grad_norm_<module> for each module whose gradient norm is clipped.
GRAD_NORMS = {"policy": GRAD_NORM_POLICY, "value": GRAD_NORM_VALUE, "disc": GRAD_NORM_DISC}
PPO_KEYS = (APPROX_KL, CLIP_FRACTION, EXPLAINED_VARIANCE, LEARNING_RATE, ACTION_STD)
UPDATE_KEYS = (
    POLICY_LOSS,
    VALUE_LOSS,
    BOUNDS_LOSS,
    DISC_LOSS,
    DISC_BCE,
    DISC_GRAD_PENALTY,
    DISC_DEMO_ACC,
    DISC_AGENT_ACC,
    DISC_DEMO_LOGIT,
    DISC_AGENT_LOGIT,
    *GRAD_NORMS.values(),
    *PPO_KEYS,
    CLIP_FRACTION_FIRST,
    IS_WEIGHT_MEAN,
    POLICY_LAG,
    TASK_REWARD,
    STYLE_REWARD,
    REWARD,
    VALUE_MEAN,
    RETURN_MEAN,
    ADVANTAGE_STD,
    BATCH_SAMPLES,
    VERSION,
    EPISODE_RETURN,
    EPISODES,
    SUCCESS_RATE,
    EPISODE_LENGTH,
    EPISODE_LENGTH_S,
    FALL_RATE,
    *COUNTERS,
)
# Older names a core may report instead (read as the key they map to).
UPDATE_ALIASES = {
    TASK_REWARD: "task_reward_mean",
    STYLE_REWARD: "style_reward_mean",
    DISC_AGENT_ACC: "disc_accuracy",
}

# ---------------------------------------------------------------- metrics.csv / dashboard only
WALL_S = "wall_s"
SAMPLES_PER_S = "samples_per_s"
ACTORS_ALIVE = "actors_alive"
EVAL_SUCCESS = "eval_success"

# ---------------------------------------------------------------- status document fields
# Filled by the learner service from the last update's metric of the same key (null where it has none).
FROM_UPDATE = {
    TASK_REWARD: "rewards.task_mean",
    STYLE_REWARD: "rewards.style_mean",
    DISC_AGENT_ACC: "discriminator.agent_accuracy",
    DISC_DEMO_ACC: "discriminator.demo_accuracy",
    DISC_AGENT_LOGIT: "discriminator.agent_logit",
    DISC_DEMO_LOGIT: "discriminator.demo_logit",
    EPISODE_LENGTH: "episodes.episode_length",
    EPISODE_LENGTH_S: "episodes.episode_length_s",
    FALL_RATE: "episodes.fall_rate",
    **{key: f"ppo.{key}" for key in PPO_KEYS},
}
# Every metrics.csv column but `wall_s` and `actors_alive` -> the status field it is read from. The
# `episodes` means are the service's (newest 200 episodes), not the last update's `episode_return` /
# `success_rate`.
STATUS_PATHS = {
    SAMPLES_RECEIVED: "samples.received",
    SAMPLES_TRAINED: "samples.trained",
    SAMPLES_PER_S: "samples.per_second_10s",
    VERSION: "weight_version",
    UPDATES: "updates",
    EPISODE_RETURN: "episodes.return_mean",
    SUCCESS_RATE: "episodes.success_rate",
    EVAL_SUCCESS: "eval.success_rate",
    **FROM_UPDATE,
}

# ---------------------------------------------------------------- metrics.csv
CSV_COLUMNS = (
    WALL_S,
    SAMPLES_RECEIVED,
    SAMPLES_TRAINED,
    SAMPLES_PER_S,
    VERSION,
    UPDATES,
    TASK_REWARD,
    STYLE_REWARD,
    DISC_DEMO_ACC,
    DISC_AGENT_ACC,
    EPISODE_RETURN,
    SUCCESS_RATE,
    ACTORS_ALIVE,
    EVAL_SUCCESS,
    EPISODE_LENGTH,
    EPISODE_LENGTH_S,
    FALL_RATE,
    DISC_DEMO_LOGIT,
    DISC_AGENT_LOGIT,
    *PPO_KEYS,
)
# Column names of metrics.csv files written before the names were unified -> today's key. Read (and
# appended to, when such a run resumes) under the new key.
LEGACY_COLUMNS = {"disc_acc_demo": DISC_DEMO_ACC, "disc_acc_agent": DISC_AGENT_ACC}


def status_value(status: dict, path: str) -> object:
    """Returns the status-document field at dotted `path` (e.g. "discriminator.demo_accuracy"), None if absent."""
    node: object = status
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node
