"""The paper's evaluation protocol (section 7.1) as a plain loop over a `VecEnv` and a policy (no Ray).

Protocol: default reset only (standing, random yaw, object 1-10 m away; no reference-state init), the
held-out test objects (16 sit, 5 lie; `--objects train|DIR` for others) scaled 0.8-1.2 per trial, the
50 x 35 x 30 cm carry box scaled 0.5-1.5 (carry_weights: scale 1, random mass), a 20 s limit and no
interaction early termination. A trial ends at the first success (its time and precision are final
then) or at a failure termination (fall, dropped or kicked box: a failed trial unless it had already
succeeded). Success and precision come from `physhsi.evaluation.metrics`.

Reproducibility: trial `t` re-seeds its env with `trial_seed(seed, t)` before its reset, so the object,
scale, placement and perturbation schedule of a trial don't depend on how trials are batched or split
over workers. Actions are the policy mean (deterministic) by default, as the public AMP code evaluates.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from physhsi import features
from physhsi.config import Config
from physhsi.envs import objects as env_objects
from physhsi.envs.perturb import PerturbConfig
from physhsi.envs.raw_batch import RawBatch
from physhsi.envs.scene_model import SceneTemplate, build_templates
from physhsi.envs.tasks import TaskSpec, get_task
from physhsi.envs.vec_env import VecEnv
from physhsi.errors import ConfigError, DataError
from physhsi.evaluation import metrics
from physhsi.humanoid import constants
from physhsi.models import InferencePolicy, PolicyState
from physhsi.scene import families
from physhsi.scene.objects import SceneObject
from physhsi.seeding import derive_seed

Policy = Callable[[np.ndarray], np.ndarray]  # obs [M, Do] float32 -> actions [M, 28] in [-1, 1]
PERTURB_KINDS = ("none", "projectiles", "object_moved")
PAPER_PROJECTILES = 20  # Table 2: 20 projectiles of 1.2 kg at random times of the trial
PAPER_PROJECTILE_MASS = 1.2
PAPER_MIN_DISTANCE, PAPER_MAX_DISTANCE = 1.0, 10.0  # m, character to object at the start of a trial
PAPER_OBJECT_SCALE = (0.8, 1.2)
PAPER_BOX_SCALE = (0.5, 1.5)
PAPER_BOX = (0.50, 0.35, 0.30)  # m


@dataclass(frozen=True)
class EvalSpec:
    """What one evaluation runs: task, object set ('test' | 'train' | folder), perturbation, trials."""

    task: str
    objects: str = "test"
    perturb: str = "none"
    trials: int = 4096
    seconds: float = metrics.TIME_LIMIT_S
    seed: int = 0
    batch_size: int = 64  # trials stepped together in one VecEnv
    deterministic: bool = True

    def __post_init__(self) -> None:
        get_task(self.task)  # ConfigError listing the valid tasks
        if self.perturb not in PERTURB_KINDS:
            raise ConfigError(f"eval perturb: expected one of {PERTURB_KINDS}, got {self.perturb!r}")
        if self.trials < 1 or self.batch_size < 1 or not self.seconds > 0:
            raise ConfigError("eval: --trials and --batch-size must be >= 1 and --seconds > 0")


def trial_seed(seed: int, trial: int) -> int:
    """Returns the seed of trial `trial`'s env stream (object, scale, placement, perturbations)."""
    return derive_seed(seed, "eval-trial", trial)


def perturb_config(kind: str) -> PerturbConfig:
    """Returns the PerturbConfig of `kind`: 'none', 'projectiles' (paper Table 2) or 'object_moved'."""
    if kind == "none":
        return PerturbConfig()
    if kind == "projectiles":
        return PerturbConfig(num_projectiles=PAPER_PROJECTILES, projectile_mass=PAPER_PROJECTILE_MASS)
    if kind == "object_moved":
        return PerturbConfig(move_object_prob=1.0)  # every trial: the object jumps once, mid-episode
    raise ConfigError(f"eval perturb: expected one of {PERTURB_KINDS}, got {kind!r}")


def eval_config(cfg: Config, task: str, seconds: float = metrics.TIME_LIMIT_S) -> Config:
    """Returns `cfg` set up for the paper's protocol (section 7.1) whatever the training config said:
    task `task`, episodes `seconds` long, no reference-state init, the character 1-10 m from the object,
    objects scaled 0.8-1.2, the 50 x 35 x 30 cm box scaled 0.5-1.5."""
    return replace(
        cfg,
        env=replace(
            cfg.env,
            rsi_prob=0.0,
            min_object_distance=PAPER_MIN_DISTANCE,
            max_object_distance=PAPER_MAX_DISTANCE,
        ),
        task=replace(cfg.task, name=task, episode_seconds=float(seconds)),
        scene=replace(
            cfg.scene, object_scale=PAPER_OBJECT_SCALE, box_scale=PAPER_BOX_SCALE, box_size=PAPER_BOX
        ),
    )


def _check_targets(task: TaskSpec, objs: Sequence[SceneObject], where: str) -> None:
    for obj in objs:
        for name in obj.targets.missing(task.objects):
            raise DataError(f"{where}: object {obj.name!r} has no field 'targets.{name}' ({task.name})")


def eval_objects(task: TaskSpec, cfg: Config, objects: str) -> list[SceneObject]:
    """Returns the scale-1 objects of an evaluation: 'test' (held-out set), 'train' or an import folder.

    Carry tasks use the default box for 'test' and 'train' (the paper evaluates the demonstrated box).
    'train' draws as many training instances as the test set has, so the two are compared like for like.
    """
    if task.free_object and objects in ("test", "train"):
        return [families.make_box(cfg.scene.box_size)]
    if objects == "test":
        objs = families.test_objects(task.objects, cfg.scene)
    elif objects == "train":
        n = cfg.scene.test_lie_instances if task.objects == "lie" else cfg.scene.test_sit_instances
        objs = env_objects.object_pool(
            task.objects, replace(cfg, env=replace(cfg.env, scene_pool_size=n)), cfg.scene.seed
        )
    else:
        folder = Path(objects)
        if not folder.is_dir():
            raise DataError(f"{folder}: --objects must be 'test', 'train' or an objects folder")
        objs = families.user_objects(task.objects, replace(cfg.scene, objects_dir=str(folder)))
        if not objs:
            cats = sorted({families.FAMILIES[f].category for f in families.TASK_FAMILIES[task.objects]})
            raise DataError(f"{folder}: no imported objects of category {'/'.join(cats)} for {task.name}")
    if not objs:
        raise ConfigError(f"scene: the {objects!r} object set of task {task.name!r} is empty")
    _check_targets(task, objs, objects)
    return objs


def eval_templates(task: TaskSpec, cfg: Config, objects: str, perturb: PerturbConfig) -> list[SceneTemplate]:
    """Returns the compiled scene templates (humanoid + object [+ projectiles]) of an evaluation."""
    return build_templates(
        eval_objects(task, cfg, objects),
        free_object=task.free_object,
        num_projectiles=perturb.num_projectiles,
        projectile_mass=perturb.projectile_mass,
        timestep=1.0 / cfg.env.sim_hz,
    )


def success_and_precision(task: TaskSpec, raw: RawBatch) -> tuple[np.ndarray, np.ndarray]:
    """Returns (success [M] bool, precision [M] m) of the current state by the paper's definitions.

    sit: pelvis (hip) vs sit target; lie: pelvis and head vs hip and head targets; carry: box centre vs
    box target. World frame, metres.
    """
    if task.objects == "sit":
        return metrics.sit_success(raw.root_pos, raw.targets[:, 0])
    if task.objects == "lie":
        return metrics.lie_success(
            raw.root_pos, raw.body_pos[:, constants.HEAD_ID], raw.targets[:, 0], raw.targets[:, 1]
        )
    return metrics.carry_success(raw.box_center(), raw.targets[:, 0])


def policy_fn(state: PolicyState, deterministic: bool = True, seed: int = 0) -> Policy:
    """Returns a Policy from a snapshot: the Gaussian mean, or mean + noise (numpy stream `seed`)."""
    net = InferencePolicy.from_state(state)
    rng = np.random.default_rng(seed)
    return lambda obs: net.act(obs, deterministic=deterministic, rng=rng)[0]


def reset_trials(env: VecEnv, trial_ids: Sequence[int], seed: int) -> np.ndarray:
    """Seeds env i for trial `trial_ids[i]` and resets it without RSI; returns the obs [M, Do] float32."""
    if len(trial_ids) != env.num_envs:
        raise ValueError(f"trial_ids: expected {env.num_envs} ids, got {len(trial_ids)}")
    for i, t in enumerate(trial_ids):
        env.seed_env(i, trial_seed(seed, int(t)))
    return env.reset(use_rsi=False)


def run_batch(env: VecEnv, policy: Policy, trial_ids: Sequence[int], seed: int) -> list[metrics.TrialResult]:
    """Runs one trial per env of `env` (built with auto_reset=False); returns one TrialResult each.

    Stops early once every trial has succeeded or failed; time is (first success step) x control dt.
    """
    obs = reset_trials(env, trial_ids, seed)
    start = success_and_precision(env.task, env.raw)[1]
    closest = start.copy()
    tracker = metrics.FirstSuccessTracker(env.num_envs)
    open_ = np.ones(env.num_envs, bool)
    limit = env.cores[0].max_steps
    fell_at = np.full(env.num_envs, np.nan)
    for step in range(1, limit + 1):
        result = env.step(policy(obs))
        success, precision = success_and_precision(env.task, env.raw)
        tracker.update(success & open_, precision, step * env.dt)
        closest = np.where(open_, np.minimum(closest, precision), closest)
        fell_at[open_ & result.terminated & np.isnan(tracker.time_s)] = step * env.dt
        open_ &= ~result.terminated & np.isnan(tracker.time_s)
        if not open_.any():
            break
        obs = result.obs
    fell = ~np.isnan(fell_at)
    survival = np.where(fell, fell_at, limit * env.dt)
    return [
        replace(r, fell=bool(f), survival_s=float(s), start_distance_m=float(d0), closest_distance_m=float(d))
        for r, f, s, d0, d in zip(tracker.results(), fell, survival, start, closest, strict=True)
    ]


def run_trials(
    spec: EvalSpec, cfg: Config, policy: Policy, trial_ids: Sequence[int], templates: list[SceneTemplate]
) -> list[metrics.TrialResult]:
    """Runs `trial_ids` in VecEnv batches of `spec.batch_size` sharing `templates`; results in order."""
    ecfg = eval_config(cfg, spec.task, spec.seconds)
    task, pert = get_task(spec.task), perturb_config(spec.perturb)
    results: list[metrics.TrialResult] = []
    env: VecEnv | None = None
    for start in range(0, len(trial_ids), spec.batch_size):
        ids = list(trial_ids[start : start + spec.batch_size])
        if env is None or env.num_envs != len(ids):  # the last, smaller batch gets its own env
            env = VecEnv(
                task, ecfg, len(ids), seed=spec.seed, perturb=pert, templates=templates, auto_reset=False
            )
        results.extend(run_batch(env, policy, ids, spec.seed))
    return results


def evaluate(
    spec: EvalSpec, cfg: Config, state: PolicyState, trial_ids: Sequence[int] | None = None
) -> list[metrics.TrialResult]:
    """Returns the TrialResults of `trial_ids` (default: all `spec.trials`) in this process.

    Raises DataError when the policy's observation size doesn't match the task's.
    """
    ids = list(range(spec.trials)) if trial_ids is None else list(trial_ids)
    task = get_task(spec.task)
    ecfg = eval_config(cfg, spec.task, spec.seconds)
    obs_dim = features.STATE_DIM + task.goal_dim
    policy_obs = InferencePolicy.from_state(state).obs_dim
    if policy_obs != obs_dim:
        raise DataError(
            f"checkpoint policy expects {policy_obs}-D observations but task {spec.task!r} has {obs_dim}"
        )
    templates = eval_templates(task, ecfg, spec.objects, perturb_config(spec.perturb))
    noise_seed = derive_seed(spec.seed, "eval-policy-noise", ids[0] if ids else 0)
    return run_trials(spec, ecfg, policy_fn(state, spec.deterministic, noise_seed), ids, templates)
