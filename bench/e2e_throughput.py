"""End-to-end benchmark: env samples/s that reach the learner from 1 and 2 Ray rollout actors.

    .venv/bin/python bench/e2e_throughput.py [--quick] [--seconds S] [--config configs/demo.yaml]

Real processes: a local Ray cluster started by this script, `actors.ray_actor.RolloutActor` processes kept
by `actors.pool.ActorPool` (what `launch.driver.train` runs), and the learner service (gRPC on loopback,
ingest pipeline, training thread) in this process, as in `physhsi train`. Two learner cores:

* `sink`  - collection only: `learner.service.core_factory.sink_core` (re-versions fixed weights, never trains);
* `train` - the real `Learner` (PPO + scene-conditioned AMP discriminator) built like `physhsi train`.

Both are wrapped in `LagCore`, which records at each ingest the learner version minus the fragment's policy
version (fragments further behind than ppo.max_policy_lag are dropped at admission; they are counted as
"stale"). One service and one actor pool serve the whole run: sink with 1 then 2 actors,
then the core is switched (under the training loop's lock, versions numbered on) to the real Learner,
measured with 2 then 1 actors; before each window of S seconds every actor must have streamed two more
fragments. Baseline in the same run: one process stepping a VecEnv with the
same env count and a random uniform policy (no network, no inference), i.e. what one actor core could
produce with the rollout and transport costs removed. No checkpoints are written during the windows.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from physhsi.config import Config, load_config
from physhsi.fragment import Fragment
from physhsi.humanoid.constants import NUM_DOFS

ROOT = Path(__file__).resolve().parents[1]


class LagCore:
    """Wraps a learner core: counts ingested samples and the policy lag of each fragment at ingest."""

    def __init__(self, inner: Any, kind: str) -> None:
        self.inner, self.kind = inner, kind
        self._lock = threading.Lock()
        self.lags: Counter[int] = Counter()
        self.samples = 0

    @property
    def counters(self) -> Any:
        """Returns the wrapped core's counters (the status document's `core` section)."""
        return getattr(self.inner, "counters", {})

    @property
    def version(self) -> int:
        """Returns the wrapped core's weight version."""
        return int(self.inner.version)

    def ingest(self, fragment: Fragment) -> bool:
        """Records (learner version - fragment policy version), then returns the inner core's verdict."""
        lag = int(self.inner.version) - int(fragment.policy_version)
        ok = bool(self.inner.ingest(fragment))
        if ok:
            with self._lock:
                self.lags[lag] += 1
                self.samples += fragment.num_samples
        return ok

    def ready(self) -> bool:
        """Returns the inner core's readiness."""
        return bool(self.inner.ready())

    def update(self) -> dict[str, float]:
        """Runs the inner core's update; returns its metrics."""
        return dict(self.inner.update())

    def policy_state(self) -> Any:
        """Returns the inner core's policy state."""
        return self.inner.policy_state()

    def switch(self, inner: Any, kind: str) -> None:
        """Replaces the wrapped core, numbering its versions above every version served so far.

        Call it under the training loop's lock, then publish, so actors move to the new core's weights.
        """
        inner.version = max(int(inner.version), int(self.inner.version) + 1)
        self.inner, self.kind = inner, kind

    def snapshot(self) -> tuple[int, Counter[int]]:
        """Returns (samples ingested so far, copy of the lag histogram {lag: fragments})."""
        with self._lock:
            return self.samples, Counter(self.lags)


def raw_env_rate(cfg: Config, num_envs: int, seconds: float) -> float:
    """Returns env steps/s of one process stepping a VecEnv of `num_envs` with uniform random actions."""
    from physhsi.envs import make_vec_env, rsi_sampler

    envs = make_vec_env(cfg.task.name, cfg, num_envs, seed=1, reset_state_sampler=rsi_sampler(cfg))
    rng = np.random.default_rng(0)
    envs.reset()
    for _ in range(5):
        envs.step(rng.uniform(-1.0, 1.0, (num_envs, NUM_DOFS)).astype(np.float32))
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        envs.step(rng.uniform(-1.0, 1.0, (num_envs, NUM_DOFS)).astype(np.float32))
        steps += 1
    return steps * num_envs / (time.perf_counter() - t0)


def build_core(cfg: Config, kind: str) -> Any:
    """Returns the `sink` or `train` core (as `physhsi learner --core sink` / `physhsi train` build them)."""
    from learner.service.core_factory import learner_core, resolve_dims
    from learner.service.sink_learner import SinkCore
    from physhsi.models import PolicyNet, PolicyState

    obs_dim, amp_dim = resolve_dims(cfg)
    if kind == "sink":
        # `core_factory.sink_core` serves `synthetic.mlp_arrays`, which lack 'obs_norm.count', so real actors cannot
        # load them (DataError in PolicyNet.load_state_dict); serve a real PolicyNet's state instead.
        net = PolicyNet(obs_dim, NUM_DOFS, cfg.ppo.policy_hidden, cfg.ppo.action_log_std)
        return SinkCore(PolicyState.from_module(net, 0).arrays, cfg.ppo.batch_samples)
    return learner_core(cfg, obs_dim, amp_dim, resume=False)[0]


@dataclasses.dataclass
class Window:
    """One measured window of one (core, actor count) configuration."""

    core: str
    actors: int
    seconds: float
    samples_per_s: float  # samples ingested by the learner core per second
    trained_per_s: float  # samples consumed by updates per second
    updates: int
    stale: int  # fragments dropped at admission as too old
    lags: Counter[int]


def _accepted_by(status: dict[str, Any]) -> dict[str, int]:
    return {a["id"]: int(a["fragments_accepted"]) for a in status["actors"]}


def _wait_streaming(service: Any, pool: Any, more: int, timeout_s: float) -> None:
    """Blocks until every actor of `pool` has `more` fragments accepted beyond its count now (warm-up)."""
    start = _accepted_by(service.status())
    names = [s.name for s in pool.slots]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pool.poll():
            raise RuntimeError(f"rollout actors failed: {pool.failed}")
        done = _accepted_by(service.status())
        if all(done.get(n, 0) >= start.get(n, 0) + more for n in names):
            return
        time.sleep(0.25)
    raise RuntimeError(f"actors {names} did not stream {more} more fragments within {timeout_s:.0f} s")


def measure(service: Any, core: LagCore, kind: str, actors: int, seconds: float) -> Window:
    """Returns the window's rates: learner-side deltas over `seconds` of wall time."""
    s0, st0 = core.snapshot(), service.status()
    t0 = time.monotonic()
    time.sleep(seconds)
    s1, st1 = core.snapshot(), service.status()
    dt = time.monotonic() - t0
    lags = s1[1] - s0[1]
    return Window(
        core=kind,
        actors=actors,
        seconds=dt,
        samples_per_s=(s1[0] - s0[0]) / dt,
        trained_per_s=(st1["samples"]["trained"] - st0["samples"]["trained"]) / dt,
        updates=st1["updates"] - st0["updates"],
        stale=st1["fragments"]["stale_dropped"] - st0["fragments"]["stale_dropped"],
        lags=lags,
    )


# Scaling 2 -> 1 costs no process start, so the train core runs after the sink core with 2 actors first.
PLAN = (("sink", 1), ("sink", 2), ("train", 2), ("train", 1))


def run_plan(cfg: Config, seconds: float) -> list[Window]:
    """Starts one service and actor pool, then measures each (core, actors) of PLAN in turn."""
    from actors.pool import ActorPool
    from actors.ray_actor import RolloutActor
    from actors.worker import WorkerOptions
    from learner.service.core_factory import resolve_dims
    from learner.service.server import LearnerService, ServiceOptions
    from physhsi.config.loader import with_values

    learner = build_core(cfg, "train")  # built up front: its set-up (demo clips) stays out of the windows
    core = LagCore(build_core(cfg, "sink"), "sink")
    obs_dim, amp_dim = resolve_dims(cfg)
    quiet = {"service.status_port": -1, "learner.run_dir": "", "learner.checkpoint_every_updates": 0}
    opts = ServiceOptions.from_config(with_values(cfg, quiet), obs_dim, amp_dim)
    service = LearnerService(core, opts).start()
    worker = WorkerOptions(learner=service.grpc_address, token=cfg.service.token)
    pool = ActorPool(RolloutActor, (cfg, worker), name_prefix="bench")
    windows = []
    try:
        for kind, n in PLAN:
            if kind != core.kind:
                with service.loop.lock:
                    core.switch(learner, kind)
                    service.loop.publish()
            service.control.set_control(desired_actors=n)
            pool.scale_to(n)
            # Two more accepted fragments each: processes are up, hold the current core's weights.
            _wait_streaming(service, pool, 2, timeout_s=120.0)
            windows.append(measure(service, core, kind, n, seconds))
            print(f"  {kind} x{n}: {windows[-1].samples_per_s:.0f} samples/s", flush=True)
    finally:
        pool.stop_all()
        service.stop(final_checkpoint=False)
    return sorted(windows, key=lambda w: (w.core != "sink", w.actors))


def lag_summary(w: Window) -> str:
    """Returns 'lag:share' pairs of the window's fragments (stale ones included) and the mean lag."""
    total = sum(w.lags.values()) + w.stale
    if total == 0:
        return "no fragments"
    parts = [f"{lag}:{count / total:.0%}" for lag, count in sorted(w.lags.items())]
    if w.stale:
        parts.append(f"stale:{w.stale / total:.0%}")
    mean = sum(lag * c for lag, c in w.lags.items()) / max(1, sum(w.lags.values()))
    return f"{' '.join(parts)} (mean {mean:.2f}, {total} frags)"


def report(cfg: Config, raw: float, windows: list[Window]) -> None:
    """Prints the results table (markdown) with fractions of the raw single-process env rate."""
    m, t = cfg.actors.envs_per_actor, cfg.ppo.horizon
    print(f"\nconfig {cfg.name}: task {cfg.task.name}, {m} envs/actor, horizon {t}, "
          f"batch {cfg.ppo.batch_samples}, policy {list(cfg.ppo.policy_hidden)}, "
          f"max_policy_lag {cfg.ppo.max_policy_lag}")  # fmt: skip
    print(f"raw VecEnv, 1 process, {m} envs, random actions: {raw:.0f} samples/s\n")
    print("| core | actors | samples/s to learner | vs raw 1-proc | vs raw x actors | trained/s | updates "
          "| policy lag at ingest (share of fragments) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for w in windows:
        print(f"| {w.core} | {w.actors} | {w.samples_per_s:.0f} | {w.samples_per_s / raw:.2f} "
              f"| {w.samples_per_s / (raw * w.actors):.2f} | {w.trained_per_s:.0f} | {w.updates} "
              f"| {lag_summary(w)} |")  # fmt: skip


def main() -> None:
    """Runs the baseline, then the sink and train cores with 1 and 2 actors; prints a markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short windows (< 60 s in all)")
    parser.add_argument("--seconds", type=float, default=None, help="measured window per configuration")
    parser.add_argument("--config", default=str(ROOT / "configs" / "demo.yaml"))
    args = parser.parse_args()
    seconds = args.seconds or (5.0 if args.quick else 30.0)
    cfg = load_config(args.config)
    run_dir = tempfile.mkdtemp(prefix="e2e_bench_")
    cfg = dataclasses.replace(cfg, learner=dataclasses.replace(cfg.learner, run_dir=run_dir))
    t_start = time.monotonic()
    raw = raw_env_rate(cfg, cfg.actors.envs_per_actor, min(seconds, 10.0))
    print(f"raw VecEnv: {raw:.0f} samples/s", flush=True)

    import ray

    ray.init(num_cpus=max(os.cpu_count() or 1, 2), include_dashboard=False, log_to_driver=False)
    try:
        windows = run_plan(cfg, seconds)
    finally:
        ray.shutdown()
    report(cfg, raw, windows)
    print(f"\nwall time {time.monotonic() - t_start:.0f} s; {os.cpu_count()} CPUs; Ray local cluster, "
          f"learner service in this process")  # fmt: skip


if __name__ == "__main__":
    main()
