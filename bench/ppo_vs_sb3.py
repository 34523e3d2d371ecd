"""Correctness check: our PPO learner (`learner.learner.Learner`) vs stable-baselines3 PPO on Hopper-v5.

    make bench-sb3 BENCH_ARGS="--steps 300000 --seeds 0 1 --out runs/ppo_vs_sb3.json"
    .venv/bin/python bench/ppo_vs_sb3.py [--quick] [--steps N] [--seeds 0 1] [--out FILE] [--set K=V ...]

Both sides train on Gymnasium's `Hopper-v5` with the same sample budget (rounded up to whole rollouts of
`n_steps`, as SB3's `learn` does), one environment each, one after the other in this process with one torch
thread. SB3 uses its own PPO defaults (the original paper's MuJoCo settings, `SB3_HPARAMS`); our Learner gets
the same horizon / batch / minibatch / epochs / gamma / lambda / lr / clip / grad-norm / value coefficient
through `physhsi.config.loader` overrides (`our_overrides`), AMP disabled (style weight 0, task weight 1,
a 1-d zero discriminator input). Reported per run: the mean return of `--eval-episodes` deterministic
evaluation episodes at the end and the mean training return of episodes that ended in the last 10% of
the steps; and the ratio ours / SB3 of the seed-mean final (evaluation) returns.

Without stable-baselines3 installed (`pip install -e '.[sb3]'`, or `make bench-sb3`), `--quick` runs our
side only and says so (so `make bench` passes without the extra); a full run refuses to start.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))  # the sibling module hopper_rollouts

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from hopper_rollouts import ENV_ID, EpisodeLog, HopperCollector, evaluate  # noqa: E402

from learner.learner import Learner  # noqa: E402
from physhsi.config import Config, load_config  # noqa: E402
from physhsi.config.schema import PPOConfig  # noqa: E402
from physhsi.models import InferencePolicy  # noqa: E402

# stable-baselines3 2.9.2 PPO defaults (ppo.py / ActorCriticPolicy), written out so the JSON records them.
SB3_HPARAMS: dict[str, Any] = {
    "n_envs": 1,
    "n_steps": 2048,
    "batch_size": 64,
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "clip_range_vf": None,
    "normalize_advantage": True,
    "ent_coef": 0.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "target_kl": None,
    "net_arch": {"pi": [64, 64], "vf": [64, 64]},
    "activation_fn": "Tanh",
    "ortho_init": True,
    "log_std_init": 0.0,
    "obs_normalization": False,
}
DIFFERENCES = (
    "Ours normalizes observations (running mean/std, clip 5) and value targets, uses ReLU MLPs with "
    "PyTorch's default init, Adam eps 1e-8, normalizes advantages over the whole batch and clips the "
    "gradient norm per network (policy / value / discriminator); SB3 (defaults) uses no observation "
    "normalization, Tanh MLPs with orthogonal init, Adam eps 1e-5, per-minibatch advantage normalization "
    "and one global gradient-norm clip. Our learner also trains an (unused, 1-d) AMP discriminator."
)


# ------------------------------------------------------------------ configuration
def our_overrides(seed: int) -> tuple[list[str], list[str]]:
    """Returns (`--set` overrides matching SB3_HPARAMS on our schema, optional overrides skipped).

    Optional ones (learned std, KL-adaptive lr off, humanoid standing init off) are applied only when
    the schema has the field, so the bench runs before and after those learner changes.
    """
    hp = SB3_HPARAMS
    sets = [
        "ppo.policy_hidden=[64, 64]",
        "ppo.value_hidden=[64, 64]",
        f"ppo.learning_rate={hp['learning_rate']}",
        f"ppo.gamma={hp['gamma']}",
        f"ppo.gae_lambda={hp['gae_lambda']}",
        f"ppo.clip_ratio={hp['clip_range']}",
        f"ppo.horizon={hp['n_steps']}",  # one fragment = one SB3 rollout: GAE is never cut in between
        f"ppo.batch_samples={hp['n_steps'] * hp['n_envs']}",
        f"ppo.minibatch_size={hp['batch_size']}",
        f"ppo.epochs={hp['n_epochs']}",
        f"ppo.critic_coef={hp['vf_coef']}",
        f"ppo.grad_norm={hp['max_grad_norm']}",
        "ppo.bounds_loss_coef=0.0",  # SB3 has no action-bound penalty
        "ppo.normalize_advantage=true",
        "amp.style_reward_weight=0.0",
        "amp.task_reward_weight=1.0",
        "amp.disc_hidden=[16]",
        "amp.demo_buffer_size=4096",
        f"learner.seed={seed}",
    ]
    optional = {
        "learn_action_std": ["ppo.learn_action_std=true", f"ppo.action_log_std={hp['log_std_init']}"],
        "kl_target": ["ppo.kl_target=0.0"],
        "standing_init": ["ppo.standing_init=false"],
    }
    have = {f.name for f in dataclasses.fields(PPOConfig)}
    skipped: list[str] = []
    for name, items in optional.items():
        (sets if name in have else skipped).extend(items)
    return sets, skipped


def zero_demos(n: int, rng: np.random.Generator) -> np.ndarray:
    """Demo sampler for the unused discriminator: n rows of a 1-d zero AMP observation."""
    return np.zeros((n, 1), np.float32)


def _progress(side: str, seed: int, steps: int, start: float, log: EpisodeLog, extra: str = "") -> None:
    """Prints one progress line (steps, steps/s, mean return of the last 10 training episodes)."""
    rate = steps / max(time.perf_counter() - start, 1e-9)
    print(
        f"[{side} seed {seed}] steps {steps} | {rate:.0f} steps/s | train return (last 10 eps) "
        f"{log.recent_mean():.1f} | episodes {len(log.returns)}{extra}",
        flush=True,
    )


# ------------------------------------------------------------------ the two sides
def run_ours(steps: int, seed: int, eval_episodes: int, extra_sets: Sequence[str]) -> dict[str, Any]:
    """Trains our Learner on Hopper-v5 for `steps` env steps (whole rollouts); returns the run's results."""
    sets, skipped = our_overrides(seed)
    cfg: Config = load_config(None, [*sets, *extra_sets])
    learner = Learner(cfg, obs_dim=11, amp_dim=1, demo_sampler=zero_demos, action_dim=3)
    log = EpisodeLog()
    collector = HopperCollector(SB3_HPARAMS["n_envs"], seed, log)
    start, metrics = time.perf_counter(), {}
    while collector.steps < steps:
        policy = InferencePolicy.from_state(learner.policy_state())
        frag = collector.collect(policy, cfg.ppo.horizon)
        if not learner.ingest(frag):
            raise RuntimeError(f"learner dropped fragment {frag.seq}: {learner.counters}")
        if learner.ready():
            metrics = learner.update()
            std = f" | std {metrics['action_std']:.3f}" if "action_std" in metrics else ""
            _progress("ours", seed, collector.steps, start, log, std)
    train_s = time.perf_counter() - start
    final = InferencePolicy.from_state(learner.policy_state())
    evals = evaluate(
        lambda o: final.act(np.asarray(o, np.float32)[None], deterministic=True)[0][0], eval_episodes, seed
    )
    keep = (
        "action_std",
        "learning_rate",
        "approx_kl",
        "clip_fraction",
        "is_weight_mean",
        "explained_variance",
    )
    return _result(
        "ours", seed, collector.steps, train_s, log, evals,
        overrides=[*sets, *extra_sets], skipped_overrides=skipped,
        last_update={k: metrics[k] for k in keep if k in metrics},
    )  # fmt: skip


def _result(
    side: str, seed: int, steps: int, train_s: float, log: EpisodeLog, evals: list[float], **extra: Any
) -> dict[str, Any]:
    """Returns the JSON record of one run and prints its summary line."""
    tail, n_tail = log.tail_mean(steps)
    res = {
        "side": side,
        "seed": seed,
        "steps": steps,
        "train_seconds": round(train_s, 1),
        "steps_per_s": round(steps / max(train_s, 1e-9), 1),
        "eval_return_mean": float(np.mean(evals)),
        "eval_return_std": float(np.std(evals)),
        "eval_returns": evals,
        "train_return_last10pct": tail,
        "train_episodes_last10pct": n_tail,
        "train_episodes": len(log.returns),
        **extra,
    }
    print(
        f"[{side} seed {seed}] done: eval {res['eval_return_mean']:.1f}, last-10% train {tail:.1f}",
        flush=True,
    )
    return res


def sb3_available() -> bool:
    """Returns True when stable-baselines3 can be imported."""
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        return False
    return True


def _sb3_callback(seed: int, log: EpisodeLog, monitor: Any, start: float) -> Any:
    """Returns an SB3 callback that copies finished episodes into `log` and prints progress per rollout."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):  # type: ignore[misc]
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            lengths = monitor.get_episode_lengths()
            for ret, length in zip(
                monitor.get_episode_rewards()[len(log.returns) :], lengths[len(log.returns) :], strict=True
            ):
                log.add((log.ends[-1] if log.ends else 0) + int(length), float(ret), int(length))
            _progress("sb3", seed, int(self.num_timesteps), start, log)

    return Progress()


def run_sb3(steps: int, seed: int, eval_episodes: int) -> dict[str, Any]:
    """Trains SB3 PPO (SB3_HPARAMS = its defaults) on Hopper-v5 for `steps` env steps; returns results."""
    from stable_baselines3 import PPO, __version__
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    monitor: Any = Monitor(gym.make(ENV_ID))
    venv = DummyVecEnv([lambda: monitor])
    hp = SB3_HPARAMS
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", **{k: hp[k] for k in _SB3_KWARGS})
    log, start = EpisodeLog(), time.perf_counter()
    model.learn(total_timesteps=steps, callback=_sb3_callback(seed, log, monitor, start))
    train_s = time.perf_counter() - start
    evals = evaluate(lambda o: model.predict(o, deterministic=True)[0], eval_episodes, seed)
    return _result("sb3", seed, int(model.num_timesteps), train_s, log, evals, sb3_version=__version__)


_SB3_KWARGS = (
    "n_steps", "batch_size", "n_epochs", "learning_rate", "gamma", "gae_lambda", "clip_range",
    "clip_range_vf", "normalize_advantage", "ent_coef", "vf_coef", "max_grad_norm", "target_kl",
)  # fmt: skip


# ------------------------------------------------------------------ report
def summarize(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Returns per-side seed means of the final eval / last-10% train returns and the ours/SB3 ratios."""
    out: dict[str, Any] = {}
    for side in ("ours", "sb3"):
        mine = [r for r in runs if r["side"] == side]
        if mine:
            out[side] = {
                "eval_return_mean": float(np.mean([r["eval_return_mean"] for r in mine])),
                "train_return_last10pct": float(np.nanmean([r["train_return_last10pct"] for r in mine])),
                "seeds": [r["seed"] for r in mine],
            }
    if "ours" in out and "sb3" in out:
        for key in ("eval_return_mean", "train_return_last10pct"):
            den = out["sb3"][key]
            out[f"ratio_{key}"] = out["ours"][key] / den if den else float("nan")
    return out


def markdown(runs: list[dict[str, Any]], summary: dict[str, Any]) -> str:
    """Returns the markdown table of all runs, seed means and the ours / SB3 ratio."""
    lines = [
        "| side | seed | steps | steps/s | final eval return (mean ± std) | train return, last 10% |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in runs:
        lines.append(
            f"| {r['side']} | {r['seed']} | {r['steps']} | {r['steps_per_s']:.0f} | "
            f"{r['eval_return_mean']:.1f} ± {r['eval_return_std']:.1f} | {r['train_return_last10pct']:.1f} |"
        )
    for side in ("ours", "sb3"):
        if side in summary:
            s = summary[side]
            lines.append(
                f"| **{side} mean** | {s['seeds']} | | | {s['eval_return_mean']:.1f} | {s['train_return_last10pct']:.1f} |"
            )
    if "ratio_eval_return_mean" in summary:
        lines.append(
            f"\nratio ours / SB3 (seed means): final eval {summary['ratio_eval_return_mean']:.3f}, "
            f"last-10% train {summary['ratio_train_return_last10pct']:.3f}"
        )
    return "\n".join(lines)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Returns the command-line arguments (with --quick's small budget applied)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--steps", type=int, default=300_000, help="env steps per run (rounded up to n_steps)"
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--out", default="", help="write the JSON result here")
    parser.add_argument(
        "--quick", action="store_true", help="smoke test: 2 rollouts, 1 seed, 2 eval episodes"
    )
    parser.add_argument("--sides", nargs="+", choices=["ours", "sb3"], default=["ours", "sb3"])
    parser.add_argument("--set", dest="sets", action="append", default=[], help="extra override for ours")
    args = parser.parse_args(argv)
    if args.quick:
        args.steps, args.seeds, args.eval_episodes = 2 * SB3_HPARAMS["n_steps"], args.seeds[:1], 2
    n = SB3_HPARAMS["n_steps"]
    args.steps = -(-args.steps // n) * n  # whole rollouts on both sides
    return args


def main(argv: Sequence[str] | None = None) -> None:
    """Runs every (side, seed) training sequentially, then prints the table and writes the JSON."""
    args = parse_args(argv)
    torch.set_num_threads(1)
    sides = list(args.sides)
    if "sb3" in sides and not sb3_available():
        if not args.quick:
            raise SystemExit(
                "stable-baselines3 is not installed: pip install -e '.[sb3]' (or make bench-sb3)"
            )
        print("stable-baselines3 not installed: --quick runs our side only (make bench-sb3 installs it)")
        sides.remove("sb3")
    print(f"{ENV_ID}: {args.steps} env steps per run, seeds {args.seeds}, sides {sides}", flush=True)
    runs: list[dict[str, Any]] = []
    for seed in args.seeds:  # seed-major, so the first comparison is visible after two runs
        for side in sides:
            if side == "ours":
                runs.append(run_ours(args.steps, seed, args.eval_episodes, args.sets))
            else:
                runs.append(run_sb3(args.steps, seed, args.eval_episodes))
    summary = summarize(runs)
    print(markdown(runs, summary))
    print(f"\ndifferences: {DIFFERENCES}")
    if args.out:
        result = {"env": ENV_ID, "steps": args.steps, "sb3_hparams": SB3_HPARAMS, "summary": summary}
        result.update(runs=runs, differences=DIFFERENCES)
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(result, indent=2))
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
