"""`physhsi view`'s simulation side: one evaluation episode at a time, driven by a policy, steered by keys.

The window itself is MuJoCo's native viewer (`mujoco.viewer.launch_passive`, see launch/cli/view_cmd.py);
this module holds everything that does not need a display, so it is tested headless. Keys arrive on the
viewer's UI thread and are queued; the stepping thread applies them under the viewer lock.

Episodes follow the evaluation protocol (default reset, `--objects test|train|DIR`); episode k of an
object re-seeds its env with evaluation trial k's seed, so `physhsi view` shows the trials `physhsi eval`
scores. One object at a time: each object has its own compiled scene (MjModel), so switching objects
means a new model, which the viewer window has to be reopened for.
"""

from __future__ import annotations

import queue
from dataclasses import dataclass

import numpy as np

from physhsi import features
from physhsi.config import Config
from physhsi.envs.scene_model import SceneTemplate
from physhsi.envs.tasks import TaskSpec
from physhsi.envs.vec_env import VecEnv
from physhsi.errors import DataError
from physhsi.evaluation import runner
from physhsi.models import InferencePolicy, PolicyState

# GLFW key codes. Letters, F1-F7, Space, Backspace, Tab, arrows and [ ] are the viewer's own shortcuts.
KEY_HOME, KEY_PAGE_DOWN, KEY_PAGE_UP, KEY_INSERT = 268, 267, 266, 260
# ASCII only: the viewer's overlay font has no other glyphs
KEY_HELP = "Home: reset episode; PgDn/PgUp: next/previous object; Insert: deterministic/stochastic"
END_HOLD_S = 1.0  # a finished episode stays on screen this long before the next one starts


@dataclass
class Counters:
    """What the session did: control steps, episodes started, successes, falls."""

    steps: int = 0
    episodes: int = 0
    successes: int = 0
    falls: int = 0


class ViewerSession:
    """The current object's single-env VecEnv, the policy and the key actions; `step()` advances 1 dt."""

    def __init__(
        self,
        task: TaskSpec,
        cfg: Config,
        templates: list[SceneTemplate],
        state: PolicyState,
        seed: int = 0,
        deterministic: bool = True,
    ) -> None:
        if not templates:
            raise ValueError("templates: need at least one object")
        self.task, self.cfg, self.templates, self.seed = task, cfg, templates, seed
        self.deterministic = deterministic
        self.policy = InferencePolicy.from_state(state)
        obs_dim = features.STATE_DIM + task.goal_dim
        if self.policy.obs_dim != obs_dim:  # e.g. a sit checkpoint with --task lie: say so up front
            raise DataError(
                f"checkpoint policy expects {self.policy.obs_dim}-D observations but task {task.name!r} "
                f"has {obs_dim}"
            )
        self.rng = np.random.default_rng(seed)
        self.keys: queue.SimpleQueue[int] = queue.SimpleQueue()
        self.counters = Counters()
        self.object_index = 0
        self._episode_of_object = 0
        self._hold_steps = 0  # control steps left showing a finished episode
        self._open_env()

    @property
    def model(self) -> object:
        """Returns the current object's MjModel (what the viewer shows)."""
        return self.env.cores[0].model

    @property
    def data(self) -> object:
        """Returns the current object's MjData (stepped in place, so the viewer sees it move)."""
        return self.env.cores[0].data

    @property
    def object_name(self) -> str:
        """Returns the current object's name."""
        return self.templates[self.object_index].obj.name

    def _open_env(self) -> None:
        tpl = [self.templates[self.object_index]]
        self.env = VecEnv(self.task, self.cfg, 1, seed=self.seed, templates=tpl, auto_reset=False)
        self._episode_of_object = 0
        self.reset()

    def reset(self) -> None:
        """Starts the object's next evaluation episode (trial k's seed for its k-th episode)."""
        self.obs = runner.reset_trials(self.env, [self._episode_of_object], self.seed)
        self._episode_of_object += 1
        self.counters.episodes += 1
        self.succeeded = self.failed = False
        self._hold_steps = 0

    def on_key(self, key: int) -> None:
        """Queues a GLFW key code (called on the viewer's UI thread; applied by `apply_keys`)."""
        self.keys.put(int(key))

    def apply_keys(self) -> bool:
        """Applies the queued keys; returns True when the object (and so the MjModel) changed."""
        switched = False
        while not self.keys.empty():
            key = self.keys.get()
            if key == KEY_HOME:
                self.reset()
            elif key in (KEY_PAGE_DOWN, KEY_PAGE_UP):
                step = 1 if key == KEY_PAGE_DOWN else -1
                self.object_index = (self.object_index + step) % len(self.templates)
                self._open_env()
                switched = True
            elif key == KEY_INSERT:
                self.deterministic = not self.deterministic
        return switched

    def step(self) -> None:
        """Advances one control step (1 / control_hz s); a finished episode holds, then the next starts."""
        if self._hold_steps > 0:
            self._hold_steps -= 1
            if self._hold_steps == 0:
                self.reset()
            return
        action = self.policy.act(self.obs, deterministic=self.deterministic, rng=self.rng)[0]
        result = self.env.step(action)
        self.counters.steps += 1
        self.obs = result.obs
        success = bool(runner.success_and_precision(self.task, self.env.raw)[0][0])
        if success and not self.succeeded:
            self.succeeded = True
            self.counters.successes += 1
        if bool(result.terminated[0]) and not self.succeeded:
            self.failed = True
            self.counters.falls += 1
        if self.failed or bool(result.truncated[0]) or bool(result.terminated[0]):
            self._hold_steps = max(1, round(END_HOLD_S / self.env.dt))

    def targets(self) -> np.ndarray:
        """Returns the task target points [K, 3] (world m) of the episode: sit/carry 1, lie 2 (hip, head)."""
        k = 2 if self.task.objects == "lie" else 1
        return np.asarray(self.env.raw.targets[0, :k])

    def overlay(self) -> tuple[str, str]:
        """Returns the viewer's text overlay (left column: names, right column: values)."""
        c = self.counters
        outcome = "succeeded" if self.succeeded else "fell" if self.failed else "running"
        left = "task\nobject\nactions\nepisode\ntime\ntotals\nkeys"
        right = (
            f"{self.task.name}\n{self.object_name} ({self.object_index + 1}/{len(self.templates)})\n"
            f"{'deterministic (mean)' if self.deterministic else 'stochastic'}\n"
            f"{c.episodes} ({outcome})\n{float(self.env.raw.elapsed[0]) * self.env.dt:.1f} s\n"
            f"{c.successes} succeeded, {c.falls} fell\n{KEY_HELP}"
        )
        return left, right
