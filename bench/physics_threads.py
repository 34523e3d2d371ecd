"""Benchmark: stepping M humanoid scenes without the GIL (issue 13): mujoco.rollout and a thread pool.

Usage: .venv/bin/python bench/physics_threads.py [--quick] [--envs 16 64] [--threads 1 2]
M copies of one sit scene (the env's own compiled template, standing PD targets) advance one control step
(4 physics substeps) per round, in four ways, all measured in the same run:
- loop: `mj_step(model, data, nstep=4)` for each env in turn (what `EnvCore.step` does today);
- pool-N: the same calls spread over a `ThreadPoolExecutor` of N threads (the bindings release the GIL);
- rollout-N: one `mujoco.rollout.Rollout(nthread=N)` call for all M envs, plus the `mj_getState` /
  `mj_setState` round trip per env that an env would need to keep its own `MjData` current;
- rollout-N bare: the rollout call alone (the ceiling if envs kept their state in rollout's arrays).
Prints env control steps/s and the ratio to the loop. On a 2-core machine the ceiling is 2x.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco
import numpy as np
from mujoco import rollout

from physhsi.config import load_config
from physhsi.envs import make_vec_env
from physhsi.humanoid import constants

SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


def scenes(m: int) -> tuple[list[mujoco.MjModel], list[mujoco.MjData], int]:
    """Returns (M private copies of one sit scene model, their datas at a standing start, substeps)."""
    venv = make_vec_env("sit", load_config(overrides=["env.rsi_prob=0"]), 1, seed=0)
    venv.reset()
    core = venv.cores[0]
    template = core.templates[0]
    models = [template.private_model() for _ in range(m)]
    datas = [mujoco.MjData(mo) for mo in models]
    target = constants.ACTION_OFFSET + constants.ACTION_SCALE * constants.standing_action()
    for mo, d in zip(models, datas, strict=True):
        d.qpos[:] = core.data.qpos
        d.ctrl[: constants.NUM_DOFS] = target
        mujoco.mj_forward(mo, d)
    return models, datas, core.substeps


def timed(step: Callable[[], None], rounds: int) -> float:
    """Returns seconds per call of `step` (after 3 warm-up calls)."""
    for _ in range(3):
        step()
    t0 = time.perf_counter()
    for _ in range(rounds):
        step()
    return (time.perf_counter() - t0) / rounds


def loop_step(models: list, datas: list, n: int) -> Callable[[], None]:
    def step() -> None:
        for mo, d in zip(models, datas, strict=True):
            mujoco.mj_step(mo, d, nstep=n)

    return step


def pool_step(
    models: list, datas: list, n: int, pool: ThreadPoolExecutor, threads: int
) -> Callable[[], None]:
    chunks = [list(range(k, len(models), threads)) for k in range(threads)]

    def run(idx: list[int]) -> None:
        for i in idx:
            mujoco.mj_step(models[i], datas[i], nstep=n)

    def step() -> None:
        list(pool.map(run, chunks))

    return step


def rollout_step(models: list, datas: list, n: int, runner: rollout.Rollout, threads: int,
                 sync: bool) -> Callable[[], None]:  # fmt: skip
    m, nu = len(models), models[0].nu
    nstate = mujoco.mj_stateSize(models[0], SPEC)
    state0 = np.empty((m, nstate))
    control = np.repeat(np.stack([d.ctrl.copy() for d in datas])[:, None, :], n, axis=1)  # [M, n, nu]
    out = np.empty((m, n, nstate))
    scratch = [mujoco.MjData(models[0]) for _ in range(threads)]
    for i, (mo, d) in enumerate(zip(models, datas, strict=True)):
        mujoco.mj_getState(mo, d, state0[i], SPEC)
    assert control.shape == (m, n, nu)

    def step() -> None:
        if sync:
            for i, (mo, d) in enumerate(zip(models, datas, strict=True)):
                mujoco.mj_getState(mo, d, state0[i], SPEC)
        runner.rollout(models, scratch, state0, control, nstep=n, state=out, skip_checks=True)
        if sync:
            for i, (mo, d) in enumerate(zip(models, datas, strict=True)):
                mujoco.mj_setState(mo, d, out[i, -1], SPEC)
        else:
            state0[:] = out[:, -1]

    return step


def bench(m: int, threads: list[int], rounds: int) -> list[tuple[str, float]]:
    """Returns [(method, env control steps/s)] for M envs."""
    models, datas, n = scenes(m)
    rows = [("loop", m / timed(loop_step(models, datas, n), rounds))]
    for t in threads:
        with ThreadPoolExecutor(t) as pool:
            rows.append((f"pool-{t}", m / timed(pool_step(models, datas, n, pool, t), rounds)))
        with rollout.Rollout(nthread=t) as runner:
            rows.append((f"rollout-{t}", m / timed(rollout_step(models, datas, n, runner, t, True), rounds)))
            rows.append(
                (f"rollout-{t} bare", m / timed(rollout_step(models, datas, n, runner, t, False), rounds))
            )
    return rows


def main() -> None:
    """Prints one table row per (M, method)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--quick", action="store_true", help="fewer rounds (about 10 s)")
    parser.add_argument("--envs", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    rounds = 40 if args.quick else 200
    print(f"cores {os.cpu_count()}, MuJoCo {mujoco.__version__}, 4 substeps per control step")
    print("| M | method | env steps/s | vs loop |")
    print("|---|---|---|---|")
    for m in args.envs:
        rows = bench(m, args.threads, max(4, rounds * 16 // m))
        base = rows[0][1]
        for name, rate in rows:
            print(f"| {m} | {name} | {rate:.0f} | {rate / base:.2f} |")


if __name__ == "__main__":
    main()
