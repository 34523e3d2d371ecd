"""Learner throughput: samples/s through one full update (PPO epochs + discriminator), paper network sizes.

Prints, from one run on one machine: the torch float32 matmul peak (GFLOP/s), the update's samples/s, the
matmul FLOPs of one update (counted by torch's FlopCounterMode, forward + backward + gradient penalty) and
the fraction of the matmul peak the update reaches; plus actor inference time for M=64 envs on one thread.

    .venv/bin/python bench/learner_throughput.py [--quick] [--device cpu|cuda]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import flop_registry

from learner.learner import Learner
from physhsi.config import Config
from physhsi.config.loader import build
from physhsi.fragment import Fragment
from physhsi.humanoid.constants import NUM_DOFS
from physhsi.models import InferencePolicy

OBS_DIM = 114 + 40  # 114-D humanoid state + ~40-D object/goal features
AMP_DIM = 228  # two 114-D states (s_t, s_t+1)
ACTION_DIM = NUM_DOFS


class MatmulFlops(TorchDispatchMode):
    """Counts FLOPs of every dispatched op torch has a FLOP formula for (mm, addmm, bmm, conv...).

    Used instead of FlopCounterMode, whose module hooks refuse autograd.grad on a leaf (the gradient
    penalty); dispatch-level counting sees forward, backward and double-backward alike.
    """

    def __init__(self) -> None:
        super().__init__()
        self.total = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):  # type: ignore[no-untyped-def]
        kwargs = kwargs or {}
        out = func(*args, **kwargs)
        formula = flop_registry.get(func._overloadpacket)
        if formula is not None:
            self.total += int(formula(*args, **kwargs, out_val=out))
        return out


def sync(device: torch.device) -> None:
    """Waits for queued CUDA work so wall-clock timings are honest."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def matmul_gflops(device: torch.device, n: int, repeats: int) -> float:
    """Returns the measured float32 n x n matmul rate in GFLOP/s on `device`."""
    a = torch.randn(n, n, device=device)
    b = torch.randn(n, n, device=device)
    a @ b  # warm-up: first call pays for thread-pool/kernel setup
    sync(device)
    start = time.perf_counter()
    for _ in range(repeats):
        a @ b
    sync(device)
    return 2.0 * n**3 * repeats / (time.perf_counter() - start) / 1e9


def bench_config(quick: bool) -> Config:
    """Returns the paper's networks with a batch sized for this machine (smaller under --quick)."""
    ppo = {"batch_samples": 4096, "minibatch_size": 1024, "epochs": 2} if quick else {}
    amp = {"disc_minibatch_size": 256, "demo_buffer_size": 8192, "replay_size": 8192} if quick else {}
    if not quick:
        ppo = {"batch_samples": 32768, "minibatch_size": 8192, "epochs": 6}
        amp = {"disc_minibatch_size": 2048, "demo_buffer_size": 65536, "replay_size": 65536}
    return build(Config, {"ppo": ppo, "amp": amp})


def make_fragment(seq: int, version: int, t: int, m: int, rng: np.random.Generator) -> Fragment:
    """Returns a random fragment with paper dimensions (values don't change the FLOPs)."""
    f32 = np.float32
    timeouts = rng.random((t, m)) < 0.01
    return Fragment(
        actor_id="bench", incarnation="0", seq=seq, policy_version=version, task="sit",
        obs=rng.standard_normal((t + 1, m, OBS_DIM), dtype=f32),
        amp_obs=rng.standard_normal((t, m, AMP_DIM), dtype=f32),
        actions=0.1 * rng.standard_normal((t, m, ACTION_DIM), dtype=f32),
        logp=rng.standard_normal((t, m), dtype=f32),
        task_rewards=rng.random((t, m), dtype=f32), terminations=np.zeros((t, m), bool), timeouts=timeouts,
        timeout_obs=rng.standard_normal((int(timeouts.sum()), OBS_DIM), dtype=f32),
    )  # fmt: skip


def fill(learner: Learner, rng: np.random.Generator, seq: int) -> int:
    """Ingests 32-step x 128-env fragments until the learner is ready; returns the next seq."""
    while not learner.ready():
        assert learner.ingest(make_fragment(seq, learner.version, 32, 128, rng))
        seq += 1
    return seq


def bench_update(cfg: Config, device: torch.device, compiled: bool = False) -> dict[str, float]:
    """Returns seconds, samples and matmul FLOPs of one steady-state update.

    Update 1 is a warm-up (fills the demo pool and the replay buffer; with `compiled`, also compiles),
    update 2 counts FLOPs (the counter slows it down), update 3 is timed. `compiled` runs the policy and
    value MLPs through `torch.compile` (the discriminator stays eager: its gradient penalty needs double
    backward, which compiled graphs do not support).
    """
    rng = np.random.default_rng(0)
    learner = Learner(cfg, OBS_DIM, AMP_DIM, lambda n, r: r.standard_normal((n, AMP_DIM)), str(device))
    if compiled:
        learner.nets.policy.net = torch.compile(learner.nets.policy.net)  # type: ignore[assignment]
        learner.nets.value_net = torch.compile(learner.nets.value_net)  # type: ignore[assignment]
    seq = fill(learner, rng, 0)
    learner.update()
    seq = fill(learner, rng, seq)
    counter = MatmulFlops()
    with counter:
        learner.update()
    flops = float(counter.total)
    seq = fill(learner, rng, seq)
    sync(device)
    start = time.perf_counter()
    metrics = learner.update()
    sync(device)
    seconds = time.perf_counter() - start
    return {"samples": metrics["batch_samples"], "seconds": seconds, "flops": flops}


def bench_inference(cfg: Config, envs: int, calls: int) -> float:
    """Returns the mean seconds of one `InferencePolicy.act` for `envs` envs on one CPU thread."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    learner = Learner(cfg, OBS_DIM, AMP_DIM, lambda n, r: r.standard_normal((n, AMP_DIM)))
    policy = InferencePolicy.from_state(learner.policy_state())
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((envs, OBS_DIM), dtype=np.float32)
    policy.act(obs, rng=rng)
    start = time.perf_counter()
    for _ in range(calls):
        policy.act(obs, rng=rng)
    seconds = (time.perf_counter() - start) / calls
    torch.set_num_threads(threads)
    return seconds


def main() -> None:
    """Runs the benchmark and prints one line per measurement."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--quick", action="store_true", help="small batch, finishes in < 30 s")
    parser.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    parser.add_argument("--compile", action="store_true", help="also time the update with torch.compile")
    args = parser.parse_args()
    device = torch.device(args.device)
    cfg = bench_config(args.quick)
    peak = matmul_gflops(device, 1024 if args.quick else 2048, 10 if args.quick else 20)
    upd = bench_update(cfg, device)
    achieved = upd["flops"] / upd["seconds"] / 1e9
    infer = bench_inference(cfg, 64, 100 if args.quick else 500)
    print(f"device={device} torch_threads={torch.get_num_threads()} quick={args.quick}")
    print(f"config: batch={cfg.ppo.batch_samples} minibatch={cfg.ppo.minibatch_size} epochs={cfg.ppo.epochs} "
          f"disc_minibatch={cfg.amp.disc_minibatch_size} nets={list(cfg.ppo.policy_hidden)}")  # fmt: skip
    print(f"matmul peak: {peak:.1f} GFLOP/s")
    print(f"update: {upd['samples']:.0f} samples in {upd['seconds']:.2f} s = {upd['samples'] / upd['seconds']:.0f} "
          f"samples/s; {upd['flops'] / 1e12:.3f} TFLOP matmul -> {achieved:.1f} GFLOP/s "
          f"= {100 * achieved / peak:.0f}% of matmul peak")  # fmt: skip
    print(f"inference M=64, 1 thread: {infer * 1e3:.3f} ms per call = {infer / 64 * 1e6:.1f} us per env")
    if args.compile:
        t0 = time.perf_counter()
        comp = bench_update(cfg, device, compiled=True)
        print(f"torch.compile (policy + value MLPs): update {comp['seconds']:.2f} s vs eager "
              f"{upd['seconds']:.2f} s = {upd['seconds'] / comp['seconds']:.2f}x "
              f"(whole bench incl. compiling {time.perf_counter() - t0:.0f} s)")  # fmt: skip


if __name__ == "__main__":
    main()
