"""`physhsi status`: print the learner's GET /status as a table (or raw JSON)."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import urllib.error
import urllib.request
from typing import Any

from physhsi.errors import ConfigError
from physhsi.metric_keys import (
    ACTOR_ENVS,
    ACTOR_HOST,
    ACTOR_ID,
    ACTOR_INCARNATION,
    ACTOR_LAST_SEEN_AGE_S,
    ACTOR_POLICY_LAG,
    ACTOR_REJECTS,
    ACTOR_RESTARTS,
    ACTOR_SAMPLES_PER_S,
    ACTOR_STALE,
    ACTORS_FIELD,
    DESIRED_ACTORS_FIELD,
    DISC_AGENT_ACC,
    DISC_AGENT_LOGIT,
    DISC_DEMO_ACC,
    DISC_DEMO_LOGIT,
    DUPLICATES_FIELD,
    EPISODE_LENGTH,
    EPISODE_LENGTH_S,
    EPISODE_RETURN,
    EPISODES_FINISHED_FIELD,
    EVAL_SUCCESS,
    EVAL_TRIALS_FIELD,
    FALL_RATE,
    FRAGMENTS_ACCEPTED_FIELD,
    LOSSES_FIELD,
    PAUSED_FIELD,
    PPO_KEYS,
    QUEUE_CAPACITY_FIELD,
    QUEUE_DEPTH_FIELD,
    RATE_LIMITED_FIELD,
    REJECTED_FIELD,
    SAMPLES_PER_S,
    SAMPLES_PER_S_60S_FIELD,
    SAMPLES_RECEIVED,
    SAMPLES_TRAINED,
    STALE_DROPPED_FIELD,
    STATUS_PATHS,
    STYLE_REWARD,
    SUCCESS_RATE,
    TASK_REWARD,
    UPDATES,
    UPTIME_FIELD,
    VERSION,
    status_value,
)

HELP = "show the learner's status (weights, throughput, training metrics, per-actor table)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds --learner HOST:PORT (the HTTP status address), --json, --watch, --token."""
    parser.add_argument("--learner", default="127.0.0.1:8080", metavar="HOST:PORT", help="status endpoint")
    parser.add_argument("--json", action="store_true", help="print the raw JSON document")
    parser.add_argument("--watch", action="store_true", help="refresh every --interval seconds until Ctrl-C")
    parser.add_argument("--interval", type=float, default=2.0, help="seconds between refreshes with --watch")
    parser.add_argument("--token", help="shared secret (else $PHYSHSI_TOKEN)")


def fetch_status(address: str, token: str = "", timeout: float = 5.0) -> dict[str, Any]:
    """Returns the JSON document of http://`address`/status; ConfigError when unreachable or refused."""
    req = urllib.request.Request(f"http://{address}/status")
    if token:
        req.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(req, timeout=timeout) as resp:
            return json.loads(resp.read())
    except urllib.error.HTTPError as exc:
        raise ConfigError(
            f"--learner {address}: HTTP {exc.code} ({'wrong or missing --token' if exc.code == 401 else exc.reason})"
        ) from None
    except (urllib.error.URLError, OSError) as exc:
        raise ConfigError(f"--learner {address}: cannot reach the status endpoint ({exc})") from None


def printable(text: str) -> str:
    """Returns `text` with every non-printable character (control, escape, bidi, ...) as a Python escape.

    The status document carries ids an actor (or whatever wrote to Redis) chose: printed raw, `\x1b[31m`
    would recolour or rewrite the operator's terminal.
    """
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else ascii(c)[1:-1] for c in text)


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3g}"
    return printable(str(value))


def _at(doc: dict[str, Any], path: str) -> Any:
    """Returns the status field at dotted `path` (a `metric_keys` field), None where it is absent."""
    return status_value(doc, path)


def _metric(doc: dict[str, Any], key: str) -> str:
    """Returns the status field of metric `key` (`metric_keys.STATUS_PATHS`), formatted; '-' if absent."""
    return _fmt(_at(doc, STATUS_PATHS[key]))


def _episodes_line(doc: dict[str, Any]) -> str:
    """Returns the episodes line: counts, return, success / fall rate, mean length (control steps, s)."""
    return (
        f"episodes finished {_fmt(_at(doc, EPISODES_FINISHED_FIELD))}  "
        f"return {_metric(doc, EPISODE_RETURN)}  success {_metric(doc, SUCCESS_RATE)}  "
        f"fall_rate {_metric(doc, FALL_RATE)}  "
        f"length {_metric(doc, EPISODE_LENGTH)} steps ({_metric(doc, EPISODE_LENGTH_S)} s)   "
        f"eval success {_metric(doc, EVAL_SUCCESS)} ({_fmt(_at(doc, EVAL_TRIALS_FIELD))} trials)"
    )


def _training_lines(doc: dict[str, Any]) -> list[str]:
    """Returns the reward/discriminator line and the PPO line; a field an older learner lacks shows '-'."""
    return [
        f"task reward {_metric(doc, TASK_REWARD)}  style reward {_metric(doc, STYLE_REWARD)}  "
        f"disc acc demo {_metric(doc, DISC_DEMO_ACC)} agent {_metric(doc, DISC_AGENT_ACC)}  "
        f"disc logit demo {_metric(doc, DISC_DEMO_LOGIT)} agent {_metric(doc, DISC_AGENT_LOGIT)}",
        "ppo " + "  ".join(f"{k}={_metric(doc, k)}" for k in PPO_KEYS),
    ]


def _counts_lines(doc: dict[str, Any]) -> list[str]:
    """Returns the version / samples / fragments lines: counts, rates (transitions/s over 10 s, 60 s)."""
    rates = (_at(doc, STATUS_PATHS[SAMPLES_PER_S]), _at(doc, SAMPLES_PER_S_60S_FIELD))
    return [
        f"weight version {_at(doc, STATUS_PATHS[VERSION])}   updates {_at(doc, STATUS_PATHS[UPDATES])}   "
        f"uptime {_at(doc, UPTIME_FIELD):.0f} s",
        f"samples received {_at(doc, STATUS_PATHS[SAMPLES_RECEIVED])}  "
        f"trained {_at(doc, STATUS_PATHS[SAMPLES_TRAINED])}  "
        f"rate {rates[0]:.1f}/s (10 s) {rates[1]:.1f}/s (60 s)",
        f"fragments accepted {_at(doc, FRAGMENTS_ACCEPTED_FIELD)}  duplicates {_at(doc, DUPLICATES_FIELD)}  "
        f"stale {_at(doc, STALE_DROPPED_FIELD)}  rejected {_at(doc, REJECTED_FIELD)}  "
        f"rate-limited {_at(doc, RATE_LIMITED_FIELD)}   "
        f"queue {_at(doc, QUEUE_DEPTH_FIELD)}/{_at(doc, QUEUE_CAPACITY_FIELD)}",
    ]


# The actor table's columns: fields of an `actors` row.
ACTOR_COLUMNS = (ACTOR_ID, ACTOR_HOST, ACTOR_ENVS, ACTOR_INCARNATION, ACTOR_LAST_SEEN_AGE_S,
                 ACTOR_SAMPLES_PER_S, ACTOR_POLICY_LAG, ACTOR_REJECTS, ACTOR_RESTARTS,
                 ACTOR_STALE)  # fmt: skip


def _actor_table(actors: list[dict[str, Any]]) -> list[str]:
    """Returns the actor table: a header line (the `ACTOR_COLUMNS`) and one line per actor row."""
    rows = [[_fmt(a[c]) for c in ACTOR_COLUMNS] for a in actors]
    # no actors: the header alone
    widths = [max([len(c), *(len(r[i]) for r in rows)]) for i, c in enumerate(ACTOR_COLUMNS)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(ACTOR_COLUMNS, widths, strict=True))]
    return lines + ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in rows]


def format_status(doc: dict[str, Any]) -> str:
    """Returns a human-readable summary plus one table row per actor; non-printable characters escaped."""
    losses = _at(doc, LOSSES_FIELD)
    lines = [
        *_counts_lines(doc),
        "losses " + ("  ".join(f"{k}={_fmt(v)}" for k, v in losses.items()) or "-"),
        *_training_lines(doc),
        _episodes_line(doc),
        f"control desired_actors={_at(doc, DESIRED_ACTORS_FIELD)} paused={_at(doc, PAUSED_FIELD)}",
        "",
        *_actor_table(_at(doc, ACTORS_FIELD)),
    ]
    return "\n".join(printable(line) for line in lines)  # also keys (loss names) that skip _fmt


def run(args: argparse.Namespace) -> int:
    """Prints the status once (or repeatedly with --watch); returns 0."""
    token = args.token or os.environ.get("PHYSHSI_TOKEN", "")
    while True:
        doc = fetch_status(args.learner, token)
        text = json.dumps(doc, indent=2) if args.json else format_status(doc)
        if args.watch and sys.stdout.isatty():
            print("\x1b[2J\x1b[H", end="")
        print(text, flush=True)
        if not args.watch:
            return 0
        time.sleep(args.interval)
