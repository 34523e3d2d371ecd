"""Every training metric's name, said once: from the learner's update to metrics.csv and the dashboard.

A metric's *key* is its name in `Learner.update()`'s dict (and so in the status document's `last_update`),
its metrics.csv column and its dashboard series. `STATUS_PATHS` maps a key to the status-document field
that carries it (docs/status-schema.md, "Metric names"): the status sections keep their published layout
(`discriminator.demo_accuracy`, ...), and the learner service fills the `FROM_UPDATE` fields from the last
update's metric of that key. The other status fields that `physhsi status` and GET /metrics read are
named here too (`*_FIELD`, `ACTOR_*`), and so are the Prometheus metrics (`PROMETHEUS`). The dashboard's
JavaScript cannot import this module: the status server puts `STATUS_PATHS` into the page when serving it
(learner/service/status/http.py); tests/unit/test_metric_keys.py checks that nothing spells them again.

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

# ---------------------------------------------------------------- other status document fields
# Fields without a metric key that GET /metrics and `physhsi status` read, by status path.
UPTIME_FIELD = "uptime_s"
SAMPLES_ACCEPTED_FIELD = "samples.accepted"
SAMPLES_PER_S_60S_FIELD = "samples.per_second_60s"
FRAGMENTS_FIELD = "fragments"  # {outcome: count}, the outcomes in this order:
FRAGMENT_OUTCOMES = (
    "fragments_received",
    "fragments_accepted",
    "duplicates",
    "stale_dropped",
    "rejected",
    "malformed",
    "rate_limited",
    "core_dropped",
    "updates",  # the same count as the top-level `updates` (there since schema 1)
)
FRAGMENTS_ACCEPTED_FIELD = "fragments.fragments_accepted"
DUPLICATES_FIELD = "fragments.duplicates"
STALE_DROPPED_FIELD = "fragments.stale_dropped"
REJECTED_FIELD = "fragments.rejected"
RATE_LIMITED_FIELD = "fragments.rate_limited"
QUEUE_DEPTH_FIELD = "queue.depth"
QUEUE_CAPACITY_FIELD = "queue.capacity"
LOSSES_FIELD = "losses"  # {name: float}
EPISODES_FINISHED_FIELD = "episodes.finished"
EVAL_TRIALS_FIELD = "eval.trials"
DESIRED_ACTORS_FIELD = "control.desired_actors"
PAUSED_FIELD = "control.paused"
ACTORS_FIELD = "actors"  # [row], one per actor
# Fields of an `actors` row.
ACTOR_ID = "id"
ACTOR_HOST = "host"
ACTOR_ENVS = "envs"
ACTOR_INCARNATION = "incarnation"
ACTOR_LAST_SEEN_AGE_S = "last_seen_age_s"
ACTOR_SAMPLES_PER_S = "samples_per_second"
ACTOR_POLICY_LAG = "policy_lag"
ACTOR_REJECTS = "rejects"
ACTOR_RESTARTS = "restarts"
ACTOR_STALE = "stale"

# ---------------------------------------------------------------- GET /metrics (Prometheus text format)
GAUGE = "gauge"
COUNTER = "counter"  # exposed with `_total` appended: physhsi_updates -> physhsi_updates_total
# One metric family a row, in exposition order: (name, type, help, label, source). Without a label the
# source is the status field of the one sample (a list field: its length); with one it is either a
# {label value: status field} table or the status field of a {label value: number} section.
# fmt: off
PROMETHEUS: tuple[tuple[str, str, str, str, str | dict[str, str]], ...] = (
    ("physhsi_weight_version", GAUGE, "newest published weight version", "", STATUS_PATHS[VERSION]),
    ("physhsi_samples_received", COUNTER, "transitions received", "", STATUS_PATHS[SAMPLES_RECEIVED]),
    ("physhsi_samples_accepted", COUNTER, "transitions accepted", "", SAMPLES_ACCEPTED_FIELD),
    ("physhsi_samples_trained", COUNTER, "transitions trained", "", STATUS_PATHS[SAMPLES_TRAINED]),
    ("physhsi_samples_per_second", GAUGE, "accepted transitions per second", "window",
     {"10s": STATUS_PATHS[SAMPLES_PER_S], "60s": SAMPLES_PER_S_60S_FIELD}),
    ("physhsi_updates", COUNTER, "learner updates", "", STATUS_PATHS[UPDATES]),
    ("physhsi_fragments", COUNTER, "fragments by outcome", "outcome", FRAGMENTS_FIELD),
    ("physhsi_queue_depth", GAUGE, "accepted fragments waiting for the trainer", "", QUEUE_DEPTH_FIELD),
    ("physhsi_loss", GAUGE, "losses of the last update", "name", LOSSES_FIELD),
    ("physhsi_task_reward_mean", GAUGE, "mean goal reward", "", STATUS_PATHS[TASK_REWARD]),
    ("physhsi_style_reward_mean", GAUGE, "mean style reward", "", STATUS_PATHS[STYLE_REWARD]),
    ("physhsi_disc_agent_accuracy", GAUGE, "disc accuracy on agent samples", "",
     STATUS_PATHS[DISC_AGENT_ACC]),
    ("physhsi_episodes_finished", COUNTER, "finished episodes", "", EPISODES_FINISHED_FIELD),
    ("physhsi_episode_return_mean", GAUGE, "mean return of the last 200 episodes", "",
     STATUS_PATHS[EPISODE_RETURN]),
    ("physhsi_episode_success_rate", GAUGE, "success rate of the last 200 episodes", "",
     STATUS_PATHS[SUCCESS_RATE]),
    ("physhsi_eval_success_rate", GAUGE, "success rate of the latest evaluation", "",
     STATUS_PATHS[EVAL_SUCCESS]),
    ("physhsi_actors_registered", GAUGE, "registered actors", "", ACTORS_FIELD),
)
# fmt: on
# Per actor, a gauge each with label `actor` (the row's `id`): (name, help, field of the `actors` row).
PROMETHEUS_ACTOR = (
    ("physhsi_actor_samples_per_second", "accepted transitions/s over 10 s", ACTOR_SAMPLES_PER_S),
    ("physhsi_actor_policy_lag", "learner version minus the actor's policy version", ACTOR_POLICY_LAG),
    ("physhsi_actor_rejects", "invalid fragments", ACTOR_REJECTS),
    ("physhsi_actor_restarts", "new incarnations", ACTOR_RESTARTS),
    ("physhsi_actor_stale", "1 when no heartbeat/fragment within stale_after_seconds", ACTOR_STALE),
)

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
