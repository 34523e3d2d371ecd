"""The configuration schema: typed, frozen dataclasses with documented defaults.

`configs/*.yaml` files only override these defaults (see `physhsi.config.loader`). Defaults follow the
paper and the public AMP code (ASE hyperparameters, `shared/docs/reference/method.md` section 4).
Units: seconds, metres, kilograms, radians unless a field name says otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class EnvConfig:
    """Simulation, episode and reset settings shared by every task."""

    sim_hz: int = 120  # physics rate; 120 Hz as ASE (1/60 s x 2 substeps)
    control_hz: int = 30  # policy rate
    num_envs: int = 16  # environments stepped by one vector env (one actor)
    # Threads stepping one vector env's physics (MuJoCo releases the GIL); 1 = the actor's own thread.
    # Worth it where an actor has spare cores (bench/physics_threads.py); on 2 shared cores it is not.
    physics_threads: int = 1
    termination_height: float = 0.20  # any body but feet and hands below this ends the episode
    box_termination_height: float = 0.30  # carry: box below this (after lifting, away from target) ends it
    rsi_prob: float = 0.5  # probability of reference-state init (else default standing reset)
    min_object_distance: float = 1.0
    max_object_distance: float = 10.0
    amp_history: int = 2  # discriminator sees this many consecutive states (2 = (s_t, s_t+1))
    scene_pool_size: int = 4  # object instances compiled per vector env; each reset draws one and rescales it
    seed: int = 0


@dataclass(frozen=True)
class TaskConfig:
    """Which interaction task is trained and how its goal reward is shaped."""

    name: str = "sit"  # sit | lie | carry | carry_weights
    episode_seconds: float = 0.0  # 0 = the task's default (10 s sit/lie, 15 s carry)
    target_speed: float = 1.5  # m/s, walking speed the far-reward asks for
    # Weight of a linear progress term clip(d . v / v*, 0, 1) inside the sit/lie "far" reward, which is
    # renormalized to [0, 1] (0 = the paper's far reward). The paper's speed term exp(-2 (v* - d . v)^2)
    # pays almost nothing (0.01-0.14) for the 0-0.5 m/s a beginner shuffles at; the linear term pays in
    # proportion, so the first slow steps towards the object are already rewarded.
    progress_weight: float = 0.0
    # Weight of a DeepMimic-style tracking term added to the env reward of reference-start episodes while
    # their clip lasts (physhsi/envs/tracking.py; 0 = the paper). It tells a beginner how the clip goes on
    # from its start, where the discriminator (perfect on this budget) only says "not a demo".
    tracking_weight: float = 0.0
    success_threshold: float = 0.20  # m, sit/carry success radius (lie uses 0.30)
    box_mass_range: tuple[float, float] = (2.0, 20.0)  # kg, carry_weights only


@dataclass(frozen=True)
class MotionConfig:
    """Which motion dataset feeds reference-state init and the discriminator."""

    dataset: str = "builtin"  # 'builtin' (synthesized default clips) or a dataset YAML / clip folder
    cache_dir: str = ""  # where built-in clips are synthesized; '' = ~/.cache/physhsi/motions
    # Where an object-less (locomotion) demo or reference frame gets its placeholder object: 'ahead' of
    # where the clip travels, so demos show walking towards the object (a departure, see
    # physhsi/motion/library.py), or at a uniformly 'random' bearing.
    locomotion_goal: str = "ahead"
    mirror: bool = False  # add every clip's left/right reflection (physhsi/motion/mirror.py)


@dataclass(frozen=True)
class SceneConfig:
    """Procedural object families and their randomization."""

    seed: int = 0
    train_instances: int = 350
    test_sit_instances: int = 16
    test_lie_instances: int = 5
    object_scale: tuple[float, float] = (0.8, 1.2)
    box_scale: tuple[float, float] = (0.5, 1.5)
    box_size: tuple[float, float, float] = (0.50, 0.35, 0.30)  # m, default carry box
    objects_dir: str = ""  # user-imported objects; '' = procedural families only


@dataclass(frozen=True)
class PPOConfig:
    """Policy and value networks and the PPO update."""

    policy_hidden: tuple[int, ...] = (1024, 512)
    value_hidden: tuple[int, ...] = (1024, 512)
    # Exploration noise: log-std at the start (std 0.02) rising linearly to `action_log_std_final` (std
    # 0.055, the public AMP code's fixed value) over `action_std_warmup_samples` trained samples. A fixed
    # 0.055 topples even the exact standing action within 1-2 s; 0.02 lets the initial policy stand.
    action_log_std: float = -3.9
    action_log_std_final: float = -2.9
    action_std_warmup_samples: int = 20_000_000
    learn_action_std: bool = False  # train log-std as a parameter instead (schedule ignored)
    standing_init: bool = True  # humanoid: the initial policy mean is the standing action
    # Behaviour-cloning warm start (a departure for small budgets; 0 = off, the paper): a fresh run first
    # fits the policy mean to `bc_starts` PD-tracked mocap rollouts (next pose as the action label,
    # physhsi/envs/imitation_data.py) for `bc_epochs` epochs, so PPO starts from a gait, not a stance.
    bc_starts: int = 0
    bc_epochs: int = 60
    learning_rate: float = 2e-5
    # KL-adaptive learning rate (rl_games style): after each epoch, lr /= 1.5 when the epoch's mean
    # approx KL > 2 * kl_target, lr *= 1.5 when < kl_target / 2, within [min_lr, max_lr]. 0 = fixed lr.
    kl_target: float = 0.01
    min_learning_rate: float = 1e-6
    max_learning_rate: float = 1e-3
    # Truncated importance weight (V-trace's rho-bar) on the advantages of samples collected by an older
    # policy version than the one being updated; the PPO ratio is taken against log-probs recomputed at
    # the learner under the update's normalizer, so it is exactly 1 at the first minibatch.
    is_clip: float = 1.0
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_ratio: float = 0.2
    horizon: int = 32  # steps per fragment (T)
    minibatch_size: int = 16384
    epochs: int = 6
    critic_coef: float = 5.0
    bounds_loss_coef: float = 10.0
    grad_norm: float = 1.0
    batch_samples: int = 131072  # samples per update (4096 envs x 32 steps in the paper)
    max_policy_lag: int = 4  # fragments from older policy versions are dropped
    normalize_advantage: bool = True


@dataclass(frozen=True)
class AMPConfig:
    """The scene-conditioned discriminator and the style reward."""

    disc_hidden: tuple[int, ...] = (1024, 512)
    task_reward_weight: float = 0.5
    style_reward_weight: float = 0.5
    disc_reward_scale: float = 2.0
    # Added to every step's reward (0 = the paper). A departure for small sample budgets: with gamma 0.99
    # a fall then costs about 100 x alive_bonus, so falling is never return-optimal (issue 12 measured
    # lean-and-fall out-earning standing under the style reward alone).
    alive_bonus: float = 0.0
    disc_coef: float = 5.0
    disc_logit_reg: float = 0.01
    disc_grad_penalty: float = 5.0
    disc_weight_decay: float = 1e-4
    demo_batch_size: int = 512  # demo pairs fetched per epoch
    demo_buffer_size: int = 200_000  # FIFO pool of demo samples the discriminator draws from
    disc_minibatch_size: int = 4096
    replay_size: int = 200_000
    replay_keep_prob: float = 0.01


@dataclass(frozen=True)
class ActorsConfig:
    """Ray rollout actors."""

    num_actors: int = 2
    # Upper bound of num_actors / `physhsi scale`; also sizes the learner's gRPC stream budget (2 streams
    # per actor), so it is the knob behind service concurrency (docs/deploy.md "Concurrency limits").
    max_actors: int = 64
    envs_per_actor: int = 16
    max_unacked_fragments: int = 2  # backpressure credit K
    send_queue_size: int = 4
    torch_threads: int = 1
    max_restarts: int = 3
    heartbeat_seconds: float = 2.0
    stale_after_seconds: float = 10.0  # no heartbeat/fragment this long: shown as stale in status
    # No heartbeat/fragment this long: the registration and its per-actor state are dropped (the actor's
    # next heartbeat re-registers it). 0 = 6 x stale_after_seconds.
    expire_after_seconds: float = 0.0


@dataclass(frozen=True)
class LearnerConfig:
    """The central learner process."""

    device: str = "cpu"  # cpu | cuda
    run_dir: str = "runs/latest"
    checkpoint_every_updates: int = 25
    keep_checkpoints: int = 3
    seed: int = 0
    torch_threads: int = 0  # 0 = torch default


@dataclass(frozen=True)
class ServiceConfig:
    """Network endpoints and limits. Loopback by default; any other bind needs a token."""

    bind: str = "127.0.0.1"
    grpc_port: int = 50051
    status_port: int = 8080
    token: str = ""  # shared secret; may also come from $PHYSHSI_TOKEN
    redis_url: str = ""  # '' = embedded (weights over gRPC); 'redis://host:port/0' = cluster mode
    max_message_bytes: int = 16 * 1024 * 1024
    max_fragments_per_second_per_actor: float = 50.0  # per-actor token bucket; 0 = unlimited
    redis_prefix: str = "physhsi"  # namespace of every Redis key of this run
    # gRPC threads reserved for short calls (Register, Heartbeat, Control, GetStatus, Health.Check). Long
    # streams get their own threads on top: 2 x actors.max_actors + a few for Health.Watch.
    grpc_workers: int = 16
    ingest_queue_fragments: int = 8  # accepted-but-untrained fragments before acks are withheld
    obs_dim: int = 0  # 0 = from physhsi.envs; set when serving without the env package
    amp_dim: int = 0  # 0 = from physhsi.envs
    # Input limits (docs/deploy.md, "Input limits"): a fragment with any |value| beyond its bound is
    # rejected with INVALID_ARGUMENT naming the field. Finite is not enough: 3e38 wrecks the normalizers.
    max_abs_obs: float = 1e4  # obs, timeout_obs
    max_abs_amp_obs: float = 1e4
    max_abs_action: float = 1e2  # normalized action units
    max_abs_logp: float = 1e6  # nats
    max_abs_reward: float = 1e3  # task_rewards per step
    max_abs_episode_return: float = 1e6  # episode_stats.returns
    seq_window: int = 4096  # a fragment's seq may lead the newest seen seq of its incarnation by this much
    max_registered_actors: int = 1024  # Register of a new id beyond this many gets RESOURCE_EXHAUSTED
    status_max_connections: int = 32  # HTTP status server: open connections at once; more get a 503


@dataclass(frozen=True)
class Config:
    """The whole resolved configuration of one run."""

    name: str = "default"
    env: EnvConfig = field(default_factory=EnvConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    amp: AMPConfig = field(default_factory=AMPConfig)
    actors: ActorsConfig = field(default_factory=ActorsConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    service: ServiceConfig = field(default_factory=ServiceConfig)

    @property
    def substeps(self) -> int:
        """Physics steps per control step (sim_hz / control_hz)."""
        return self.env.sim_hz // self.env.control_hz

    @property
    def action_std(self) -> float:
        """Initial Gaussian action std in normalized action units."""
        return math.exp(self.ppo.action_log_std)
