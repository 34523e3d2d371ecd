"""`physhsi view`: the session logic headless (keys, episodes, objects), the no-display refusal, and the
real MuJoCo viewer window under Xvfb with the shipped sit policy for 3 s of simulation, checked by a
screenshot of the display."""

from __future__ import annotations

import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import numpy as np
import pytest

from physhsi.envs.scene_model import build_templates
from physhsi.envs.tasks import get_task
from physhsi.errors import DataError
from physhsi.evaluation import runner
from physhsi.evaluation.policy_io import load_policy
from physhsi.viewer import KEY_HOME, KEY_INSERT, KEY_PAGE_DOWN, KEY_PAGE_UP, ViewerSession

REPO = Path(__file__).resolve().parents[2]
SIT = REPO / "policies" / "sit.pt"


@pytest.fixture(scope="module")
def session_parts() -> tuple:
    loaded = load_policy(SIT)
    task = get_task("sit")
    ecfg = runner.eval_config(loaded.cfg, "sit")
    objs = runner.eval_objects(task, ecfg, "test")[:2]  # two objects keep the scene building short
    templates = build_templates(objs, free_object=False, timestep=1.0 / ecfg.env.sim_hz)
    return task, ecfg, templates, loaded.state


def test_keys_reset_switch_objects_and_toggle_actions(session_parts: tuple) -> None:
    session = ViewerSession(*session_parts)
    first_model, start = session.model, np.array(session.data.qpos)  # type: ignore[attr-defined]
    for _ in range(15):
        session.step()
    assert session.counters.steps == 15 and not np.allclose(session.data.qpos, start)  # type: ignore[attr-defined]
    session.on_key(KEY_HOME)
    assert session.apply_keys() is False and session.counters.episodes == 2
    assert float(session.env.raw.elapsed[0]) == 0.0  # a fresh episode (trial 1's seed)
    session.on_key(KEY_INSERT)
    session.apply_keys()
    assert session.deterministic is False and "stochastic" in session.overlay()[1]
    names = [t.obj.name for t in session.templates]
    session.on_key(KEY_PAGE_DOWN)
    assert session.apply_keys() is True  # a new MjModel: the window must reopen
    assert session.object_name == names[1] and session.model is not first_model
    session.on_key(KEY_PAGE_DOWN)  # wraps around
    session.on_key(KEY_PAGE_UP)
    assert session.apply_keys() is True and session.object_name == names[1]
    assert f"{names[1]} (2/2)" in session.overlay()[1]
    session.on_key(ord("A"))  # the viewer's own shortcut: ignored here
    assert session.apply_keys() is False


def test_a_policy_of_another_task_is_refused_up_front(session_parts: tuple) -> None:
    _, ecfg, templates, state = session_parts
    with pytest.raises(DataError, match="observations but task 'carry'"):
        ViewerSession(get_task("carry"), ecfg, templates, state)


def test_stochastic_actions_differ_from_the_mean(session_parts: tuple) -> None:
    mean, noisy = ViewerSession(*session_parts), ViewerSession(*session_parts, deterministic=False)
    for s in (mean, noisy):
        for _ in range(10):
            s.step()
    assert not np.allclose(mean.data.qpos, noisy.data.qpos)  # type: ignore[attr-defined]


def test_a_finished_episode_holds_then_the_next_starts(session_parts: tuple) -> None:
    session = ViewerSession(*session_parts)
    session.env.cores[0].max_steps = 5  # a 5-step episode: it ends by the time limit
    for _ in range(5):
        session.step()
    assert session.counters.episodes == 1 and session._hold_steps > 0
    for _ in range(session._hold_steps):
        session.step()
    assert session.counters.episodes == 2 and session.counters.steps == 5


def test_without_a_display_it_fails_with_one_line_pointing_at_render(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run(
        [sys.executable, "-m", "launch.cli.main", "view", "--checkpoint", str(SIT)],
        capture_output=True, text=True, env=env, timeout=120, check=False, cwd=tmp_path,
    )  # fmt: skip
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert "no display" in lines[0] and "physhsi render" in lines[0]


@pytest.fixture
def xvfb(tmp_path: Path) -> Iterator[str]:
    """A private Xvfb display (':N'); skips when Debian's `xvfb` is not installed."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb, or bash deploy/install-system-deps.sh)")
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", "1", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    assert proc.stdout is not None
    number = proc.stdout.readline().strip()  # Xvfb writes the display number it picked once it is up
    assert number.isdigit(), "Xvfb did not start"
    try:
        yield f":{number}"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


VIEW_STEPS = 90  # 3 s of simulation at 30 Hz
DEADLINE_S = 780.0  # the whole viewer run; below the test's own 900 s timeout, so this one fails first
STEPS_S = 60.0  # of it kept for the steps and the close: on a loaded host building the scenes of all test
# objects before the window opens took over 300 s


def _line_queue(stream: IO[str]) -> queue.Queue[str]:
    """Returns a queue a daemon thread fills with the lines of `stream`; '' marks its end."""
    lines: queue.Queue[str] = queue.Queue()

    def pump() -> None:
        for line in stream:
            lines.put(line)
        lines.put("")

    threading.Thread(target=pump, daemon=True).start()
    return lines


def _until_open(lines: queue.Queue[str], timeout: float) -> list[str]:
    """Returns the lines read up to and including "viewer open ...", or all of them when the output ends
    or `timeout` s pass without it (a viewer that hangs before its window shows)."""
    seen: list[str] = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            line = lines.get(timeout=min(1.0, max(end - time.monotonic(), 0.01)))
        except queue.Empty:
            continue
        if not line:
            break
        seen.append(line)
        if line.startswith("viewer open"):
            break
    return seen


def test_waiting_for_the_window_gives_up_on_a_viewer_that_never_opens() -> None:
    code = "print('physhsi view: keys', flush=True); import time; time.sleep(60)"
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    try:
        t0 = time.monotonic()
        seen = _until_open(_line_queue(proc.stdout), timeout=2.0)
        assert seen == ["physhsi view: keys\n"] and time.monotonic() - t0 < 10.0
    finally:
        proc.kill()
        proc.wait()


def _screenshots(proc: subprocess.Popen[str], display: str, shot: Path, deadline: float) -> None:
    """Saves the display to `shot` every 0.5 s while the viewer runs (the last picture with the window up)."""
    from PIL import ImageGrab

    while proc.poll() is None and time.monotonic() < deadline:
        grab = ImageGrab.grab(xdisplay=display)
        if np.asarray(grab).any():  # all black: the window has closed (or is not mapped yet)
            grab.save(shot)
        time.sleep(0.5)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_viewer_opens_steps_and_shows_the_scene_under_xvfb(xvfb: str, tmp_path: Path) -> None:
    from PIL import Image

    env = {**os.environ, "DISPLAY": xvfb, "PYTHONPATH": str(REPO)}
    # a step budget, not a wall-clock one: on a loaded machine the window still gets its 3 s of simulation
    cmd = [sys.executable, "-m", "launch.cli.main", "view", "--checkpoint", str(SIT)]
    cmd += ["--max-steps", str(VIEW_STEPS)]
    deadline = time.monotonic() + DEADLINE_S
    errors, shot = tmp_path / "viewer.err", tmp_path / "viewer.png"  # stderr to a file: a full pipe blocks
    with errors.open("w") as err_file:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err_file, text=True, env=env)
    assert proc.stdout is not None
    try:
        lines = _line_queue(proc.stdout)
        seen = _until_open(
            lines, DEADLINE_S - STEPS_S
        )  # the keys line, then "viewer open" once the window shows
        assert seen and seen[-1].startswith("viewer open"), (seen, proc.poll(), errors.read_text()[-2000:])
        _screenshots(proc, xvfb, shot, deadline)
        assert proc.poll() is not None, (
            f"the viewer did not close after {VIEW_STEPS} steps in {DEADLINE_S:.0f} s"
        )
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=60)
    err = errors.read_text()
    assert proc.returncode == 0, err
    rest: list[str] = []
    while (line := lines.get(timeout=30)) != "":
        rest.append(line)
    summary = rest[-1].strip() if rest else ""
    assert summary.startswith(f"viewed {VIEW_STEPS} control steps (3.0 s)"), summary  # the policy ran 3 s
    assert shot.is_file(), "no viewer window was ever on the display"
    pixels = np.asarray(Image.open(shot).convert("RGB")).astype(float)
    lit = pixels.sum(axis=2) > 0
    window = pixels[lit.any(axis=1)][:, lit.any(axis=0)]
    assert window.shape[0] > 200 and window.shape[1] > 200, "no viewer window on the display"
    assert window.std() > 15.0, f"the viewer window looks blank; see {shot}"
