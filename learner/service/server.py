"""LearnerService: composes the core, gRPC server, HTTP status server, weight sinks and training loop."""

from __future__ import annotations

import logging
import time
from concurrent import futures
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import grpc

from learner.service.auth import TokenInterceptor, check_bind
from learner.service.control import ControlState, RedisControlMirror
from learner.service.health import NOT_SERVING, HealthServicer
from learner.service.ingest import IngestLimits, IngestPipeline
from learner.service.limits import ConcurrencyLimits, StreamBudget
from learner.service.previews import PreviewStore
from learner.service.servicer import LearnerServicer, ServicerSettings
from learner.service.stats import StatusTracker, build_status
from learner.service.status_http import StatusHTTPServer
from learner.service.trainer_loop import Checkpointer, Core, TrainingLoop, core_counters
from learner.service.version_mark import VersionMarkSink
from learner.service.weights import MultiSink, WeightHub, WeightSink
from learner.service.weights_redis import RedisWeightSink, redis_client
from learner.service.wire import SERVICE_NAME, add_health_servicer, add_learner_servicer
from physhsi.config import Config
from physhsi.errors import ConfigError
from physhsi.fragment import ValueBounds

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ServiceOptions:
    """Everything the service needs to know; build with `from_config`."""

    obs_dim: int
    amp_dim: int
    action_dim: int = 28
    bind: str = "127.0.0.1"
    grpc_port: int = 0
    status_port: int = 0  # -1 = no HTTP server
    token: str = ""
    redis_url: str = ""
    redis_prefix: str = "physhsi"
    max_message_bytes: int = 16 * 1024 * 1024
    fragments_per_second: float = 50.0
    max_unacked: int = 2
    queue_size: int = 8
    max_policy_lag: int = 4
    stale_after: float = 10.0
    desired_actors: int = 2
    max_actors: int = 64  # bounds desired_actors and sizes the stream budget (limits.py)
    workers: int = 16  # threads reserved for short calls, on top of the stream budget
    checkpoint_every: int = 0
    run_dir: str = ""  # '' = no version high-water mark (see version_mark.py)
    bounds: ValueBounds = field(default_factory=ValueBounds)  # largest |value| per fragment field
    seq_window: int = 4096
    max_registered_actors: int = 1024
    expire_after: float = 60.0  # s without heartbeat/fragment before a registration is dropped; 0 = never
    status_max_connections: int = 32  # open HTTP status connections at once (status_http.py)

    @classmethod
    def from_config(cls, cfg: Config, obs_dim: int, amp_dim: int, **overrides: Any) -> ServiceOptions:
        """Returns options from `cfg` (service/actors/ppo/learner sections) with keyword overrides."""
        s = cfg.service
        base = cls(
            obs_dim=obs_dim,
            amp_dim=amp_dim,
            bind=s.bind,
            grpc_port=s.grpc_port,
            status_port=s.status_port,
            token=s.token,
            redis_url=s.redis_url,
            redis_prefix=s.redis_prefix,
            max_message_bytes=s.max_message_bytes,
            fragments_per_second=s.max_fragments_per_second_per_actor,
            max_unacked=cfg.actors.max_unacked_fragments,
            queue_size=s.ingest_queue_fragments,
            max_policy_lag=cfg.ppo.max_policy_lag,
            stale_after=cfg.actors.stale_after_seconds,
            desired_actors=cfg.actors.num_actors,
            max_actors=cfg.actors.max_actors,
            workers=s.grpc_workers,
            checkpoint_every=cfg.learner.checkpoint_every_updates,
            run_dir=cfg.learner.run_dir,
            bounds=ValueBounds.from_service(s),
            seq_window=s.seq_window,
            max_registered_actors=s.max_registered_actors,
            status_max_connections=s.status_max_connections,
            expire_after=cfg.actors.expire_after_seconds or 6.0 * cfg.actors.stale_after_seconds,
        )
        return replace(base, **overrides)


class LearnerService:
    """The running learner: `start()`, then `grpc_address` / `status_address`; `stop()` to shut down."""

    def __init__(self, core: Core, options: ServiceOptions, checkpointer: Checkpointer | None = None) -> None:
        check_bind(options.bind, options.token)
        if options.obs_dim <= 0 or options.amp_dim <= 0:
            raise ConfigError("service.obs_dim/amp_dim: must be positive (got "
                              f"{options.obs_dim}/{options.amp_dim})")  # fmt: skip
        self.options = o = options
        self.core = core
        self.tracker = StatusTracker(weight_version=lambda: self.hub.version)
        # the periodic evaluation adds its previews here (in-process, like tracker.eval_result)
        self.previews = PreviewStore(Path(o.run_dir) / "previews" if o.run_dir else None)
        self.hub = WeightHub()
        sinks: list[WeightSink] = [self.hub]
        if o.run_dir:
            sinks.append(VersionMarkSink(o.run_dir))
        mirror = None
        self.redis_sink: RedisWeightSink | None = None
        if o.redis_url:
            client = redis_client(o.redis_url)
            mirror = RedisControlMirror(client, o.redis_prefix)
            self.redis_sink = RedisWeightSink(client, o.redis_prefix)
            sinks.append(self.redis_sink)
        self.control = ControlState(
            o.desired_actors, mirror, max_actors=o.max_actors, max_registered=o.max_registered_actors
        )
        limits = IngestLimits(
            o.obs_dim, o.amp_dim, o.action_dim, o.max_policy_lag, 1 << 20, o.fragments_per_second,
            o.bounds, o.seq_window,
        )  # fmt: skip
        self.pipeline = IngestPipeline(
            limits, self.control, self.tracker, lambda: self.hub.version, o.queue_size
        )
        self.loop = TrainingLoop(
            core, self.pipeline, MultiSink(sinks), self.tracker, self.control,
            checkpointer=checkpointer, checkpoint_every=o.checkpoint_every, maintenance=self._maintenance,
        )  # fmt: skip
        self.limits = ConcurrencyLimits.for_actors(o.max_actors, o.workers)
        self.streams = StreamBudget(self.limits.max_streams)
        self.health = HealthServicer((SERVICE_NAME,), self.streams)
        settings = ServicerSettings(o.max_unacked, o.obs_dim, o.amp_dim, o.action_dim)
        self.servicer = LearnerServicer(
            settings, self.pipeline, self.control, self.hub, self.status, self.streams
        )
        self._grpc: grpc.Server | None = None
        self._http: StatusHTTPServer | None = None
        self.grpc_port = -1
        self.status_port = -1

    def _maintenance(self) -> None:
        """Runs about once per second on the training thread: repairs Redis after an outage or restart."""
        self.control.sync()
        self.expire_registrations()
        self.tracker.record_history(min_interval_s=5.0)  # keeps the charts moving while updates stall
        if self.redis_sink is not None and self.redis_sink.flush():
            self.redis_sink.ensure_present(self.hub.version, self._current_arrays)

    def expire_registrations(self) -> list[str]:
        """Drops registrations silent for `options.expire_after` s and their per-actor state; returns ids."""
        if self.options.expire_after <= 0:
            return []
        gone = self.control.expire(self.options.expire_after)
        for actor_id in gone:
            self.pipeline.forget(actor_id)
            self.tracker.forget(actor_id)
        return gone

    def _current_arrays(self) -> tuple[int, dict]:
        state = self.core.policy_state()
        return int(state.version), state.to_arrays()

    def status(self) -> dict[str, Any]:
        """Returns the status document (docs/status-schema.md)."""
        doc = build_status(
            self.tracker,
            self.control,
            weight_version=self.hub.version,
            queue_depth=self.pipeline.queue.qsize(),
            queue_capacity=self.pipeline.queue.maxsize,
            stale_after=self.options.stale_after,
            core_counters=core_counters(self.core),
        )
        doc["streams"] = self.streams.describe()
        return doc

    def healthy(self) -> tuple[bool, str]:
        """Returns (ok, detail): ok while the training loop runs."""
        if self.loop.error is not None:
            return False, f"training loop failed: {type(self.loop.error).__name__}: {self.loop.error}"
        if not self.loop.alive:
            return False, "training loop not running"
        if self.streams.saturated:  # still serving the actors it has, so not a failure, but say so
            return True, (
                f"serving; saturated: {self.streams.limit} of {self.streams.limit} long-lived streams open, "
                f"new actors are refused (raise actors.max_actors, now {self.options.max_actors})"
            )
        return True, "serving"

    @property
    def grpc_address(self) -> str:
        """Returns 'host:port' of the gRPC server."""
        return f"{self.options.bind}:{self.grpc_port}"

    @property
    def status_address(self) -> str:
        """Returns 'host:port' of the HTTP status server."""
        return f"{self.options.bind}:{self.status_port}"

    def _build_grpc(self) -> grpc.Server:
        o = self.options
        interceptors = [TokenInterceptor(o.token)] if o.token else []
        threads = self.limits.threads
        server = grpc.server(
            futures.ThreadPoolExecutor(max_workers=threads, thread_name_prefix="grpc"),
            interceptors=interceptors,
            options=[
                ("grpc.max_receive_message_length", o.max_message_bytes),
                ("grpc.max_send_message_length", o.max_message_bytes),
                ("grpc.so_reuseport", 0),  # a taken port must fail loudly, not be shared
            ],
            # streams are capped by the budget, so short calls always find a thread; this ceiling only
            # sheds a flood of short calls (at most one queued per reserved thread)
            maximum_concurrent_rpcs=threads + self.limits.control_workers,
        )
        add_learner_servicer(self.servicer, server, self.tracker.malformed)
        add_health_servicer(self.health, server, self.tracker.malformed)
        host = f"[{o.bind}]" if ":" in o.bind else o.bind
        port = server.add_insecure_port(f"{host}:{o.grpc_port}")
        if port == 0:
            raise ConfigError(f"service.grpc_port: cannot bind {o.bind}:{o.grpc_port}")
        self.grpc_port = port
        return server

    def start(self) -> LearnerService:
        """Starts the training loop, the gRPC server and the HTTP server; returns self."""
        self.loop.start()
        self._grpc = self._build_grpc()
        self._grpc.start()
        if self.options.status_port >= 0:
            try:
                self._http = StatusHTTPServer(
                    self.options.bind, self.options.status_port, self.status, self.healthy,
                    self.options.token, history=self.tracker.history, previews=self.previews,
                    max_connections=self.options.status_max_connections,
                ).start()  # fmt: skip
            except OSError as exc:
                self.stop()
                raise ConfigError(
                    f"service.status_port: cannot bind {self.options.status_port}: {exc}"
                ) from exc
            self.status_port = self._http.port
        return self

    def stop(self, grace: float = 1.0, final_checkpoint: bool = True) -> None:
        """Stops serving, stops the training loop and writes a final checkpoint (if a checkpointer is set)."""
        self.health.shutdown()
        self.health.set(SERVICE_NAME, NOT_SERVING)
        self.pipeline.close()
        self.hub.close()
        if self._grpc is not None:
            self._grpc.stop(grace).wait(grace + 5.0)
            self._grpc = None
        if self._http is not None:
            self._http.stop()
            self._http = None
        self.loop.stop()
        if final_checkpoint and self.loop.checkpointer is not None and self.loop.updates > 0:
            with self.loop.lock:
                self.loop.checkpoint()
        if self.redis_sink is not None:
            self.redis_sink.close()

    def wait(self, poll: float = 0.5) -> BaseException | None:
        """Blocks until the training loop dies; returns its error (KeyboardInterrupt propagates)."""
        while self.loop.alive:
            time.sleep(poll)
        return self.loop.error

    def __enter__(self) -> LearnerService:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
