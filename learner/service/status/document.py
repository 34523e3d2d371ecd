"""The status document (GET /status, the GetStatus RPC): versioned, described in docs/status-schema.md."""

from __future__ import annotations

from typing import Any

from learner.service.control import ControlState
from learner.service.status.tracker import ActorStats, RateWindow, StatusTracker, progress_sections
from physhsi import metric_keys

STATUS_SCHEMA_VERSION = 2


def _actor_rows(
    tracker: StatusTracker, control: ControlState, weight_version: int, stale_after: float
) -> list:
    now = tracker.clock()
    stats = tracker.actor_stats()
    rates = tracker.actor_rates(10.0)
    rows = []
    for rec in control.actors():
        st = stats.get(rec.actor_id) or ActorStats(RateWindow(tracker.clock, now))
        version = st.policy_version if st.policy_version >= 0 else rec.policy_version
        rows.append(
            {
                "id": rec.actor_id,
                "host": rec.host,
                "envs": rec.num_envs,
                "incarnation": rec.incarnation,
                "last_seen": rec.last_seen,
                "last_seen_age_s": round(now - rec.last_seen, 3),
                "samples_per_second": round(rates.get(rec.actor_id, 0.0), 3),
                "policy_version": version,
                "policy_lag": (weight_version - version) if version >= 0 else None,
                "fragments_accepted": st.fragments_accepted,
                "samples_accepted": st.samples_accepted,
                "duplicates": st.duplicates,
                "stale_dropped": st.stale_dropped,
                "rejects": st.rejects,
                "rate_limited": st.rate_limited,
                "last_reject": st.last_reject,
                "restarts": rec.restarts,
                "stale": now - rec.last_seen > stale_after,
            }
        )
    return rows


def build_status(
    tracker: StatusTracker,
    control: ControlState,
    *,
    weight_version: int,
    queue_depth: int,
    queue_capacity: int,
    stale_after: float,
    core_counters: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Returns the status document (schema `STATUS_SCHEMA_VERSION`, see docs/status-schema.md)."""
    t = tracker.totals
    with tracker.lock:
        last = dict(t.last_update)
        totals = {k: v for k, v in vars(t).items() if isinstance(v, int)}
        ckpt = t.last_checkpoint
        progress = progress_sections(tracker)
    return {
        "schema_version": STATUS_SCHEMA_VERSION,
        "time": tracker.clock(),
        "uptime_s": round(tracker.clock() - tracker.started, 3),
        "weight_version": weight_version,
        "samples": {
            "received": totals["samples_received"],
            "accepted": totals["samples_accepted"],
            "trained": totals["samples_trained"],
            "per_second_10s": progress["per_second_10s"],
            "per_second_60s": progress["per_second_60s"],
        },
        "fragments": {k: totals[k] for k in metric_keys.FRAGMENT_OUTCOMES},
        "updates": totals["updates"],
        "losses": {k: v for k, v in last.items() if k.endswith("_loss") or k.endswith("_bce")},
        "rewards": progress["rewards"],
        "discriminator": progress["discriminator"],
        "episodes": progress["episodes"],
        "ppo": progress["ppo"],
        "eval": progress["eval"],
        "queue": {"depth": queue_depth, "capacity": queue_capacity},
        "last_checkpoint": ckpt,
        "control": {"desired_actors": control.desired_actors, "paused": control.paused},
        "last_update": last,
        "core": dict(core_counters or {}),
        "actors": _actor_rows(tracker, control, weight_version, stale_after),
    }
