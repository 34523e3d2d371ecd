"""Transport benchmark: fragment streaming into the learner and weight broadcast, on loopback.

    .venv/bin/python bench/transport_throughput.py [--quick]

1. Baseline: encode + serialize (and parse + decode + validate) of the same paper-size fragment
   (T=32 x M=16, obs 150, amp 228 -> ~0.85 MB) in this process, as bytes/s.
2. Streaming: 1, 2, 4 client processes (spawned) each with a FragmentStream (K=2) into one in-process
   LearnerService with a SinkCore; fragments/s and MB/s over a fixed window, and the ratio to the baseline.
3. Weight broadcast latency (publish -> subscriber holds the decoded arrays) to 1, 4, 16 subscribers for
   the paper-size policy (MLP 150 -> 1024 -> 512 -> 28, ~2.8 MB) over gRPC (WeightHub + SubscribeWeights)
   and over Redis (MULTI/EXEC + PUBLISH hint, subscribers poll), subscribers as threads of one process.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import shutil
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from learner.service.server import LearnerService, ServiceOptions
from learner.service.sink_learner import SinkCore
from learner.service.synthetic import mlp_arrays, synthetic_fragment
from physhsi.config import Config
from physhsi.config.loader import with_values
from physhsi.humanoid.constants import NUM_DOFS
from physhsi.interfaces import WeightSource
from transport.client import LearnerClient
from transport.codec import decode_fragment_bytes, encode_fragment
from transport.weights import GrpcWeightSource
from transport.weights_redis import RedisWeightSink, RedisWeightSource, redis_client

OBS, AMP, T, M = 150, 228, 32, 16


def _fragment(actor: str, seq: int):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seq)
    frag = synthetic_fragment(
        rng, actor_id=actor, incarnation="i0", seq=seq, steps=T, envs=M, obs_dim=OBS, amp_dim=AMP
    )
    return frag


def serialize_baseline(seconds: float) -> dict[str, float]:
    """Returns encode+serialize and parse+decode rates (bytes/s) of one paper-size fragment."""
    frag = _fragment("a", 0)
    size = len(encode_fragment(frag).SerializeToString())
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        data = encode_fragment(frag).SerializeToString()
        n += 1
    enc = n * size / (time.perf_counter() - t0)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        decode_fragment_bytes(data, OBS, AMP)
        n += 1
    dec = n * size / (time.perf_counter() - t0)
    return {"bytes": float(size), "encode_Bps": enc, "decode_Bps": dec}


def _client_proc(target: str, actor: str, seconds: float, out: mp.Queue, ready: mp.Queue, go: object) -> None:
    client = LearnerClient(target)
    client.register(actor, "bench", M, "i0")
    pool = [
        encode_fragment(_fragment(actor, i)) for i in range(8)
    ]  # 8 > K, so no pooled msg is still pending
    size = pool[0].ByteSize()
    stream = client.fragment_stream(max_unacked=2)
    ready.put(actor)
    go.wait()  # type: ignore[attr-defined]  # all clients start measuring together, after their setup
    seq, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        msg = pool[seq % len(pool)]
        msg.seq = seq
        stream.send(msg, timeout=60)
        seq += 1
    stream.flush(timeout=60)
    out.put((seq, seq * size, time.perf_counter() - t0))
    stream.close()
    client.close()


def _options(values: dict[str, object]) -> ServiceOptions:
    """Returns service options for OBS/AMP fragments: any free gRPC port, no HTTP server, no run dir."""
    quiet = {"service.grpc_port": 0, "service.status_port": -1, "learner.run_dir": ""}
    cfg = with_values(Config(), {**quiet, "learner.checkpoint_every_updates": 0, **values})
    return ServiceOptions.from_config(cfg, OBS, AMP)


def streaming(clients: int, seconds: float) -> dict[str, float]:
    """Returns fragments/s and bytes/s of `clients` spawned client processes into one learner."""
    core = SinkCore({"w": np.zeros(1, np.float32)}, 10**12)
    opts = _options({"service.max_fragments_per_second_per_actor": 0.0, "ppo.max_policy_lag": 10**6})
    service = LearnerService(core, opts).start()
    ctx = mp.get_context("spawn")
    out: mp.Queue = ctx.Queue()
    ready: mp.Queue = ctx.Queue()
    go = ctx.Event()
    procs = [
        ctx.Process(target=_client_proc, args=(service.grpc_address, f"a{i}", seconds, out, ready, go))
        for i in range(clients)
    ]
    for p in procs:
        p.start()
    for _ in procs:
        ready.get(timeout=120)
    go.set()
    results = [out.get(timeout=120) for _ in procs]
    for p in procs:
        p.join()
    service.stop(final_checkpoint=False)
    frags = sum(r[0] for r in results)
    nbytes = sum(r[1] for r in results)
    wall = max(r[2] for r in results)
    return {"fragments_per_s": frags / wall, "Bps": nbytes / wall}


def _latency(sources: list[WeightSource], publish, rounds: int) -> list[float]:  # type: ignore[no-untyped-def]
    """Returns per-round max latency (s) from publish(v) until every source returned version v."""
    worst: list[float] = []
    for r in range(1, rounds + 1):
        done: list[float] = []
        lock = threading.Lock()

        def wait(
            src: WeightSource, version: int = r, done: list[float] = done, lock: threading.Lock = lock
        ) -> None:
            snap = src.poll(version - 1, timeout=30)
            while snap is not None and snap.version < version:
                snap = src.poll(snap.version, timeout=30)
            with lock:
                done.append(time.perf_counter())

        threads = [threading.Thread(target=wait, args=(s,)) for s in sources]
        for th in threads:
            th.start()
        time.sleep(0.05)  # every subscriber is waiting before the publish
        t0 = time.perf_counter()
        publish(r)
        for th in threads:
            th.join()
        worst.append(max(done) - t0)
    return worst


def grpc_broadcast(subscribers: int, rounds: int, arrays: dict[str, np.ndarray]) -> list[float]:
    """Returns per-round worst latencies over the learner's SubscribeWeights stream."""
    core = SinkCore(arrays, 10**12)
    opts = _options({"service.grpc_workers": subscribers + 8})
    service = LearnerService(core, opts).start()
    client = LearnerClient(service.grpc_address)
    sources: list[WeightSource] = [GrpcWeightSource(client.channel, f"s{i}") for i in range(subscribers)]
    for s in sources:
        s.poll(-1, timeout=30)  # initial version 0 delivered
    lat = _latency(sources, lambda v: service.hub.publish(v, {**arrays, "version": np.asarray(v)}), rounds)
    for s in sources:
        s.close()
    client.close()
    service.stop(final_checkpoint=False)
    return lat


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def redis_broadcast(url: str, subscribers: int, rounds: int, arrays: dict[str, np.ndarray]) -> list[float]:
    """Returns per-round worst latencies over Redis (blob + version + hint)."""
    sink = RedisWeightSink(redis_client(url), f"bench{subscribers}")
    sink.publish(0, arrays)
    sources: list[WeightSource] = [
        RedisWeightSource(redis_client(url), f"bench{subscribers}", 0.5) for _ in range(subscribers)
    ]
    lat = _latency(sources, lambda v: sink.publish(v, arrays), rounds)
    for s in sources:
        s.close()
    sink.close()
    return lat


def _ms(values: list[float]) -> str:
    return f"median {1e3 * statistics.median(values):.1f} ms, max {1e3 * max(values):.1f} ms"


def main() -> int:
    """Runs every measurement and prints a Markdown summary; returns 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short windows (< 30 s in all)")
    args = parser.parse_args()
    window, rounds = (1.0, 3) if args.quick else (6.0, 10)
    base = serialize_baseline(window / 2)
    print(f"fragment {base['bytes'] / 1e6:.2f} MB; serialize {base['encode_Bps'] / 1e6:.0f} MB/s, "
          f"parse+validate {base['decode_Bps'] / 1e6:.0f} MB/s (single thread)")  # fmt: skip
    print("\n| clients | fragments/s | MB/s | vs serialize |\n|---|---|---|---|")
    for n in (1, 2, 4):
        r = streaming(n, window)
        print(
            f"| {n} | {r['fragments_per_s']:.1f} | {r['Bps'] / 1e6:.1f} | {r['Bps'] / base['encode_Bps']:.2f} |"
        )
    arrays = mlp_arrays(np.random.default_rng(0), OBS, (1024, 512), NUM_DOFS)
    mb = sum(a.nbytes for a in arrays.values()) / 1e6
    print(f"\nweight broadcast, {mb:.2f} MB policy, {rounds} rounds (worst subscriber per round)")
    print("\n| subscribers | gRPC | Redis |\n|---|---|---|")
    exe = shutil.which("redis-server")
    port = _free_port()
    proc = subprocess.Popen([exe, "--port", str(port), "--bind", "127.0.0.1", "--save", ""],  # type: ignore[list-item]
                            stdout=subprocess.DEVNULL) if exe else None  # fmt: skip
    time.sleep(0.3)
    try:
        for n in (1, 4, 16):
            g = _ms(grpc_broadcast(n, rounds, arrays))
            rd = (
                _ms(redis_broadcast(f"redis://127.0.0.1:{port}/0", n, rounds, arrays))
                if proc
                else "no redis-server"
            )
            print(f"| {n} | {g} | {rd} |")
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
