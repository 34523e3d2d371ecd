"""Benchmark: vector-env control steps/s per core vs a raw mj_step loop of the same compiled scene.

Usage: .venv/bin/python bench/env_throughput.py [--quick] [--task sit] [--profile]
For M = 1, 16, 64 envs it times `VecEnv.step` (standing-pose actions, so episodes run to their time limit)
and, in the same run, bare `mj_step` loops: on one private copy of the same scene template ("1-data") and
round-robin over the env's own M models/datas ("M-data", same cache footprint). The three are timed in 10
alternating slices and each ratio our_step_time / (substeps * raw_step_time) is the median of the slices'
ratios (the range shows their spread), so a load change mid-run moves numerator and denominator alike.
Everything runs on one core. It also times resets:
a warm reset (in-place rescale + placement + mj_forward) against compiling the scene from XML.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco
import numpy as np

from physhsi.config import Config
from physhsi.envs import make_vec_env
from physhsi.envs.scene_model import build_template
from physhsi.humanoid import constants


class RawLoops:
    """Bare mj_step loops beside a vector env: on a private copy of its first scene ("1-data", standing PD)
    and round-robin over the env's own M (model, data) pairs ("M-data": the same cache footprint as the
    env, so the gap to the env step is the Python / compiled-kernel overhead alone)."""

    def __init__(self, env: Any) -> None:
        self.env = env
        core = env.cores[0]
        self.model = core.templates[0].private_model()
        self.data = mujoco.MjData(self.model)
        self.data.qpos[:] = core.data.qpos
        self.data.ctrl[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def one_data(self, steps: int) -> float:
        """Returns seconds per mj_step of `steps` steps on the private copy."""
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(self.model, self.data)
        return (time.perf_counter() - t0) / steps

    def m_data(self, rounds: int) -> float:
        """Returns seconds per mj_step of `rounds` passes of `substeps` steps over the env's M pairs."""
        cores = self.env.cores
        substeps = cores[0].substeps
        t0 = time.perf_counter()
        for _ in range(rounds):
            for core in cores:
                mujoco.mj_step(core.model, core.data, nstep=substeps)
        return (time.perf_counter() - t0) / (rounds * len(cores) * substeps)


def env_step_seconds(env: Any, steps: int) -> float:
    """Returns seconds per env control step (per env) of `steps` VecEnv.step calls with standing actions."""
    actions = np.tile(constants.standing_action(), (env.num_envs, 1))
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(actions)
    return (time.perf_counter() - t0) / (steps * env.num_envs)


def interleaved(env: Any, budget: int, rounds: int) -> dict[str, float]:
    """Times the env and both raw loops in `rounds` alternating slices of ~budget / rounds env control steps
    each, so a load change on the machine hits all three alike; returns the median seconds of each
    ("ours" per env step, "raw"/"raw_m" per mj_step) and the median, min and max per-round ratios."""
    m, substeps = env.num_envs, env.cores[0].substeps
    env.reset()
    loops = RawLoops(env)
    env_step_seconds(env, 5)
    per = max(1, budget // (rounds * m))  # vector steps per slice
    rows = []
    for _ in range(rounds):
        ours = env_step_seconds(env, per)
        raw = loops.one_data(per * m * substeps)
        raw_m = loops.m_data(per)
        rows.append((ours, raw, raw_m, ours / (substeps * raw), ours / (substeps * raw_m)))
    cols = np.array(rows)
    med = np.median(cols, axis=0)
    return {
        "ours": med[0], "raw": med[1], "raw_m": med[2], "r1": med[3], "rm": med[4],
        "r1_lo": cols[:, 3].min(), "r1_hi": cols[:, 3].max(), "rm_lo": cols[:, 4].min(), "rm_hi": cols[:, 4].max(),
    }  # fmt: skip


def profile_parts(env: object, rounds: int) -> dict[str, float]:
    """Returns microseconds per env of each part of a `VecEnv.step` (best of 3), timed on its own on the
    env's live state: the physics loop (substeps + kinematics) and the compiled/numpy parts around it."""
    from physhsi.envs import vec_env

    e: Any = env
    m, cfg = e.num_envs, e.cfg
    actions = np.tile(constants.standing_action(), (m, 1))
    parts: dict[str, Callable[[], object]] = {
        "step (all)": lambda: e.step(actions),
        "physics loop": lambda: vec_env._physics(e._pairs, range(m), cfg.substeps, e._clock),
        "control write": lambda: e._views.put_ctrl(actions),
        "gather": lambda: e._views.gather(e.raw),
        "evaluate (obs, reward, success, failure)": lambda: e._evaluate(e.raw, e.prev),
    }
    out = {}
    for name, fn in parts.items():
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(rounds):
                fn()
            best = min(best, (time.perf_counter() - t0) / rounds)
        out[name] = best * 1e6 / m
    return out


def reset_seconds(env: object, n: int) -> tuple[float, float]:
    """Returns (seconds per warm env reset, seconds per scene compile from XML)."""
    core = env.cores[0]  # type: ignore[attr-defined]
    core.reset()
    t0 = time.perf_counter()
    for _ in range(n):
        core.reset()
    warm = (time.perf_counter() - t0) / n
    obj = core.templates[0].obj
    t0 = time.perf_counter()
    for _ in range(max(2, n // 10)):
        build_template(obj, free_object=core.task.free_object)
    return warm, (time.perf_counter() - t0) / max(2, n // 10)


def main() -> None:
    """Prints one table row per M and the reset costs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps (< 30 s)")
    parser.add_argument("--task", default="sit")
    parser.add_argument("--profile", action="store_true", help="also print where a step's time goes")
    args = parser.parse_args()
    cfg = Config()
    budget = 3000 if args.quick else 12000  # env control steps per M
    print(f"task {args.task}, substeps {cfg.substeps}, physics dt {1 / cfg.env.sim_hz:.5f} s")
    print(
        f"{'M':>4} {'env steps/s':>12} {'raw 1-data/s':>13} {'ratio':>6} {'(range)':>11} "
        f"{'raw M-data/s':>13} {'ratio':>6} {'(range)':>11}"
    )
    for m in (1, 16, 64):
        env = make_vec_env(args.task, cfg, num_envs=m, seed=0)
        r = interleaved(env, budget, rounds=10)
        range1, range_m = f"{r['r1_lo']:.2f}-{r['r1_hi']:.2f}", f"{r['rm_lo']:.2f}-{r['rm_hi']:.2f}"
        print(
            f"{m:>4} {1 / r['ours']:>12.0f} {1 / r['raw']:>13.0f} {r['r1']:>6.2f} {range1:>11} "
            f"{1 / r['raw_m']:>13.0f} {r['rm']:>6.2f} {range_m:>11}"
        )
        if args.profile:
            parts = profile_parts(env, max(20, budget // (4 * m)))
            print("      " + ", ".join(f"{k} {v:.2f}" for k, v in parts.items()) + " (us per env)")
    warm, compile_s = reset_seconds(env, 50 if args.quick else 200)
    print(
        f"reset: warm {warm * 1e3:.2f} ms, scene compile {compile_s * 1e3:.2f} ms, ratio {warm / compile_s:.3f}"
    )


if __name__ == "__main__":
    main()
