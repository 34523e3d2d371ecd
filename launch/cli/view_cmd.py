"""`physhsi view`: a checkpoint's policy acting live in MuJoCo's native viewer, one episode at a time.

Keys (besides the viewer's own): Home resets the episode, Page Down / Page Up switch to the next /
previous object, Insert toggles deterministic (mean) and stochastic actions. The task target is the
scene's green marker (lie: magenta head marker), drawn larger by a beacon. Without a display it fails
with one line pointing at `physhsi render`, which writes the same episodes to a video offscreen.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from typing import Any

from launch.cli.common import add_config_arguments
from physhsi.errors import ConfigError

HELP = "watch a checkpoint's policy live in MuJoCo's viewer (keys: reset, next object, stochastic)"
NO_DISPLAY = (
    "view: no display to open a window on ({why}); for an offscreen video of the same episodes use "
    "`physhsi render --checkpoint CKPT --out episodes.mp4`"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds --checkpoint, --task, --objects, --seed, --stochastic, --max-seconds and the config args."""
    parser.add_argument("--checkpoint", required=True, help="learner checkpoint whose policy acts")
    parser.add_argument(
        "--task", default=None, help="sit | lie | carry | carry_weights (default: checkpoint's)"
    )
    parser.add_argument(
        "--objects", default="test", help="test | train | DIR (from `physhsi objects import`)"
    )
    parser.add_argument("--seed", type=int, default=0, help="trial seed (as `physhsi eval --seed`)")
    parser.add_argument("--stochastic", action="store_true", help="start with sampled (not mean) actions")
    parser.add_argument(
        "--max-seconds", type=float, default=None, help="close after this many wall-clock seconds (tests)"
    )
    parser.add_argument(
        "--max-steps", type=int, default=None, help="close after this many control steps (tests)"
    )
    add_config_arguments(parser)


def check_display() -> None:
    """Raises ConfigError (one line, suggesting `physhsi render`) when no window can be opened."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise ConfigError(NO_DISPLAY.format(why="DISPLAY is not set"))


def _session(args: argparse.Namespace) -> Any:
    """Returns the ViewerSession of the checkpoint, task and object set in `args`."""
    from launch.cli.eval_cmd import resolve_config
    from physhsi.envs.tasks import get_task
    from physhsi.evaluation import runner
    from physhsi.evaluation.policy_io import load_policy
    from physhsi.viewer import ViewerSession

    loaded = load_policy(args.checkpoint)
    cfg = resolve_config(args, loaded.cfg)
    task = get_task(args.task or cfg.task.name)
    ecfg = runner.eval_config(cfg, task.name)
    templates = runner.eval_templates(task, ecfg, args.objects, runner.perturb_config("none"))
    return ViewerSession(task, ecfg, templates, loaded.state, args.seed, deterministic=not args.stochastic)


def _show(viewer: Any, session: Any, deadline: float | None, max_steps: int | None = None) -> str:
    """Steps `session` in real time while `viewer` is open; returns 'closed', 'switch' or 'time' (the
    wall-clock `deadline` or `max_steps` control steps reached)."""
    from physhsi.envs.render import BEACON_RGBA, add_beacon

    dt = session.env.dt
    while viewer.is_running():
        started = time.monotonic()
        if deadline is not None and started >= deadline:
            return "time"
        if max_steps is not None and session.counters.steps >= max_steps:
            return "time"
        with viewer.lock():  # the viewer thread reads model/data while it draws
            if session.apply_keys():
                return "switch"
            session.step()
            viewer.user_scn.ngeom = 0
            for k, point in enumerate(session.targets()):
                add_beacon(viewer.user_scn, point, BEACON_RGBA[k % len(BEACON_RGBA)])
        viewer.set_texts((None, None, *session.overlay()))
        viewer.sync()
        time.sleep(max(0.0, dt - (time.monotonic() - started)))  # real time, not as fast as possible
    return "closed"


def _follow(viewer: Any, model: Any) -> None:
    """Points the viewer's camera at the character and keeps it following (mouse still orbits/zooms)."""
    import mujoco

    with viewer.lock():
        cam = viewer.cam
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "pelvis")
        cam.distance, cam.elevation, cam.azimuth = 5.0, -20.0, 120.0  # m, degrees: the whole body and floor


def _launch(viewer_module: Any, session: Any) -> tuple[Any, list[threading.Thread]]:
    """Opens a passive viewer on the session's model; returns (handle, the UI threads it started)."""
    before = set(threading.enumerate())
    try:
        viewer = viewer_module.launch_passive(
            session.model, session.data, key_callback=session.on_key, show_left_ui=False,
            show_right_ui=False,
        )  # fmt: skip
    except Exception as exc:  # GLFW cannot open the display: same advice as without DISPLAY
        raise ConfigError(NO_DISPLAY.format(why=f"{type(exc).__name__}: {exc}")) from None
    return viewer, [t for t in threading.enumerate() if t not in before]


def run(args: argparse.Namespace) -> int:
    """Opens the viewer and runs the policy until the window closes (or --max-seconds); returns 0."""
    check_display()
    session = _session(args)
    import mujoco.viewer

    deadline: float | None = None
    print(f"physhsi view: {session.task.name}, {len(session.templates)} objects; keys: "
          f"{session.overlay()[1].splitlines()[-1]}", flush=True)  # fmt: skip
    reason = "switch"
    while reason == "switch":  # a new object is a new MjModel: the window reopens on it
        viewer, ui_threads = _launch(mujoco.viewer, session)
        with viewer:
            _follow(viewer, session.model)
            print(f"viewer open: object {session.object_name}", flush=True)
            if deadline is None and args.max_seconds is not None:  # counted from the first window
                deadline = time.monotonic() + args.max_seconds
            reason = _show(viewer, session, deadline, args.max_steps)
        # The viewer's UI thread is a daemon still tearing the window down: exiting (or opening the next
        # window) before it is done can crash inside GLFW.
        for thread in ui_threads:
            thread.join(timeout=10.0)
    c = session.counters
    print(f"viewed {c.steps} control steps ({c.steps * session.env.dt:.1f} s), {c.episodes} episode(s): "
          f"{c.successes} succeeded, {c.falls} fell")  # fmt: skip
    return 0
