"""The training driver behind `physhsi train`: learner service + Ray rollout actors + progress + run dir.

It starts (or connects to) Ray, starts the learner service in this process (gRPC, HTTP status, training
loop), keeps the Ray actor pool at the desired actor count (which `physhsi scale` changes live through
the control RPC), prints a progress line, appends `metrics.csv` and writes checkpoints in the run
directory. On Ctrl-C / SIGTERM / end of `--duration` the actors flush their in-flight fragments, the
service writes a final checkpoint, and the driver exits cleanly.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from launch.periodic_eval import PeriodicEval, service_eval
from physhsi import metric_keys
from physhsi.config import Config, load_config, save_config
from physhsi.errors import ConfigError
from physhsi.run.metrics_log import MetricsLog

if TYPE_CHECKING:
    from actors.pool import ActorPool

log = logging.getLogger(__name__)
CONFIG_FILE = "config.yaml"
REMOTE_EVAL_WARNING = (
    "physhsi train: warning: --eval-every is ignored with --learner {learner}: the periodic evaluation and "
    "its dashboard previews run in the learner's process; start that one with `physhsi learner --eval-every "
    "10m` (docs/deploy.md)"
)


@dataclass(frozen=True)
class TrainOptions:
    """Command-line choices of one `physhsi train` invocation."""

    duration_s: float | None = None  # None = until interrupted
    ray_address: str | None = None  # None = start a local Ray instance
    resume: bool = False
    progress_every_s: float = 5.0
    max_updates: int | None = None  # stop after this many updates (tests, demos)
    learner: str | None = None  # attach to a running learner at HOST:PORT instead of starting one
    eval_every_s: float | None = None  # evaluate the newest checkpoint this often (local learner only)
    eval_trials: int = 16
    eval_seconds: float = 20.0  # episode length of a periodic evaluation (the paper's limit)
    eval_preview: bool = True  # render a short clip after each periodic evaluation (dashboard preview)


@dataclass
class TrainResult:
    """Where the run's artefacts are and how far it got."""

    run_dir: Path
    updates: int
    samples_trained: int
    weight_version: int
    last_checkpoint: str | None
    actor_failures: list[str]


def resume_config(run_dir: str | Path, overrides: list[str]) -> Config:
    """Returns the config saved in `run_dir/config.yaml` with `overrides` applied; ConfigError if absent."""
    path = Path(run_dir) / CONFIG_FILE
    if not path.is_file():
        raise ConfigError(f"--resume {run_dir}: no {CONFIG_FILE} there (not a physhsi run directory)")
    cfg = load_config(path, overrides)
    return dataclasses.replace(cfg, learner=dataclasses.replace(cfg.learner, run_dir=str(run_dir)))


@dataclass(frozen=True)
class RunOffset:
    """What the run had done before this process: added to this process's counts so a resumed run's
    metrics.csv continues (seconds, updates, transitions) instead of restarting at 0."""

    wall_s: float = 0.0
    updates: int = 0
    samples_received: int = 0
    samples_trained: int = 0

    @classmethod
    def from_row(cls, row: dict[str, float] | None) -> RunOffset:
        """Returns the offset continuing after metrics row `row` (None or empty cells count 0)."""
        if not row:
            return cls()

        def get(key: str) -> float:
            value = row.get(key, math.nan)
            return 0.0 if math.isnan(value) else value

        return cls(
            get(metric_keys.WALL_S),
            int(get(metric_keys.UPDATES)),
            int(get(metric_keys.SAMPLES_RECEIVED)),
            int(get(metric_keys.SAMPLES_TRAINED)),
        )


def fresh_actors(status: dict[str, Any], within_s: float) -> int:
    """Returns how many registered actors were heard from (heartbeat or fragment) within `within_s` s.

    Counting pool handles instead reported a crashed actor as alive for the whole of its restart.
    """
    return sum(1 for a in status.get("actors") or [] if float(a.get("last_seen_age_s", math.inf)) <= within_s)


def _metrics_row(
    status: dict[str, Any], wall_s: float, fresh_within_s: float = 6.0, offset: RunOffset | None = None
) -> dict[str, Any]:
    """Returns one metrics.csv row (columns in `physhsi.metric_keys.CSV_COLUMNS`) from a status doc.

    Each column is read from its status field (`metric_keys.STATUS_PATHS`); `actors_alive` counts actors
    heard from within `fresh_within_s` s; `offset` continues a resumed run's wall time, updates and sample
    counts. Fields an older learner's status lacks come out as None.
    """
    off = offset or RunOffset()
    row: dict[str, Any] = {
        key: metric_keys.status_value(status, path) for key, path in metric_keys.STATUS_PATHS.items()
    }
    row[metric_keys.WALL_S] = round(off.wall_s + wall_s, 2)
    row[metric_keys.SAMPLES_RECEIVED] = off.samples_received + status["samples"]["received"]
    row[metric_keys.SAMPLES_TRAINED] = off.samples_trained + status["samples"]["trained"]
    row[metric_keys.UPDATES] = off.updates + status["updates"]
    row[metric_keys.ACTORS_ALIVE] = fresh_actors(status, fresh_within_s) if "actors" in status else None
    return {key: row.get(key) for key in metric_keys.CSV_COLUMNS}


def _fmt(value: Any, spec: str = ".3f") -> str:
    return "-" if value is None else format(value, spec)


def progress_line(row: dict[str, Any], desired: int) -> str:
    """Returns the one-line progress summary printed while training."""
    return (
        f"[{row[metric_keys.WALL_S]:7.0f}s] samples {row[metric_keys.SAMPLES_TRAINED]:,} trained"
        f" / {row[metric_keys.SAMPLES_RECEIVED]:,} recv ({row[metric_keys.SAMPLES_PER_S]:.0f}/s)"
        f"  v{row[metric_keys.VERSION]}  updates {row[metric_keys.UPDATES]}"
        f"  task {_fmt(row[metric_keys.TASK_REWARD])}  style {_fmt(row[metric_keys.STYLE_REWARD])}"
        f"  disc acc {_fmt(row[metric_keys.DISC_DEMO_ACC], '.2f')}/{_fmt(row[metric_keys.DISC_AGENT_ACC], '.2f')}"
        f"  success {_fmt(row[metric_keys.SUCCESS_RATE], '.2f')}  actors {row[metric_keys.ACTORS_ALIVE]}/{desired}"
    )


def _start_ray(address: str | None, num_actors: int) -> tuple[bool, Any]:
    """Connects to `address` or starts a local Ray; returns (started by this call, reaper process or None).

    A local Ray gets a reaper (`physhsi.run.reaper`): Ray leaves its dashboard and runtime-env agents
    running when the driver is SIGKILLed, even with include_dashboard=False.
    """
    import ray

    from physhsi.run.reaper import spawn_reaper

    if ray.is_initialized():
        return False, None
    if address:
        ray.init(address=address, log_to_driver=False)
        return True, None
    reaper = spawn_reaper()
    # Ray starts workers at nice 15, so on a small machine the learner (nice 0) and any other job preempt
    # the rollout actors; they are the throughput. An explicit RAY_worker_niceness still wins.
    os.environ.setdefault("RAY_worker_niceness", "0")
    # Logical CPUs bound how many 1-CPU actors `physhsi scale` can add on this machine.
    ray.init(num_cpus=max(os.cpu_count() or 1, num_actors), include_dashboard=False, log_to_driver=False)
    return True, reaper


class RemoteLearner:
    """A running learner reached over gRPC: the same `status()` / control surface as the in-process one."""

    def __init__(self, address: str, token: str) -> None:
        from transport.client import LearnerClient

        self.grpc_address = address
        self.client = LearnerClient(address, token)
        self.status_port = -1

    def status(self) -> dict[str, Any]:
        """Returns the learner's status document."""
        return self.client.status()

    def set_desired_actors(self, count: int) -> None:
        """Sets the desired actor count on the learner."""
        self.client.control(desired_actors=count)

    def training_error(self) -> BaseException | None:
        """Returns None: a remote learner's failures show up as an unreachable status."""
        return None

    def stop(self, final_checkpoint: bool = True) -> None:
        """Closes the connection (the learner keeps running and checkpoints by itself)."""
        self.client.close()


class LocalLearner:
    """The learner service running inside the driver process."""

    def __init__(self, cfg: Config, resume: bool) -> None:
        from learner.service.core_factory import build_service

        self.service = build_service(cfg, resume).start()
        self.status_port = self.service.status_port
        self.grpc_address = _advertised(cfg.service.bind, self.service.grpc_address)

    def status(self) -> dict[str, Any]:
        """Returns the learner's status document."""
        return self.service.status()

    def set_desired_actors(self, count: int) -> None:
        """Sets the desired actor count on the learner."""
        self.service.control.set_control(desired_actors=count)

    def training_error(self) -> BaseException | None:
        """Returns the training loop's exception, if it died."""
        return self.service.loop.error

    def stop(self, final_checkpoint: bool = True) -> None:
        """Stops serving and writes the final checkpoint."""
        self.service.stop(final_checkpoint=final_checkpoint)


def _advertised(bind: str, address: str) -> str:
    """Returns an address other Ray nodes can reach when the learner binds all interfaces."""
    if bind not in ("0.0.0.0", "::", ""):
        return address
    import ray

    port = address.rsplit(":", 1)[1]
    host = ray.util.get_node_ip_address() if ray.is_initialized() else "127.0.0.1"
    return f"{host}:{port}"


def _install_signals(stop: threading.Event) -> None:
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())


def _start_learner(cfg: Config, opts: TrainOptions, run_dir: Path) -> LocalLearner | RemoteLearner:
    """Returns the attached remote learner (`opts.learner`) or a started in-process one.

    The in-process learner's addresses go into the run dir, so `physhsi scale --learner $(cat
    RUN_DIR/learner_address)` and `physhsi status --learner $(cat RUN_DIR/status_address)` find them.
    """
    if opts.learner:
        return RemoteLearner(opts.learner, cfg.service.token)
    learner = LocalLearner(cfg, opts.resume)
    status_url = f"http://{cfg.service.bind}:{learner.status_port}/"
    print(f"learner grpc={learner.grpc_address} status={status_url}", flush=True)
    (run_dir / "learner_address").write_text(learner.grpc_address + "\n")
    (run_dir / "status_url").write_text(status_url + "\n")
    (run_dir / "status_address").write_text(f"{cfg.service.bind}:{learner.status_port}\n")
    return learner


def _preflight(cfg: Config, opts: TrainOptions) -> None:
    """Raises the refusals a run can know up front, before any side effect (run-dir files, Ray, threads)."""
    from physhsi.envs import get_task
    from transport.auth import check_bind
    from transport.weights_redis import redis_client

    get_task(cfg.task.name)  # an unknown task fails here, before Ray and the service start
    if not opts.learner:
        check_bind(cfg.service.bind, cfg.service.token)
        if cfg.service.redis_url:
            redis_client(cfg.service.redis_url)  # refuses a saved (password-redacted) URL; connects lazily


def _start_eval(
    cfg: Config, opts: TrainOptions, learner: LocalLearner | RemoteLearner
) -> PeriodicEval | None:
    """Starts the periodic evaluation (`opts.eval_every_s`) of an in-process learner; a remote one runs
    its own (`physhsi learner --eval-every`), so None there, as without `eval_every_s`."""
    if not opts.eval_every_s or not isinstance(learner, LocalLearner):
        return None
    return service_eval(
        learner.service, cfg, opts.eval_every_s, opts.eval_trials, opts.eval_seconds, opts.eval_preview
    ).start()


def train(cfg: Config, opts: TrainOptions, stop: threading.Event | None = None) -> TrainResult:
    """Runs training until `stop`, the duration or `max_updates`; returns the run's result."""
    from actors.pool import ActorPool
    from actors.ray_actor import RolloutActor
    from actors.worker import WorkerOptions
    from physhsi.run.reaper import stop_reaper

    stop = stop or threading.Event()
    run_dir, metrics = _prepare(cfg, opts, stop)
    started_ray, reaper = _start_ray(opts.ray_address, cfg.actors.num_actors)
    learner: LocalLearner | RemoteLearner | None = None
    pool: ActorPool | None = None
    evaluator: PeriodicEval | None = None
    try:
        learner = _start_learner(cfg, opts, run_dir)
        learner.set_desired_actors(cfg.actors.num_actors)
        worker = WorkerOptions(
            learner=learner.grpc_address, token=cfg.service.token, redis_url=cfg.service.redis_url
        )
        pool = ActorPool(RolloutActor, (cfg, worker), max_restarts=cfg.actors.max_restarts)
        evaluator = _start_eval(cfg, opts, learner)
        offset = RunOffset.from_row(metrics.last_row()) if opts.resume else RunOffset()
        fresh_s = min(3 * cfg.actors.heartbeat_seconds, cfg.actors.stale_after_seconds)
        _supervise(
            learner, pool, metrics, opts, stop, lambda st, wall: _metrics_row(st, wall, fresh_s, offset)
        )
        status = learner.status()
    finally:
        if evaluator is not None:
            evaluator.stop()
        if pool is not None:
            pool.stop_all()  # actors flush: their in-flight fragments are acknowledged before they exit
        if learner is not None:
            if not opts.learner:
                status = learner.status()
            learner.stop(final_checkpoint=True)
        if started_ray:
            import ray

            ray.shutdown()
        if reaper is not None:
            stop_reaper(reaper)  # a clean exit: nothing is left for it to end
    return TrainResult(
        run_dir=run_dir,
        updates=status["updates"],
        samples_trained=status["samples"]["trained"],
        weight_version=status["weight_version"],
        last_checkpoint=_newest_checkpoint(run_dir) or status["last_checkpoint"],
        actor_failures=list(pool.failed) if pool is not None else [],
    )


def _prepare(cfg: Config, opts: TrainOptions, stop: threading.Event) -> tuple[Path, MetricsLog]:
    """Checks the run can start, compiles its env kernels, hooks SIGINT/SIGTERM to `stop` and saves the
    resolved config; returns (run folder, its metrics log)."""
    from physhsi.envs.warmup import warm_up

    _preflight(cfg, opts)
    warm_up((cfg.task.name,))  # compiles the run's env kernels once here, not in every actor at once
    if opts.learner and opts.eval_every_s:  # said once, up front
        print(REMOTE_EVAL_WARNING.format(learner=opts.learner), file=sys.stderr, flush=True)
    _install_signals(stop)
    run_dir = Path(cfg.learner.run_dir)
    save_config(cfg, run_dir / CONFIG_FILE)  # without the token: it comes from $PHYSHSI_TOKEN on resume
    return run_dir, MetricsLog(run_dir)


def _newest_checkpoint(run_dir: Path) -> str | None:
    from physhsi.run.checkpoint_file import list_checkpoints

    found = list_checkpoints(run_dir)
    return str(found[-1]) if found else None


RowFn = Callable[[dict[str, Any], float], dict[str, Any]]  # (status, seconds in this process) -> csv row


def _supervise(
    learner: LocalLearner | RemoteLearner,
    pool: ActorPool,
    metrics: MetricsLog,
    opts: TrainOptions,
    stop: threading.Event,
    make_row: RowFn,
) -> None:
    """Keeps the actor count at the desired value and reports progress until a stop condition holds."""
    t0 = time.monotonic()
    next_report = 0.0
    while not stop.is_set():
        status = learner.status()
        desired = int(status["control"]["desired_actors"])
        pool.poll()
        pool.scale_to(desired)
        wall = time.monotonic() - t0
        if wall >= next_report:
            row = make_row(status, wall)
            metrics.append(row)
            print(progress_line(row, desired), flush=True)
            next_report = wall + opts.progress_every_s
        error = learner.training_error()
        if error is not None:
            raise RuntimeError(f"training loop failed: {error!r}")
        if opts.duration_s is not None and wall >= opts.duration_s:
            break
        if opts.max_updates is not None and status["updates"] >= opts.max_updates:
            break
        stop.wait(1.0)
    metrics.append(make_row(learner.status(), time.monotonic() - t0))
