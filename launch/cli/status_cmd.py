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

from physhsi import metric_keys
from physhsi.errors import ConfigError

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


def _episodes_line(doc: dict[str, Any]) -> str:
    """Returns the episodes line: counts, return, success / fall rate, mean length (control steps, s)."""
    ep, ev = doc.get("episodes") or {}, doc.get("eval") or {}
    return (
        f"episodes finished {_fmt(ep.get('finished'))}  return {_fmt(ep.get('return_mean'))}  "
        f"success {_fmt(ep.get('success_rate'))}  fall_rate {_fmt(ep.get('fall_rate'))}  "
        f"length {_fmt(ep.get('episode_length'))} steps ({_fmt(ep.get('episode_length_s'))} s)   "
        f"eval success {_fmt(ev.get('success_rate'))} ({_fmt(ev.get('trials'))} trials)"
    )


def _training_lines(doc: dict[str, Any]) -> list[str]:
    """Returns the reward/discriminator line and the PPO line; a field an older learner lacks shows '-'."""
    rewards, disc = doc.get("rewards") or {}, doc.get("discriminator") or {}
    ppo = doc.get("ppo") or {}
    return [
        f"task reward {_fmt(rewards.get('task_mean'))}  style reward {_fmt(rewards.get('style_mean'))}  "
        f"disc acc demo {_fmt(disc.get('demo_accuracy'))} agent {_fmt(disc.get('agent_accuracy'))}  "
        f"disc logit demo {_fmt(disc.get('demo_logit'))} agent {_fmt(disc.get('agent_logit'))}",
        "ppo " + "  ".join(f"{k}={_fmt(ppo.get(k))}" for k in metric_keys.PPO_KEYS),
    ]


def format_status(doc: dict[str, Any]) -> str:
    """Returns a human-readable summary plus one table row per actor; non-printable characters escaped."""
    s, f = doc["samples"], doc["fragments"]
    lines = [
        f"weight version {doc['weight_version']}   updates {doc['updates']}   uptime {doc['uptime_s']:.0f} s",
        f"samples received {s['received']}  trained {s['trained']}  rate {s['per_second_10s']:.1f}/s (10 s) "
        f"{s['per_second_60s']:.1f}/s (60 s)",
        f"fragments accepted {f['fragments_accepted']}  duplicates {f['duplicates']}  stale {f['stale_dropped']}  "
        f"rejected {f['rejected']}  rate-limited {f['rate_limited']}   queue {doc['queue']['depth']}/"
        f"{doc['queue']['capacity']}",
        "losses " + ("  ".join(f"{k}={_fmt(v)}" for k, v in doc["losses"].items()) or "-"),
        *_training_lines(doc),
        _episodes_line(doc),
        f"control desired_actors={doc['control']['desired_actors']} paused={doc['control']['paused']}",
    ]
    cols = ("id", "host", "envs", "incarnation", "last_seen_age_s", "samples_per_second", "policy_lag",
            "rejects", "restarts", "stale")  # fmt: skip
    rows = [[_fmt(a[c]) for c in cols] for a in doc["actors"]]
    widths = [max([len(c), *(len(r[i]) for r in rows)]) for i, c in enumerate(cols)]  # no actors: header
    lines.append("")
    lines.append("  ".join(c.ljust(w) for c, w in zip(cols, widths, strict=True)))
    lines += ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in rows]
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
