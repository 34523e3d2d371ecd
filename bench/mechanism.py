"""Mechanism checks before any tuning (issue 12): can the initial policy stand, are reference starts
physical, can the discriminator tell PD-tracked demos from demos, is the PPO ratio 1 at an update's start.

Usage: .venv/bin/python bench/mechanism.py [--task sit] [--config configs/sit_cpu.yaml] [--envs 32]
Prints one markdown table per check and writes them as JSON (`--out`).

- stand: control steps survived (of a 10 s episode) from the default standing reset, deterministic and
  with Gaussian noise of several stds around the mean, for: zero action, the standing action, and the
  freshly initialised learner policy.
- rsi: over N reference starts, the fraction rejected (penetrating even when lifted), the deepest
  character-object penetration after re-seating, and the root speed after 0.5 s of holding the pose.
- separability: a discriminator-sized MLP trained to tell demo transitions from transitions of a PD
  controller tracking the same clips (the best any policy can do) reports held-out accuracy. Near 0.5
  means the features carry nothing a policy cannot match; near 1.0 means a feature bug.
- ppo: one learner update on on-policy fragments: the clip fraction of the first minibatch (0 when the
  old log-probs are consistent) and the update's approx KL / learning rate.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco
import numpy as np
import torch

from physhsi import features
from physhsi.config import Config, load_config
from physhsi.envs import demo_sampler, make_vec_env, rsi_sampler
from physhsi.envs.imitation_data import pose_action
from physhsi.envs.motion_hooks import reference_state, task_motion_library
from physhsi.humanoid import constants


def _with(cfg: Config, section: str, **kw: object) -> Config:
    return dataclasses.replace(cfg, **{section: dataclasses.replace(getattr(cfg, section), **kw)})


def survival(cfg: Config, task: str, envs: int, policy: object, std: float, seed: int) -> list[int]:
    """Returns control steps survived per env from default resets; `policy(obs) -> mean actions [M, 28]`."""
    venv = make_vec_env(task, cfg, envs, seed=seed, auto_reset=False)
    obs = venv.reset(use_rsi=False)
    rng = np.random.default_rng(seed)
    alive = np.ones(envs, bool)
    steps = np.zeros(envs, int)
    for _ in range(venv.cores[0].max_steps):
        mean = policy(obs)  # type: ignore[operator]
        act = mean + std * rng.standard_normal(mean.shape)
        out = venv.step(act.astype(np.float32))
        obs = out.obs
        steps += alive
        alive &= ~out.terminated
        if not alive.any():
            break
    return steps.tolist()


def fresh_policy(cfg: Config, obs_dim: int, amp_dim: int) -> object:
    """Returns `obs -> mean action` of a freshly initialised learner policy (numpy in and out)."""
    from learner.learner import Learner

    learner = Learner(cfg, obs_dim, amp_dim, lambda n, r: np.zeros((n, amp_dim), np.float32))
    net = learner.nets.policy

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return net(torch.as_tensor(obs, dtype=torch.float32)).numpy()

    return act


def check_stand(cfg: Config, task: str, envs: int) -> dict[str, dict[str, float]]:
    """Returns {policy name: {std: mean steps survived}}, plus min/max, for the stand check."""
    venv = make_vec_env(task, cfg, 1, seed=0)
    stand = constants.standing_action()
    policies = {
        "zero action": lambda o: np.zeros((len(o), constants.NUM_DOFS)),
        "standing action": lambda o: np.tile(stand, (len(o), 1)),
        "initial policy": fresh_policy(cfg, venv.obs_dim, venv.amp_dim),
    }
    out: dict[str, dict[str, float]] = {}
    for name, pol in policies.items():
        for std in (0.0, 0.02, 0.055):
            s = survival(cfg, task, envs, pol, std, seed=1)
            out.setdefault(name, {})[f"std {std}"] = float(np.mean(s))
            out[name][f"std {std} min"] = float(np.min(s))
    return out


def check_rsi(cfg: Config, task: str, n: int, reseat: bool = True) -> dict[str, float]:
    """Returns, over `n` reference starts that carry an object anchor (seated / lying frames), the
    rejection rate, the deepest character-object penetration and the root speed after 0.5 s of holding
    the reference pose; `reseat=False` places the env's object at the clip's pose unchanged (the old way)."""
    cfg = _with(cfg, "env", rsi_prob=1.0)
    sampler = rsi_sampler(cfg)
    assert sampler is not None
    rng = np.random.default_rng(11)
    refs = [r for r in (sampler(rng) for _ in range(20 * n)) if r.anchor is not None][:n]
    venv = make_vec_env(task, cfg, 1, seed=3, auto_reset=False)
    core = venv.cores[0]
    pen, speed, rejected = [], [], 0
    for ref in refs:
        core.sampler = lambda _r, ref=ref: ref if reseat else dataclasses.replace(ref, anchor=None)
        before = core.rejected_starts
        core.reset(use_rsi=True)
        rejected += core.rejected_starts - before
        pen.append(core.object_penetration())
        core.data.ctrl[:] = core.data.qpos[
            constants.DOF_QPOS
        ]  # hold the reference pose with the PD controller
        mujoco.mj_step(core.model, core.data, nstep=15 * core.substeps)  # 0.5 s
        speed.append(float(np.linalg.norm(core.data.qvel[0:3])))
    return {
        "anchored_starts": float(len(refs)),
        "rejected_fraction": rejected / max(1, len(refs)),
        "max_penetration_m": float(np.max(pen)),
        "p90_penetration_m": float(np.quantile(pen, 0.9)),
        "median_root_speed_after_hold": float(np.median(speed)),
        "p90_root_speed_after_hold": float(np.quantile(speed, 0.9)),
    }


def pd_tracked_transitions(cfg: Config, task: str, n_starts: int, steps: int) -> np.ndarray:
    """Returns agent AMP observations [N, Da] of a PD controller tracking clip frames from RSI starts
    (reference states and object placements exactly as the env's RSI draws them)."""
    library = task_motion_library(cfg)
    fr = library.frames()
    rng = np.random.default_rng(5)
    cfg = _with(cfg, "env", rsi_prob=1.0)
    venv = make_vec_env(task, cfg, 1, seed=5, auto_reset=False)
    core = venv.cores[0]
    rows: list[np.ndarray] = []
    for _ in range(n_starts):
        ref = reference_state(library, rng, cfg)
        g = ref.frame
        end = int(fr["last"][g]) + 1
        core.sampler = lambda _r, ref=ref: ref
        venv.reset_env(0, use_rsi=True)
        for k in range(1, min(steps, end - g)):
            out = venv.step(pose_action(fr["dof_pos"][min(g + k + LOOKAHEAD, end - 1)])[None])
            rows.append(out.amp_obs[0])
            if out.terminated[0]:
                break
    return np.asarray(rows, np.float32)


def separability(demo: np.ndarray, agent: np.ndarray, hidden: tuple[int, ...], epochs: int = 300) -> float:
    """Returns the held-out accuracy of an MLP telling demo [N, D] from agent [M, D] rows (balanced)."""
    from physhsi.models import RunningNorm, mlp

    n = min(len(demo), len(agent))
    x = np.concatenate([demo[:n], agent[:n]])
    y = np.concatenate([np.ones(n), np.zeros(n)]).astype(np.float32)
    perm = np.random.default_rng(0).permutation(2 * n)
    x, y = x[perm], y[perm]
    split = int(0.7 * len(x))
    torch.manual_seed(0)
    norm, net = RunningNorm(x.shape[1]), mlp(x.shape[1], hidden, 1)
    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    norm.update(xt[:split])
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    for _ in range(epochs):
        loss = torch.nn.functional.binary_cross_entropy_with_logits(
            net(norm.normalize(xt[:split])).squeeze(-1), yt[:split]
        )
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        pred = net(norm.normalize(xt[split:])).squeeze(-1) > 0
    return float((pred.float() == yt[split:]).float().mean())


def check_separability(cfg: Config, task: str) -> dict[str, float]:
    """Returns held-out demo-vs-PD-tracking accuracy with all features and without object features."""
    agent = pd_tracked_transitions(cfg, task, n_starts=120, steps=40)
    demo = demo_sampler(cfg)(len(agent), np.random.default_rng(1))
    h = max(1, cfg.env.amp_history)
    human = np.concatenate(
        [np.arange(k * features.STATE_DIM, k * features.STATE_DIM + features.HUMANOID_DIM) for k in range(h)]
    )
    hidden = tuple(cfg.amp.disc_hidden)
    out = {
        "transitions": float(len(agent)),
        "accuracy_all_features": separability(demo, agent, hidden),
        "accuracy_humanoid_only": separability(demo[:, human], agent[:, human], hidden),
    }
    for name in GROUPS:
        sl = getattr(features, name)
        cols = np.concatenate(
            [np.arange(k * features.STATE_DIM + sl.start, k * features.STATE_DIM + sl.stop) for k in range(h)]
        )
        out[f"accuracy_{name.lower()}"] = separability(demo[:, cols], agent[:, cols], hidden)
    return out


LOOKAHEAD = int(os.environ.get("PHYSHSI_PD_LOOKAHEAD", "1"))  # PD targets lead the pose: frames ahead

# Feature groups whose separability is reported on their own (features.py slice names).
GROUPS = (
    "ROOT_HEIGHT",
    "ROOT_ROT",
    "ROOT_LINVEL",
    "ROOT_ANGVEL",
    "JOINT_ROT",
    "DOF_VEL",
    "KEY_POS",
    "OBJ_POS",
    "OBJ_ROT",
)


def check_style(checkpoint: str, envs: int = 16) -> dict[str, dict[str, float]]:
    """Returns, for a full learner checkpoint's deterministic policy and for the standing action, the
    steps survived from default starts and the style reward per step its discriminator gives, plus the
    discounted return (gamma of the checkpoint's config) of that reward over the survived steps."""
    from learner.checkpoint import load_learner
    from physhsi.models import InferencePolicy
    from physhsi.run.checkpoint_file import checkpoint_config, read_checkpoint

    cfg = checkpoint_config(read_checkpoint(checkpoint), checkpoint)
    learner = load_learner(checkpoint, demo_sampler(cfg))
    policy = InferencePolicy.from_state(learner.policy_state())
    stand = constants.standing_action().astype(np.float32)
    controllers = {
        "trained policy": lambda o: policy.act(o, deterministic=True)[0],
        "standing action": lambda o: np.tile(stand, (len(o), 1)),
    }
    out: dict[str, dict[str, float]] = {}
    for name, act in controllers.items():
        venv = make_vec_env(cfg.task.name, cfg, envs, seed=7, auto_reset=False)
        obs, alive, rewards = venv.reset(use_rsi=False), np.ones(envs, bool), []
        steps = np.zeros(envs)
        for _ in range(venv.cores[0].max_steps):
            step = venv.step(act(obs))
            rewards.append(np.where(alive, learner.style_reward(step.amp_obs), 0.0))
            steps += alive
            alive &= ~step.terminated
            obs = step.obs
        r = np.array(rewards)  # [T, M], 0 after a fall
        disc = cfg.ppo.gamma ** np.arange(len(r))[:, None]
        out[name] = {
            "steps_survived": float(steps.mean()),
            "style_reward_per_step": float(r.sum() / steps.sum()),
            "discounted_style_return": float((disc * r).sum(0).mean()),
        }
    return out


def main() -> None:
    """Runs the checks named by --checks and prints/writes their results."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/sit_cpu.yaml")
    ap.add_argument("--task", default="sit")
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--checks", default="stand,rsi,separability")
    ap.add_argument("--out", default="")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--quick", action="store_true", help="fewer envs and starts (make bench)")
    ap.add_argument("--checkpoint", default="", help="full learner checkpoint for the 'style' check")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = load_config(args.config, args.set)
    results: dict[str, object] = {}
    checks = args.checks.split(",")
    if "stand" in checks:
        results["stand"] = check_stand(cfg, args.task, 4 if args.quick else args.envs)
    if "rsi" in checks:
        results["rsi_reseated"] = check_rsi(cfg, args.task, 12 if args.quick else 60)
        results["rsi_clip_pose"] = check_rsi(cfg, args.task, 12 if args.quick else 60, reseat=False)
    if "separability" in checks:
        results["separability"] = check_separability(cfg, args.task)
    if "style" in checks:
        results["style"] = check_style(args.checkpoint)
    print(json.dumps(results, indent=1))
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(results, fh, indent=1)


if __name__ == "__main__":
    main()
