"""Benchmark: the same PPO workload through RLlib (new API stack) and through physhsi, same env, same machine.

    make bench-rllib                       # builds .venv-rllib once, then runs this script
    .venv/bin/python bench/rllib_compare.py [--quick] [--seconds S] [--config configs/demo.yaml]

RLlib 2.58 needs gymnasium 1.2.2 (physhsi pins 1.3.0), so it lives in `.venv-rllib`; this script runs in our
venv, runs our side in-process and the RLlib side as a subprocess of `.venv-rllib/bin/python` (the same
file with `--side rllib`), and prints both env samples/s and the ratio.

* ours: `launch.driver.train` (local Ray, `actors.num_actors` actors x `envs_per_actor` envs, horizon T,
  PPO + AMP discriminator learner) for a fixed wall time; the rate is samples trained per second between
  the first finished update and the end, read from the run's metrics.csv.
* RLlib: PPO with num_env_runners = num_actors, num_envs_per_env_runner = envs_per_actor,
  rollout_fragment_length = T, train batch = ppo.batch_samples, the same minibatch / epochs / learning rate
  and MLP sizes (ReLU, separate value net); the rate is env steps sampled (= trained: RLlib's PPO is
  synchronous) per second over whole `train()` iterations after one warm-up iteration. Two env paths:
  `gym` = the gymnasium `physhsi.envs.make_env` HSIEnv (registered with `register_env`), M of them in
  gymnasium's SyncVectorEnv (what a user would do first); `vec` = one batched VecEnv per env runner through
  `VecEnvAdapter` (gym_env_vectorize_mode "vector_entry_point"), which removes our 1-env overhead.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RLLIB_PYTHON = ROOT / ".venv-rllib" / "bin" / "python"
sys.path.insert(0, str(ROOT))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

from physhsi.config import Config, load_config  # noqa: E402
from physhsi.humanoid.constants import NUM_DOFS  # noqa: E402

DIFFERENCES = (
    "RLlib's PPO trains no AMP discriminator and computes no style reward, while our learner does both on "
    "every batch, so per sample RLlib's learner does less work: this biases the comparison in RLlib's "
    "favour. RLlib's policy head also outputs a learned log-std (ours: fixed std). RLlib alternates "
    "sampling and training (synchronous); ours overlaps them (asynchronous, policy lag <= "
    "ppo.max_policy_lag). Our rate counts trained samples (stale fragments excluded)."
)


def _ppo_config(cfg: Config, variant: str) -> Any:
    """Returns RLlib's PPOConfig for the same workload as `cfg` (runners x envs, fragment, batch, net)."""
    from ray.rllib.algorithms.ppo import PPOConfig  # type: ignore[import-not-found]
    from ray.rllib.core.rl_module.default_model_config import (  # type: ignore[import-not-found]
        DefaultModelConfig,
    )

    n, m, t = cfg.actors.num_actors, cfg.actors.envs_per_actor, cfg.ppo.horizon
    return (
        PPOConfig()
        .environment("physhsi")
        .framework("torch")
        .env_runners(
            num_env_runners=n,
            num_envs_per_env_runner=m,
            rollout_fragment_length=t,
            num_cpus_per_env_runner=1,
            gym_env_vectorize_mode="vector_entry_point" if variant == "vec" else "sync",
        )
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=cfg.ppo.batch_samples,
            minibatch_size=cfg.ppo.minibatch_size,
            num_epochs=cfg.ppo.epochs,
            lr=cfg.ppo.learning_rate,
            gamma=cfg.ppo.gamma,
        )
        .rl_module(
            model_config=DefaultModelConfig(
                fcnet_hiddens=list(cfg.ppo.policy_hidden), fcnet_activation="relu", vf_share_layers=False
            )
        )
    )


def _rllib_side(cfg_path: str, seconds: float, variant: str, out: Path) -> None:
    """Runs RLlib PPO for about `seconds` after one warm-up iteration; writes the result JSON to `out`.

    variant 'gym': each env runner vectorizes 1-env HSIEnvs with gymnasium's SyncVectorEnv (the default
    path); 'vec': each env runner gets one batched VecEnv through `VecEnvAdapter` (vector_entry_point).
    """
    import ray
    from ray.tune.registry import register_env  # type: ignore[import-not-found]

    cfg = load_config(cfg_path)
    if variant == "vec":
        # RLlib hands the vector entry point a plain dict (env_config | num_envs): no worker index in it.
        register_env("physhsi", lambda ctx: VecEnvAdapter(cfg_path, os.getpid(), int(ctx["num_envs"])))
    else:
        register_env("physhsi", lambda ctx: _rllib_env(cfg_path, ctx.worker_index, ctx.vector_index))
    n = cfg.actors.num_actors
    algo_cfg = _ppo_config(cfg, variant)
    ray.init(num_cpus=max(os.cpu_count() or 1, n), include_dashboard=False, log_to_driver=False)
    try:
        algo = algo_cfg.build_algo()
        algo.train()  # warm-up: env runners up, first batch sampled and trained
        sampled0, t0, iters = _sampled(algo), time.monotonic(), 0
        sampling_s = 0.0
        while time.monotonic() - t0 < seconds or iters == 0:
            timers = algo.train().get("timers", {})
            sampling_s += float(timers.get("env_runner_sampling_timer", 0.0))
            iters += 1
        wall = time.monotonic() - t0
        sampled = _sampled(algo) - sampled0
        algo.stop()
    finally:
        ray.shutdown()
    result = {"samples_per_s": sampled / wall, "iterations": iters, "wall_s": wall, "samples": sampled,
              "sampling_share": sampling_s / wall}  # fmt: skip
    out.write_text(json.dumps(result))


def _sampled(algo: Any) -> int:
    """Returns RLlib's lifetime count of env steps sampled."""
    from ray.rllib.utils.metrics import (  # type: ignore[import-not-found]
        ENV_RUNNER_RESULTS,
        NUM_ENV_STEPS_SAMPLED_LIFETIME,
    )

    return int(algo.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0))


class VecEnvAdapter(gym.vector.VectorEnv):
    """Our batched VecEnv as a gymnasium VectorEnv with NEXT_STEP autoreset (what RLlib's env runner expects).

    VecEnv resets finished envs within the same step; here a finished env reports its final observation
    and flags, and on the next call its new episode's observation (after one step from the reset state,
    whose reward is dropped: a negligible change for a throughput benchmark).
    """

    def __init__(self, cfg_path: str, stream: int, num_envs: int) -> None:
        from gymnasium.vector.utils import batch_space

        from physhsi.envs import make_vec_env, rsi_sampler
        from physhsi.seeding import derive_seed

        cfg = load_config(cfg_path)
        seed = derive_seed(cfg.env.seed, f"rllib-vec-{stream}") % (2**31)
        self.vec = make_vec_env(cfg.task.name, cfg, num_envs, seed=seed, reset_state_sampler=rsi_sampler(cfg))
        self.num_envs = num_envs
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (self.vec.obs_dim,), np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (NUM_DOFS,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}
        self._pending = np.zeros(num_envs, bool)

    def reset(self, *, seed: Any = None, options: Any = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Returns (obs [M, Do], {}) of freshly reset envs (seeded once at construction)."""
        self._pending[:] = False
        return self.vec.reset(), {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Returns (obs [M, Do], reward [M], terminated [M], truncated [M], {}) with next-step autoreset."""
        r = self.vec.step(np.clip(np.asarray(actions, np.float32), -1.0, 1.0))
        done, pending = r.terminated | r.truncated, self._pending
        obs = np.where(done[:, None], r.final_obs, r.obs)
        obs[pending] = r.obs[pending]
        reward, term, trunc = r.reward.copy(), r.terminated.copy(), r.truncated.copy()
        reward[pending], term[pending], trunc[pending] = 0.0, False, False
        self._pending = done & ~pending
        return obs, reward, term, trunc, {}


def _rllib_env(cfg_path: str, worker: int, vector: int) -> Any:
    """Returns the gymnasium HSIEnv with its own random stream per (env runner, vector index)."""
    from physhsi.envs import make_env, rsi_sampler
    from physhsi.seeding import derive_seed

    cfg = load_config(cfg_path)
    env = make_env(cfg.task.name, cfg, reset_state_sampler=rsi_sampler(cfg))
    env.vec.seed_env(0, derive_seed(cfg.env.seed, f"rllib-{worker}", str(vector)) % (2**63))
    return env


def ours(cfg: Config, seconds: float) -> dict[str, float]:
    """Runs `launch.driver.train` for warm-up + `seconds`; returns samples trained/received per second."""
    from launch.driver import TrainOptions, train

    run_dir = Path(tempfile.mkdtemp(prefix="rllib_cmp_ours_"))
    cfg = dataclasses.replace(
        cfg,
        learner=dataclasses.replace(cfg.learner, run_dir=str(run_dir)),
        service=dataclasses.replace(cfg.service, status_port=0),  # a free port: 8080 may be taken
    )
    stop = threading.Event()
    # Ends `seconds` after the first finished update, so both sides exclude start-up the same way.
    watcher = threading.Thread(target=_stop_after_first_update, args=(run_dir, seconds, stop), daemon=True)
    watcher.start()
    train(cfg, TrainOptions(progress_every_s=1.0, duration_s=seconds + 180.0), stop)
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    live = [r for r in rows if int(r["samples_trained"]) > 0]
    if len(live) < 2:
        raise RuntimeError(f"our run finished fewer than 2 progress rows after its first update ({rows})")
    first, last = live[0], live[-1]
    dt = float(last["wall_s"]) - float(first["wall_s"])
    return {
        "samples_per_s": (int(last["samples_trained"]) - int(first["samples_trained"])) / dt,
        "received_per_s": (int(last["samples_received"]) - int(first["samples_received"])) / dt,
        "updates": float(int(last["updates"]) - int(first["updates"])),
        "wall_s": dt,
    }


def _stop_after_first_update(run_dir: Path, seconds: float, stop: threading.Event) -> None:
    path = run_dir / "metrics.csv"
    while not stop.wait(0.5):
        if path.is_file() and any(int(r["samples_trained"]) > 0 for r in csv.DictReader(path.open())):
            break
    stop.wait(seconds)
    stop.set()


def rllib(cfg_path: str, seconds: float, variant: str) -> dict[str, float] | str:
    """Runs the RLlib side in .venv-rllib; returns its result, or a string saying why it could not run."""
    if not RLLIB_PYTHON.exists():
        return f"{RLLIB_PYTHON} missing: run `make bench-rllib` (builds .venv-rllib)"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rllib.json"
        cmd = [str(RLLIB_PYTHON), __file__, "--side", "rllib", "--variant", variant, "--config", cfg_path,
               "--seconds", str(seconds), "--out", str(out)]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 600)
        if proc.returncode != 0 or not out.is_file():
            return f"RLlib run failed (exit {proc.returncode}): {proc.stderr.strip()[-2000:]}"
        return dict(json.loads(out.read_text()))


def main() -> None:
    """Runs both sides one after the other and prints their samples/s and the ratio."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short windows")
    parser.add_argument("--seconds", type=float, default=None, help="measured wall time per side")
    parser.add_argument("--config", default=str(ROOT / "configs" / "demo.yaml"))
    parser.add_argument("--side", choices=["both", "rllib"], default="both", help=argparse.SUPPRESS)
    parser.add_argument("--out", default="", help=argparse.SUPPRESS)
    parser.add_argument("--variant", choices=["gym", "vec"], default="gym", help=argparse.SUPPRESS)
    args = parser.parse_args()
    seconds = args.seconds or (15.0 if args.quick else 60.0)
    if args.side == "rllib":
        _rllib_side(args.config, seconds, args.variant, Path(args.out))
        return
    cfg = load_config(args.config)
    print(f"config {cfg.name}: {cfg.actors.num_actors} actors x {cfg.actors.envs_per_actor} envs, horizon "
          f"{cfg.ppo.horizon}, batch {cfg.ppo.batch_samples}, minibatch {cfg.ppo.minibatch_size}, "
          f"epochs {cfg.ppo.epochs}, MLP {list(cfg.ppo.policy_hidden)}; {seconds:.0f} s per side", flush=True)  # fmt: skip
    mine = ours(cfg, seconds)
    print(f"physhsi: {mine['samples_per_s']:.0f} samples/s trained ({mine['received_per_s']:.0f}/s received,"
          f" {mine['updates']:.0f} updates in {mine['wall_s']:.0f} s)", flush=True)  # fmt: skip
    for variant, label in (
        ("gym", "HSIEnv x M in gymnasium SyncVectorEnv"),
        ("vec", "our VecEnv via adapter"),
    ):
        theirs = rllib(args.config, seconds, variant)
        if isinstance(theirs, str):
            print(f"RLlib ({label}): not measured: {theirs}")
            continue
        print(f"RLlib ({label}): {theirs['samples_per_s']:.0f} env samples/s ({theirs['iterations']:.0f} "
              f"iterations in {theirs['wall_s']:.0f} s, {theirs['sampling_share']:.0%} of it sampling); "
              f"ratio physhsi / RLlib = {mine['samples_per_s'] / theirs['samples_per_s']:.2f}", flush=True)  # fmt: skip
    print(f"differences: {DIFFERENCES}")


if __name__ == "__main__":
    main()
