"""One rollout actor process: environments + CPU policy + learner connection around the pure rollout loop.

Used by the Ray actor (`actors/ray_actor.py`) and by `physhsi actor` (standalone). It registers with the
learner (retrying with capped exponential backoff while the learner is unreachable), waits for weights,
then loops: refresh the policy between fragments when a newer version exists (evaluated with numpy,
`actors/fast_policy.py`: torch's per-op overhead was 11% of an actor core), collect T x M, hand the
fragment to the credit-limited stream (its own thread does the network write), heartbeat in the
background and honour `paused`. A learner restart is survived: the stream reconnects and resends
unacknowledged fragments, the heartbeat re-registers.
"""

from __future__ import annotations

import logging
import socket
import threading
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from actors.fast_policy import NumpyPolicy, fast_policy
from actors.rollout import FragmentMeta, rollout_loop
from physhsi.config import Config
from physhsi.fragment import Fragment
from physhsi.models import InferencePolicy, PolicyState
from physhsi.seeding import derive_seed

if TYPE_CHECKING:
    from physhsi.envs.vec_env import VecEnv
    from physhsi.interfaces import WeightSource, WeightsSnapshot
    from transport.client import FragmentStream, LearnerClient

log = logging.getLogger(__name__)
R = TypeVar("R")
_Identity = tuple[str, str, int, str]  # (actor_id, host, num_envs, incarnation): what register() takes


@dataclass
class WorkerOptions:
    """Where the learner is and how to reach it."""

    learner: str  # host:port of the learner's gRPC endpoint
    token: str = ""
    redis_url: str = ""  # weights from Redis instead of the gRPC stream
    max_backoff_s: float = 10.0
    max_fragments: int | None = None  # stop after this many (tests, benchmarks)


@dataclass
class WorkerStats:
    """What one worker run did."""

    fragments: int = 0
    samples: int = 0
    policy_versions: list[int] = field(default_factory=list)
    reconnects: int = 0


def new_incarnation() -> str:
    """Returns a fresh incarnation id (new on every process start)."""
    return uuid.uuid4().hex[:12]


def retry(fn: Callable[[], R], stop: threading.Event, what: str, max_backoff_s: float) -> R | None:
    """Calls `fn()` until it succeeds, sleeping 0.2 s, 0.4 s, ... (capped) between tries; None if stopped."""
    delay = 0.2
    while not stop.is_set():
        try:
            return fn()
        except Exception as exc:  # unreachable learner, Redis restart, ...: retry, say so once per try
            log.warning("%s failed (%s); retrying in %.1f s", what, exc, delay)
            stop.wait(delay)
            delay = min(delay * 2, max_backoff_s)
    return None


def _load_policy(arrays: dict[str, np.ndarray]) -> NumpyPolicy | InferencePolicy:
    """Returns the actor's policy for weight `arrays`: validated by InferencePolicy, run with numpy."""
    return fast_policy(InferencePolicy.from_state(PolicyState.from_arrays(arrays)))


class _PolicyHolder:
    """Keeps the newest policy; `get()` swaps in a newer version only between fragments."""

    def __init__(self, source: WeightSource, first: WeightsSnapshot) -> None:
        self.source = source
        self.policy = _load_policy(first.arrays)

    def get(self) -> NumpyPolicy | InferencePolicy:
        """Returns the newest policy (polling the weight source without waiting)."""
        try:
            snap = self.source.poll(self.policy.version, timeout=0.0)
        except Exception as exc:  # weight store briefly unreachable: keep acting with what we have
            log.warning("weight poll failed (%s); keeping version %d", exc, self.policy.version)
            snap = None
        if snap is not None and snap.version > self.policy.version:
            self.policy = _load_policy(snap.arrays)
        return self.policy


def _weight_source(client: LearnerClient, opts: WorkerOptions, cfg: Config, actor_id: str) -> WeightSource:
    if opts.redis_url:
        from transport.weights_redis import RedisWeightSource, redis_client

        return RedisWeightSource(redis_client(opts.redis_url), cfg.service.redis_prefix)
    return client.weights(actor_id)


def _heartbeat_loop(
    client: LearnerClient,
    identity: _Identity,
    holder: _PolicyHolder,
    paused: threading.Event,
    stop: threading.Event,
    period: float,
    next_seq: Callable[[], int],
) -> None:
    """Heartbeats every `period` s; registers again (at `next_seq()`) when the learner lost the actor."""
    actor_id, host, num_envs, incarnation = identity
    while not stop.wait(period):
        try:
            reply = client.heartbeat(actor_id, incarnation, holder.policy.version)
            if not reply.known:  # seqs keep counting: tell the learner where this incarnation stands
                client.register(actor_id, host, num_envs, incarnation, next_seq=next_seq())
            if reply.paused:
                paused.set()
            else:
                paused.clear()
        except Exception as exc:  # learner restarting: the stream and the next beat will recover
            log.debug("heartbeat failed: %s", exc)


def _make_sink(
    stream: FragmentStream, paused: threading.Event, stop: threading.Event, stats: WorkerStats
) -> Callable[[Fragment], None]:
    """Returns the rollout sink: waits while paused, then hands the fragment to the credit-limited stream."""

    def sink(fragment: Fragment) -> None:
        while paused.is_set() and not stop.is_set():
            stop.wait(0.2)
        while not stop.is_set():
            try:
                stream.send(fragment, timeout=1.0)
            except TimeoutError:
                continue  # no credit yet (learner busy or reconnecting): keep waiting, nothing is lost
            stats.fragments += 1
            stats.samples += fragment.num_samples
            if not stats.policy_versions or stats.policy_versions[-1] != fragment.policy_version:
                stats.policy_versions.append(fragment.policy_version)
            return

    return sink


def _make_envs(cfg: Config, seed: int) -> VecEnv:
    from physhsi.envs import make_vec_env, rsi_sampler
    from physhsi.envs.motion_hooks import reference_tracks

    return make_vec_env(
        cfg.task.name,
        cfg,
        cfg.actors.envs_per_actor,
        seed=seed % (2**31),
        reset_state_sampler=rsi_sampler(cfg),
        tracking=reference_tracks(cfg),
    )


def run_worker(
    cfg: Config, opts: WorkerOptions, actor_id: str, stop: threading.Event, incarnation: str | None = None
) -> WorkerStats:
    """Runs one actor until `stop` is set (or `opts.max_fragments`); returns what it did."""
    import torch

    from transport.client import LearnerClient

    torch.set_num_threads(max(1, cfg.actors.torch_threads))
    incarnation = incarnation or new_incarnation()
    stats = WorkerStats()
    seed = derive_seed(cfg.env.seed, actor_id, incarnation)
    envs = _make_envs(cfg, seed)
    client = LearnerClient(opts.learner, opts.token, cfg.service.max_message_bytes)
    identity = (actor_id, socket.gethostname(), envs.num_envs, incarnation)
    connected = _connect(client, identity, cfg, opts, stop)
    if connected is None:  # stopped before the learner answered
        client.close()
        return stats
    max_unacked, source, first = connected
    holder = _PolicyHolder(source, first)
    stream = client.fragment_stream(max_unacked, register=identity)
    paused = threading.Event()
    beat_args = (client, identity, holder, paused, stop, cfg.actors.heartbeat_seconds, stream.resume_seq)
    threading.Thread(target=_heartbeat_loop, args=beat_args, daemon=True).start()
    meta = FragmentMeta(actor_id=actor_id, incarnation=incarnation, task=cfg.task.name)
    rng = np.random.default_rng(seed)
    try:
        sink = _make_sink(stream, paused, stop, stats)
        rollout_loop(envs, holder.get, sink, cfg.ppo.horizon, meta, rng, stop.is_set, opts.max_fragments)
        stream.flush(timeout=10.0)  # drain: what was sent is acknowledged before we go
    finally:
        stats.reconnects = stream.reconnects
        stop.set()
        stream.close()
        source.close()
        client.close()
    return stats


def _connect(
    client: LearnerClient, identity: _Identity, cfg: Config, opts: WorkerOptions, stop: threading.Event
) -> tuple[int, WeightSource, WeightsSnapshot] | None:
    """Registers (retrying until the learner answers) and fetches the first weights; returns (the learner's
    credit limit, the weight source, the first snapshot), or None when `stop` was set first."""
    reply = retry(
        lambda: client.register(*identity), stop, f"register with learner {opts.learner}", opts.max_backoff_s
    )
    source = _weight_source(client, opts, cfg, identity[0])
    first = retry(lambda: _first_weights(source, stop), stop, "fetch first weights", opts.max_backoff_s)
    if reply is None or first is None:
        source.close()
        return None
    return reply.max_unacked or 1, source, first


def _first_weights(source: WeightSource, stop: threading.Event) -> WeightsSnapshot | None:
    while not stop.is_set():
        snap = source.poll(-1, timeout=1.0)
        if snap is not None:
            return snap
    return None
