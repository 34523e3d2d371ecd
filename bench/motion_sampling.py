"""Benchmark: MotionLibrary batched sampling (discriminator demos and RSI states) and clip loading.

    .venv/bin/python bench/motion_sampling.py [--quick]

Baseline measured in the same run: computing the same demo batch without precomputation (FK + finite
differences + state_features on the sampled windows). Prints a table; results go in docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as the brief measures it

import numpy as np

from physhsi import features
from physhsi.humanoid import constants, kinematics
from physhsi.motion.clip import load_clip
from physhsi.motion.library import MotionLibrary, read_dataset, resample
from physhsi.motion.synth import write_builtin


def _time(fn: Callable[[], object], repeats: int) -> float:
    """Returns the median wall time of `fn` in milliseconds."""
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t) * 1e3)
    return float(np.median(out))


def _naive_demos(lib: MotionLibrary, n: int, rng: np.random.Generator) -> np.ndarray:
    """Returns demo pairs computed from the raw clips for each sample (no precomputed features)."""
    resampled = [resample(lib.clip(i), lib.control_hz) for i in range(len(lib))]
    rows = []
    for _ in range(n):
        r = resampled[int(rng.integers(len(resampled)))]
        k = int(rng.integers(1, r["root_pos"].shape[0] - 1))
        sl = slice(k - 1, k + 2)
        pos, quat, dof = r["root_pos"][sl], r["root_quat"][sl], r["dof_pos"][sl]
        lin, ang = (
            kinematics.root_linear_velocity(pos, lib.control_hz),
            kinematics.root_angular_velocity(quat, lib.control_hz),
        )
        vel = kinematics.dof_velocities(dof, lib.control_hz)
        body, _ = kinematics.forward_kinematics(pos, quat, dof)
        obj_p = r.get("obj_pos", np.zeros((3, 3)))[:3]
        obj_q = r.get("obj_quat", np.tile([1.0, 0, 0, 0], (3, 1)))[:3]
        s = features.state_features(
            pos, quat, lin, ang, dof, vel, body[:, list(constants.KEY_BODY_IDS)], obj_p, obj_q
        )
        rows.append(features.amp_observation(s[None, :2].transpose(1, 0, 2)))
    return np.concatenate(rows)


def main() -> None:
    """Runs the benchmark and prints the results table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and a smaller baseline")
    args = parser.parse_args()
    repeats, n_naive = (5, 64) if args.quick else (30, 512)
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        dataset = write_builtin(tmp)
        synth_s = time.perf_counter() - t
        files = [p for p, _ in read_dataset(dataset)]
        load_ms = _time(lambda: [load_clip(f) for f in files], repeats) / len(files)
        t = time.perf_counter()
        lib = MotionLibrary(read_dataset(dataset), control_hz=30, history=2)
        index_ms = (time.perf_counter() - t) * 1e3
        t = time.perf_counter()
        lib.frames()
        build_s = time.perf_counter() - t
        demo_ms = _time(lambda: lib.sample_demo_observations(4096, rng), repeats)
        rsi_ms = _time(lambda: lib.sample_reference_states(4096, rng), repeats)
        naive_ms = _time(lambda: _naive_demos(lib, n_naive, rng), max(1, repeats // 10)) * 4096 / n_naive
    frames = int(sum(e.frames for e in lib.entries))
    print(f"built-in dataset: {len(files)} clips, {frames} frames; synthesis {synth_s:.2f} s")
    print("| measurement | value |\n|---|---|")
    print(f"| load one clip (validated .npz) | {load_ms:.2f} ms |")
    print(f"| library index ({len(files)} clips) | {index_ms:.1f} ms |")
    print(f"| precompute per-frame features | {build_s:.3f} s |")
    print(f"| 4096 demo pairs [4096, 228] | {demo_ms:.2f} ms |")
    print(f"| 4096 RSI states | {rsi_ms:.2f} ms |")
    print(f"| baseline: 4096 pairs without precompute (extrapolated from {n_naive}) | {naive_ms:.0f} ms |")
    print(f"| speed-up vs baseline | {naive_ms / demo_ms:.0f}x |")


if __name__ == "__main__":
    main()
