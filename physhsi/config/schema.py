"""The configuration schema: typed, frozen dataclasses with documented defaults.

`configs/*.yaml` files only override these defaults (see `physhsi.config.loader`). Defaults follow the
paper and the public AMP code (ASE hyperparameters, `shared/docs/reference/method.md` section 4).
Units: seconds, metres, kilograms, radians unless a field name says otherwise. Every field carries its
help text as metadata (`opt`), printed by `physhsi config show --help-fields`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any


def opt(default: Any, help: str) -> Any:
    """Returns a dataclass field with `default` and `help` (its documentation) as `metadata["help"]`."""
    return field(default=default, metadata={"help": help})


def _doc(cls: type) -> str:
    """Returns the first docstring line of a config section (the help text of the field holding it)."""
    return (cls.__doc__ or "").strip().splitlines()[0]


@dataclass(frozen=True)
class EnvConfig:
    """Simulation, episode and reset settings shared by every task."""

    sim_hz: int = opt(120, "physics rate; 120 Hz as ASE (1/60 s x 2 substeps)")
    control_hz: int = opt(30, "policy rate")
    physics_threads: int = opt(
        1,
        "threads stepping one vector env's physics (MuJoCo releases the GIL); 1 = the actor's own thread. "
        "Worth it where an actor has spare cores (bench/physics_threads.py); on 2 shared cores it is not",
    )
    termination_height: float = opt(0.20, "any body but feet and hands below this ends the episode")
    box_termination_height: float = opt(
        0.30, "carry: box below this (after lifting, away from target) ends the episode"
    )
    rsi_prob: float = opt(0.5, "probability of reference-state init (else default standing reset)")
    min_object_distance: float = opt(1.0, "m, nearest distance an object is placed from the humanoid")
    max_object_distance: float = opt(10.0, "m, farthest distance an object is placed from the humanoid")
    amp_history: int = opt(2, "discriminator sees this many consecutive states (2 = (s_t, s_t+1))")
    scene_pool_size: int = opt(
        4, "object instances compiled per vector env; each reset draws one and rescales it"
    )
    seed: int = opt(0, "seed of the environments' random streams")


@dataclass(frozen=True)
class TaskConfig:
    """Which interaction task is trained and how its goal reward is shaped."""

    name: str = opt("sit", "the task: sit | lie | carry | carry_weights")
    episode_seconds: float = opt(0.0, "episode length; 0 = the task's default (10 s sit/lie, 15 s carry)")
    target_speed: float = opt(1.5, "m/s, walking speed the far-reward asks for")
    progress_weight: float = opt(
        0.0,
        "weight of a linear progress term clip(d . v / v*, 0, 1) inside the sit/lie 'far' reward, which is "
        "renormalized to [0, 1] (0 = the paper's far reward); it pays in proportion to the 0-0.5 m/s a "
        "beginner shuffles at, where the paper's speed term pays almost nothing",
    )
    tracking_weight: float = opt(
        0.0,
        "weight of a DeepMimic-style tracking term added to the env reward of reference-start episodes while "
        "their clip lasts (physhsi/envs/tracking.py; 0 = the paper)",
    )
    success_threshold: float = opt(0.20, "m, sit/carry success radius (lie uses 0.30)")
    box_mass_range: tuple[float, float] = opt((2.0, 20.0), "kg, box mass range, carry_weights only")


@dataclass(frozen=True)
class MotionConfig:
    """Which motion dataset feeds reference-state init and the discriminator."""

    dataset: str = opt("builtin", "'builtin' (synthesized default clips) or a dataset YAML / clip folder")
    cache_dir: str = opt("", "where built-in clips are synthesized; '' = ~/.cache/physhsi/motions")
    locomotion_goal: str = opt(
        "ahead",
        "where an object-less (locomotion) demo or reference frame gets its placeholder object: 'ahead' of "
        "where the clip travels (a departure, see physhsi/motion/library.py), or at a 'random' bearing",
    )
    mirror: bool = opt(False, "add every clip's left/right reflection (physhsi/motion/mirror.py)")


@dataclass(frozen=True)
class SceneConfig:
    """Procedural object families and their randomization."""

    seed: int = opt(0, "seed of the procedural object instances")
    train_instances: int = opt(350, "object instances generated for training")
    test_sit_instances: int = opt(16, "held-out sit object instances for evaluation")
    test_lie_instances: int = opt(5, "held-out lie object instances for evaluation")
    object_scale: tuple[float, float] = opt((0.8, 1.2), "range of the random object scale factor")
    box_scale: tuple[float, float] = opt((0.5, 1.5), "range of the random carry-box scale factor")
    box_size: tuple[float, float, float] = opt((0.50, 0.35, 0.30), "m, default carry box size")
    objects_dir: str = opt("", "user-imported objects; '' = procedural families only")


@dataclass(frozen=True)
class PPOConfig:
    """Policy and value networks and the PPO update."""

    policy_hidden: tuple[int, ...] = opt((1024, 512), "hidden layer sizes of the policy MLP")
    value_hidden: tuple[int, ...] = opt((1024, 512), "hidden layer sizes of the value MLP")
    action_log_std: float = opt(
        -3.9,
        "exploration log-std at the start (std 0.02), rising linearly to action_log_std_final over "
        "action_std_warmup_samples trained samples; 0.02 lets the initial policy stand",
    )
    action_log_std_final: float = opt(-2.9, "exploration log-std after the warm-up (std 0.055, public AMP)")
    action_std_warmup_samples: int = opt(20_000_000, "trained samples over which the log-std rises")
    learn_action_std: bool = opt(False, "train log-std as a parameter instead (schedule ignored)")
    standing_init: bool = opt(True, "humanoid: the initial policy mean is the standing action")
    bc_starts: int = opt(
        0,
        "behaviour-cloning warm start (a departure for small budgets; 0 = off, the paper): a fresh run first "
        "fits the policy mean to this many PD-tracked mocap rollouts (physhsi/envs/imitation_data.py)",
    )
    bc_epochs: int = opt(60, "epochs of the behaviour-cloning warm start")
    learning_rate: float = opt(2e-5, "initial Adam learning rate")
    kl_target: float = opt(
        0.01,
        "KL-adaptive learning rate (rl_games style): after each epoch lr /= 1.5 when the mean approx KL > "
        "2 x kl_target, lr *= 1.5 when < kl_target / 2, within [min_learning_rate, max_learning_rate]; 0 = "
        "fixed lr",
    )
    min_learning_rate: float = opt(1e-6, "lower bound of the KL-adaptive learning rate")
    max_learning_rate: float = opt(1e-3, "upper bound of the KL-adaptive learning rate")
    is_clip: float = opt(
        1.0,
        "truncated importance weight (V-trace's rho-bar) on the advantages of samples collected by an older "
        "policy version than the one being updated",
    )
    gamma: float = opt(0.99, "discount factor")
    gae_lambda: float = opt(0.95, "GAE lambda")
    clip_ratio: float = opt(0.2, "PPO probability-ratio clip")
    horizon: int = opt(32, "steps per fragment (T)")
    minibatch_size: int = opt(16384, "samples per minibatch")
    epochs: int = opt(6, "passes over each batch")
    critic_coef: float = opt(5.0, "weight of the value loss")
    bounds_loss_coef: float = opt(10.0, "weight of the action-bounds loss")
    grad_norm: float = opt(1.0, "gradient norm clip, per network")
    batch_samples: int = opt(131072, "samples per update (4096 envs x 32 steps in the paper)")
    max_policy_lag: int = opt(
        4, "fragments collected more than this many policy versions ago (or ahead) are dropped as stale"
    )
    normalize_advantage: bool = opt(True, "normalize advantages per batch")


@dataclass(frozen=True)
class AMPConfig:
    """The scene-conditioned discriminator and the style reward."""

    disc_hidden: tuple[int, ...] = opt((1024, 512), "hidden layer sizes of the discriminator MLP")
    task_reward_weight: float = opt(0.5, "weight w_G of the goal (task) reward")
    style_reward_weight: float = opt(0.5, "weight w_S of the style reward")
    disc_reward_scale: float = opt(2.0, "scale of the discriminator's style reward")
    alive_bonus: float = opt(
        0.0,
        "added to every step's reward (0 = the paper); a departure for small sample budgets: with gamma "
        "0.99 a fall then costs about 100 x alive_bonus, so falling is never return-optimal",
    )
    disc_coef: float = opt(5.0, "weight of the discriminator loss")
    disc_logit_reg: float = opt(0.01, "weight of the discriminator logit-layer weight penalty")
    disc_grad_penalty: float = opt(5.0, "weight of the gradient penalty on demo samples")
    disc_weight_decay: float = opt(1e-4, "weight of the discriminator weight decay")
    demo_batch_size: int = opt(512, "demo pairs fetched per epoch")
    demo_buffer_size: int = opt(200_000, "FIFO pool of demo samples the discriminator draws from")
    disc_minibatch_size: int = opt(4096, "agent samples per discriminator minibatch")
    replay_size: int = opt(200_000, "replay buffer of past agent samples for the discriminator")
    replay_keep_prob: float = opt(0.01, "probability that an agent sample is kept in the replay buffer")


@dataclass(frozen=True)
class ActorsConfig:
    """Ray rollout actors."""

    num_actors: int = opt(2, "rollout actors started (the desired count; `physhsi scale` changes it)")
    max_actors: int = opt(
        64,
        "upper bound of num_actors / `physhsi scale`; also sizes the learner's gRPC stream budget (2 streams "
        "per actor), so it is the knob behind service concurrency (docs/deploy.md 'Concurrency limits')",
    )
    envs_per_actor: int = opt(16, "environments per actor")
    max_unacked_fragments: int = opt(2, "backpressure credit K: fragments an actor may have unacknowledged")
    torch_threads: int = opt(1, "torch threads per actor")
    max_restarts: int = opt(3, "Ray restarts of a failed actor (-1 = forever)")
    heartbeat_seconds: float = opt(2.0, "interval of an actor's heartbeat")
    stale_after_seconds: float = opt(10.0, "no heartbeat/fragment this long: shown as stale in status")
    expire_after_seconds: float = opt(
        0.0,
        "no heartbeat/fragment this long: the registration and its per-actor state are dropped (the "
        "actor's next heartbeat re-registers it); 0 = 6 x stale_after_seconds",
    )


@dataclass(frozen=True)
class LearnerConfig:
    """The central learner process."""

    device: str = opt("cpu", "torch device of the learner: cpu | cuda")
    run_dir: str = opt("runs/latest", "where checkpoints, the saved config and previews go")
    checkpoint_every_updates: int = opt(25, "write a checkpoint every this many updates (0 = never)")
    keep_checkpoints: int = opt(3, "newest checkpoints kept")
    seed: int = opt(0, "seed of the networks' init and of the learner's random draws")
    torch_threads: int = opt(0, "torch threads of the learner; 0 = torch default")


@dataclass(frozen=True)
class ServiceConfig:
    """Network endpoints and limits. Loopback by default; any other bind needs a token."""

    bind: str = opt("127.0.0.1", "address the gRPC and HTTP status servers bind")
    grpc_port: int = opt(50051, "gRPC port (0 = any free port)")
    status_port: int = opt(8080, "HTTP status port (0 = any free port)")
    token: str = opt("", "shared secret; may also come from $PHYSHSI_TOKEN")
    redis_url: str = opt("", "'' = embedded (weights over gRPC); 'redis://host:port/0' = cluster mode")
    max_message_bytes: int = opt(16 * 1024 * 1024, "largest gRPC message sent or received")
    max_fragments_per_second_per_actor: float = opt(50.0, "per-actor token bucket; 0 = unlimited")
    redis_prefix: str = opt("physhsi", "namespace of every Redis key of this run")
    grpc_workers: int = opt(
        16,
        "gRPC threads reserved for short calls (Register, Heartbeat, Control, GetStatus, Health.Check); long "
        "streams get their own threads on top: 2 x actors.max_actors + a few for Health.Watch",
    )
    ingest_queue_fragments: int = opt(8, "accepted-but-untrained fragments before acks are withheld")
    max_abs_obs: float = opt(
        1e4,
        "input limit of obs and timeout_obs (docs/deploy.md, 'Input limits'): a fragment with any |value| "
        "beyond its bound is rejected with INVALID_ARGUMENT naming the field",
    )
    max_abs_amp_obs: float = opt(1e4, "input limit of amp_obs")
    max_abs_action: float = opt(1e2, "input limit of actions (normalized action units)")
    max_abs_logp: float = opt(1e6, "input limit of logp (nats)")
    max_abs_reward: float = opt(1e3, "input limit of task_rewards per step")
    max_abs_episode_return: float = opt(1e6, "input limit of episode_stats.returns")
    seq_window: int = opt(
        4096, "a fragment's seq may lead the newest seen seq of its incarnation by this much"
    )
    max_registered_actors: int = opt(1024, "Register of a new id beyond this many gets RESOURCE_EXHAUSTED")
    status_max_connections: int = opt(32, "HTTP status server: open connections at once; more get a 503")


@dataclass(frozen=True)
class Config:
    """The whole resolved configuration of one run."""

    name: str = opt("default", "name of the configuration (configs/NAME.yaml)")
    env: EnvConfig = field(default_factory=EnvConfig, metadata={"help": _doc(EnvConfig)})
    task: TaskConfig = field(default_factory=TaskConfig, metadata={"help": _doc(TaskConfig)})
    motion: MotionConfig = field(default_factory=MotionConfig, metadata={"help": _doc(MotionConfig)})
    scene: SceneConfig = field(default_factory=SceneConfig, metadata={"help": _doc(SceneConfig)})
    ppo: PPOConfig = field(default_factory=PPOConfig, metadata={"help": _doc(PPOConfig)})
    amp: AMPConfig = field(default_factory=AMPConfig, metadata={"help": _doc(AMPConfig)})
    actors: ActorsConfig = field(default_factory=ActorsConfig, metadata={"help": _doc(ActorsConfig)})
    learner: LearnerConfig = field(default_factory=LearnerConfig, metadata={"help": _doc(LearnerConfig)})
    service: ServiceConfig = field(default_factory=ServiceConfig, metadata={"help": _doc(ServiceConfig)})

    @property
    def substeps(self) -> int:
        """Physics steps per control step (sim_hz / control_hz)."""
        return self.env.sim_hz // self.env.control_hz

    @property
    def action_std(self) -> float:
        """Initial Gaussian action std in normalized action units."""
        return math.exp(self.ppo.action_log_std)
