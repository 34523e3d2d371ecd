"""LearnerService: composes the core, gRPC server, HTTP status server, weight sinks and training loop."""

from __future__ import annotations

import logging
import time
from concurrent import futures
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import grpc

from learner.service.control import ControlState, RedisControlMirror
from learner.service.health import NOT_SERVING, HealthServicer
from learner.service.ingest import FragmentDims, IngestLimits, IngestPipeline
from learner.service.limits import ConcurrencyLimits, StreamBudget
from learner.service.previews import PreviewStore
from learner.service.servicer import LearnerServicer, ServicerSettings
from learner.service.status.document import build_status
from learner.service.status.http import StatusHTTPServer
from learner.service.status.tracker import StatusTracker
from learner.service.trainer_loop import Checkpointer, TrainingLoop, core_counters
from learner.service.version_mark import VersionMarkSink
from learner.service.wire import SERVICE_NAME, add_health_servicer, add_learner_servicer
from physhsi.config import ActorsConfig, Config, LearnerConfig, PPOConfig, ServiceConfig
from physhsi.errors import ConfigError
from physhsi.humanoid.constants import NUM_DOFS
from physhsi.interfaces import Core, WeightSink
from transport.auth import TokenInterceptor, check_bind
from transport.weights import MultiSink, WeightHub
from transport.weights_redis import RedisWeightSink, redis_client

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ServiceOptions:
    """What the service runs with: the fragment dims and the config sections it reads, passed whole (no
    field is copied out of them). Build with `from_config`; `service.status_port` -1 = no HTTP server and
    `learner.run_dir` '' = no version high-water mark (see version_mark.py)."""

    dims: FragmentDims
    service: ServiceConfig = field(default_factory=ServiceConfig)
    actors: ActorsConfig = field(default_factory=ActorsConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)

    @classmethod
    def from_config(
        cls, cfg: Config, obs_dim: int, amp_dim: int, action_dim: int = NUM_DOFS
    ) -> ServiceOptions:
        """Returns the options of `cfg` (its service/actors/ppo/learner sections) for fragments of these dims."""
        dims = FragmentDims(obs_dim, amp_dim, action_dim)
        return cls(dims, cfg.service, cfg.actors, cfg.ppo, cfg.learner)

    @property
    def expire_after(self) -> float:
        """Returns the seconds without heartbeat/fragment before a registration is dropped
        (`actors.expire_after_seconds`; 0 there = 6 x `actors.stale_after_seconds`)."""
        return self.actors.expire_after_seconds or 6.0 * self.actors.stale_after_seconds


class LearnerService:
    """The running learner: `start()`, then `grpc_address` / `status_address`; `stop()` to shut down."""

    def __init__(self, core: Core, options: ServiceOptions, checkpointer: Checkpointer | None = None) -> None:
        check_bind(options.service.bind, options.service.token)
        if options.dims.obs <= 0 or options.dims.amp <= 0:
            raise ConfigError("fragment dims obs/amp: must be positive (got "
                              f"{options.dims.obs}/{options.dims.amp})")  # fmt: skip
        self.options = options
        o, run_dir = options.service, options.learner.run_dir
        self.core = core
        self.tracker = StatusTracker(weight_version=lambda: self.hub.version)
        # the periodic evaluation adds its previews here (in-process, like tracker.eval_result)
        self.previews = PreviewStore(Path(run_dir) / "previews" if run_dir else None)
        self.hub = WeightHub()
        sinks: list[WeightSink] = [self.hub]
        if run_dir:
            sinks.append(VersionMarkSink(run_dir))
        mirror = None
        self.redis_sink: RedisWeightSink | None = None
        if o.redis_url:
            client = redis_client(o.redis_url)
            mirror = RedisControlMirror(client, o.redis_prefix)
            self.redis_sink = RedisWeightSink(client, o.redis_prefix)
            sinks.append(self.redis_sink)
        actors = options.actors
        self.control = ControlState(
            actors.num_actors, mirror, max_actors=actors.max_actors, max_registered=o.max_registered_actors
        )
        limits = IngestLimits(options.dims, o, options.ppo)
        self.pipeline = IngestPipeline(limits, self.control, self.tracker, lambda: self.hub.version)
        self.loop = TrainingLoop(
            core, self.pipeline, MultiSink(sinks), self.tracker, self.control, checkpointer=checkpointer,
            checkpoint_every=options.learner.checkpoint_every_updates, maintenance=self._maintenance,
        )  # fmt: skip
        self.limits = ConcurrencyLimits.for_actors(actors.max_actors, o.grpc_workers)
        self.streams = StreamBudget(self.limits.max_streams)
        self.health = HealthServicer((SERVICE_NAME,), self.streams)
        settings = ServicerSettings(options.dims, actors)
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
            stale_after=self.options.actors.stale_after_seconds,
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
                f"new actors are refused (raise actors.max_actors, now {self.options.actors.max_actors})"
            )
        return True, "serving"

    @property
    def grpc_address(self) -> str:
        """Returns 'host:port' of the gRPC server."""
        return f"{self.options.service.bind}:{self.grpc_port}"

    @property
    def status_address(self) -> str:
        """Returns 'host:port' of the HTTP status server."""
        return f"{self.options.service.bind}:{self.status_port}"

    def _build_grpc(self) -> grpc.Server:
        o = self.options.service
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
        o = self.options.service
        if o.status_port >= 0:
            try:
                self._http = StatusHTTPServer(
                    o.bind, o.status_port, self.status, self.healthy, o.token, history=self.tracker.history,
                    previews=self.previews, max_connections=o.status_max_connections,
                ).start()  # fmt: skip
            except OSError as exc:
                self.stop()
                raise ConfigError(f"service.status_port: cannot bind {o.status_port}: {exc}") from exc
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
