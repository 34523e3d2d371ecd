"""Learner ingest scaling: samples/s ONE learner absorbs from N = 1, 2, 4 sender processes.

    .venv/bin/python bench/learner_ingest.py [--quick] [--seconds S] [--sender-cpus K] [--config configs/demo.yaml]

The learner service runs in this process (gRPC on loopback, ingest pipeline, training thread), as in
`physhsi learner`; the senders are spawned processes, each a registered actor with a credit-limited
`FragmentStream` (K = actors.max_unacked_fragments) that streams pre-encoded synthetic fragments of the
config's shapes (T = ppo.horizon x M = actors.envs_per_actor, obs/amp dims of the task) as fast as credit
allows, stamped with the newest learner version it has seen (so the train core never drops them as stale).
No env stepping and no inference: the senders stand in for actors infinitely fast, so the table is the
learner side's limit. Two cores, as in bench/e2e_throughput.py:

* `sink`  - collection only (decode + validate + admission + `SinkCore`, which re-versions fixed weights);
* `train` - the real `Learner` (PPO + AMP discriminator updates on the training thread).

One service and one set of senders serve the run: sink with 1, 2, 4 senders, then the core is switched to
the real Learner and measured with 4, 2, 1 (idle senders wait, they are not restarted). The per-actor rate
limit (service.max_fragments_per_second_per_actor) is off: it would cap the senders, not the learner.

CPU layout: the senders are pinned round-robin to the last K CPUs (--sender-cpus, default half, at least
1) and this process to the others (unpinned when none are left); the table gives each window's CPU use of
the learner process and of the senders (CPU-seconds per second), so a saturated sender core is visible.
"Actor cores" divides the ingest rate by the raw single-process VecEnv rate (one actor core's output, as
measured by bench/e2e_throughput.py): how many actor cores one learner can feed.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import multiprocessing as mp
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the sibling bench module below
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from e2e_throughput import LagCore, Window, build_core, raw_env_rate

from physhsi.config import Config, load_config

ROOT = Path(__file__).resolve().parents[1]
PLAN = (("sink", 1), ("sink", 2), ("sink", 4), ("train", 4), ("train", 2), ("train", 1))


@dataclasses.dataclass(frozen=True)
class Shapes:
    """Fragment shapes of the config: T steps x M envs, obs dim Do, AMP obs dim Da."""

    steps: int
    envs: int
    obs_dim: int
    amp_dim: int
    task: str


def _pin(cpus: list[int]) -> str:
    """Pins this process to `cpus` where the OS allows it; returns the CPU set it runs on, as text."""
    if cpus and hasattr(os, "sched_setaffinity"):
        with contextlib.suppress(OSError):  # a container may forbid it: measured unpinned, the header says so
            os.sched_setaffinity(0, set(cpus))
    return ",".join(map(str, sorted(os.sched_getaffinity(0)))) if hasattr(os, "sched_getaffinity") else "?"


def _sender(
    target: str, index: int, shapes: Shapes, cpus: list[int], active: Any, done: Any, cpu: Any, ready: Any
) -> None:
    """Streams synthetic fragments to `target` while `active` is set, until `done`; writes its CPU-s to `cpu`.

    Puts `index` on `ready` once registered with its stream open and its messages encoded.
    """
    from learner.service.synthetic import synthetic_fragment
    from transport.client import LearnerClient
    from transport.codec import encode_fragment

    _pin(cpus)
    actor, incarnation = f"ingest-{index}", f"inc-{index}"
    client = LearnerClient(target)
    reply = client.register(actor, "bench", shapes.envs, incarnation)
    k = max(1, int(reply.max_unacked))
    rng = np.random.default_rng(index)
    dims = dict(steps=shapes.steps, envs=shapes.envs, obs_dim=shapes.obs_dim, amp_dim=shapes.amp_dim)
    # K + 4 messages, reused round-robin: a message is rewritten only once it can no longer be pending
    pool = [
        encode_fragment(
            synthetic_fragment(rng, actor_id=actor, incarnation=incarnation, task=shapes.task, **dims)
        )
        for _ in range(k + 4)
    ]
    stream = client.fragment_stream(k, register=(actor, "bench", shapes.envs, incarnation))
    ready.put(index)
    seq = 0
    while not done.is_set():
        if not active.wait(0.1):
            continue
        msg = pool[seq % len(pool)]
        msg.seq, msg.policy_version = seq, max(0, stream.learner_version)
        try:
            stream.send(msg, timeout=0.5)
        except TimeoutError:  # learner busy (train core updating): backpressure, try again
            continue
        seq += 1
        cpu.value = time.process_time()
    stream.close()
    client.close()


@dataclasses.dataclass
class Senders:
    """The spawned sender processes and their controls (one `active` event and CPU counter each)."""

    procs: list[Any]
    active: list[Any]
    done: Any
    cpu: list[Any]

    @classmethod
    def start(cls, target: str, shapes: Shapes, cpus: list[int], n: int) -> Senders:
        """Spawns `n` idle senders (pinned round-robin to `cpus`); returns once all are ready to stream."""
        ctx = mp.get_context("spawn")
        ready = ctx.Queue()
        out = cls(
            [],
            [ctx.Event() for _ in range(n)],
            ctx.Event(),
            [ctx.Value("d", 0.0, lock=False) for _ in range(n)],
        )
        for i in range(n):
            pin = [cpus[i % len(cpus)]] if cpus else []
            args = (target, i, shapes, pin, out.active[i], out.done, out.cpu[i], ready)
            out.procs.append(ctx.Process(target=_sender, args=args, daemon=True))
            out.procs[-1].start()
        for _ in range(n):
            ready.get(timeout=120)
        return out

    def activate(self, n: int) -> None:
        """Lets the first `n` senders stream and holds the others."""
        for i, ev in enumerate(self.active):
            ev.set() if i < n else ev.clear()

    def stop(self) -> None:
        """Ends every sender (killed after 10 s)."""
        self.done.set()
        for p in self.procs:
            p.join(timeout=10)
            if p.is_alive():
                p.kill()


def _layout(sender_cpus: int) -> tuple[list[int], list[int]]:
    """Returns (learner CPUs, sender CPUs): the senders get the last `sender_cpus` of this process's CPUs."""
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(cpus) < 2:
        return [], cpus
    k = min(max(1, sender_cpus), len(cpus) - 1)
    return cpus[:-k], cpus[-k:]


MIN_UPDATES = 2  # a train window spans at least this many updates: its ingest comes in update-sized gulps


def _window(
    service: Any, core: LagCore, kind: str, n: int, seconds: float, cpus: list[Any]
) -> dict[str, Any]:
    """Measures one window of at least `seconds` (train: and MIN_UPDATES updates, up to 5 x `seconds`).

    Returns the e2e `Window` (learner-side deltas) plus the CPU-s per s of this process and of the senders.
    """
    p0, c0, t0 = time.process_time(), [c.value for c in cpus], time.monotonic()
    (s0, lags0), st0 = core.snapshot(), service.status()
    while True:
        time.sleep(0.25)
        dt, st1 = time.monotonic() - t0, service.status()
        enough = kind == "sink" or st1["updates"] - st0["updates"] >= MIN_UPDATES
        if dt >= 5 * seconds or (dt >= seconds and enough):
            break
    (s1, lags1), dt = core.snapshot(), time.monotonic() - t0
    win = Window(
        core=kind,
        actors=n,
        seconds=dt,
        samples_per_s=(s1 - s0) / dt,
        trained_per_s=(st1["samples"]["trained"] - st0["samples"]["trained"]) / dt,
        updates=st1["updates"] - st0["updates"],
        stale=st1["fragments"]["stale_dropped"] - st0["fragments"]["stale_dropped"],
        lags=lags1 - lags0,
    )
    learner_cpu = (time.process_time() - p0) / dt
    sender_cpu = sum(c.value - v for c, v in zip(cpus, c0, strict=True)) / dt
    return {"w": win, "learner_cpu": learner_cpu, "sender_cpu": sender_cpu}


def run_plan(
    cfg: Config, shapes: Shapes, seconds: float, sender_cpus: int
) -> tuple[list[dict[str, Any]], str]:
    """Starts the service and 4 senders, measures each (core, senders) of PLAN; returns (rows, layout)."""
    from learner.service.server import LearnerService, ServiceOptions
    from physhsi.config.loader import with_values

    learner_cpus, send_cpus = _layout(sender_cpus)
    layout = f"learner on CPUs {_pin(learner_cpus)}, senders on {','.join(map(str, send_cpus)) or 'any'}"
    learner = build_core(cfg, "train")  # built up front: its set-up (demo clips) stays out of the windows
    core = LagCore(build_core(cfg, "sink"), "sink")
    quiet = {
        "service.status_port": -1,
        "learner.run_dir": "",
        "learner.checkpoint_every_updates": 0,
        "service.max_fragments_per_second_per_actor": 0.0,  # the per-actor cap would bound the senders
    }
    opts = ServiceOptions.from_config(with_values(cfg, quiet), shapes.obs_dim, shapes.amp_dim)
    service = LearnerService(core, opts).start()
    senders, rows = None, []
    try:
        senders = Senders.start(service.grpc_address, shapes, send_cpus, max(n for _, n in PLAN))
        for kind, n in PLAN:
            if kind != core.kind:
                with service.loop.lock:
                    core.switch(learner, kind)
                    service.loop.publish()
            senders.activate(n)
            time.sleep(max(1.0, seconds / 3))  # warm-up: streams connected, queue at its steady state
            rows.append(_window(service, core, kind, n, seconds, senders.cpu))
            print(f"  {kind} x{n}: {rows[-1]['w'].samples_per_s:.0f} samples/s", flush=True)
    finally:
        if senders is not None:
            senders.stop()
        service.stop(final_checkpoint=False)
    return sorted(rows, key=lambda r: (r["w"].core != "sink", r["w"].actors)), layout


def _wire_bytes(shapes: Shapes) -> int:
    """Returns the serialized size of one synthetic fragment of `shapes` (what a sender streams)."""
    from learner.service.synthetic import synthetic_fragment
    from transport.codec import encode_fragment

    frag = synthetic_fragment(np.random.default_rng(0), steps=shapes.steps, envs=shapes.envs,
                              obs_dim=shapes.obs_dim, amp_dim=shapes.amp_dim, task=shapes.task)  # fmt: skip
    return int(encode_fragment(frag).ByteSize())


def report(cfg: Config, shapes: Shapes, raw: float, rows: list[dict[str, Any]], layout: str) -> None:
    """Prints the markdown table: ingest rate, fragments/s, MB/s, CPU use, actor cores fed."""
    frag_mb = _wire_bytes(shapes) / 1e6
    print(f"\nconfig {cfg.name}: fragments T={shapes.steps} x M={shapes.envs}, obs {shapes.obs_dim}, "
          f"amp {shapes.amp_dim} (~{frag_mb:.2f} MB); credit K={cfg.actors.max_unacked_fragments}, "
          f"ingest queue {cfg.service.ingest_queue_fragments}; batch {cfg.ppo.batch_samples}, "
          f"policy {list(cfg.ppo.policy_hidden)}")  # fmt: skip
    print(f"{layout}; {os.cpu_count()} CPUs; raw VecEnv 1 process, {shapes.envs} envs: {raw:.0f} samples/s\n")
    print("| core | senders | samples/s ingested | fragments/s | MB/s | trained/s | updates | stale "
          "| window s | learner CPU | samples per learner CPU-s | senders CPU | actor cores fed |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    per_frag = shapes.steps * shapes.envs
    for r in rows:
        w = r["w"]
        fps = w.samples_per_s / per_frag
        print(f"| {w.core} | {w.actors} | {w.samples_per_s:.0f} | {fps:.1f} | {fps * frag_mb:.1f} "
              f"| {w.trained_per_s:.0f} | {w.updates} | {w.stale} | {w.seconds:.1f} | {r['learner_cpu']:.2f} "
              f"| {w.samples_per_s / max(r['learner_cpu'], 1e-9):.0f} | {r['sender_cpu']:.2f} "
              f"| {w.samples_per_s / raw:.1f} |")  # fmt: skip
    print(
        "\nlearner / senders CPU: CPU-seconds per second of this process (all threads) / of the senders; "
        "samples per learner CPU-s: what one fully busy learner core absorbs (robust to a loaded machine); "
        "actor cores fed: samples/s ingested / raw VecEnv samples/s."
    )


def main() -> None:
    """Measures the raw env baseline, then the sink and train cores with 1, 2, 4 senders; prints a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--quick", action="store_true", help="short windows (< 60 s in all)")
    parser.add_argument("--seconds", type=float, default=None, help="measured window per configuration")
    parser.add_argument(
        "--sender-cpus",
        type=int,
        default=max(1, (os.cpu_count() or 2) // 2),
        help="CPUs the senders are pinned to (the last K; the learner gets the rest)",
    )
    parser.add_argument("--config", default=str(ROOT / "configs" / "demo.yaml"))
    args = parser.parse_args()
    seconds = args.seconds or (2.5 if args.quick else 20.0)
    cfg = load_config(args.config)
    cfg = dataclasses.replace(
        cfg, learner=dataclasses.replace(cfg.learner, run_dir=tempfile.mkdtemp(prefix="ingest_"))
    )
    from learner.service.core_factory import resolve_dims

    obs_dim, amp_dim = resolve_dims(cfg)
    shapes = Shapes(cfg.ppo.horizon, cfg.actors.envs_per_actor, obs_dim, amp_dim, cfg.task.name)
    t_start = time.monotonic()
    raw = raw_env_rate(cfg, shapes.envs, 2.0 if args.quick else 10.0)
    print(f"raw VecEnv: {raw:.0f} samples/s", flush=True)
    rows, layout = run_plan(cfg, shapes, seconds, args.sender_cpus)
    report(cfg, shapes, raw, rows, layout)
    print(f"\nwall time {time.monotonic() - t_start:.0f} s; learner service in this process, senders spawned")


if __name__ == "__main__":
    main()
