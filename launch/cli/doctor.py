"""`physhsi doctor`: a short self-check of the installation (physics, torch, rendering, services)."""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import time
from collections.abc import Callable

HELP = "check the installation: MuJoCo physics, PyTorch, offscreen rendering, gRPC, Redis"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds `--no-render` for machines without an offscreen GL library."""
    parser.add_argument("--no-render", action="store_true", help="skip the offscreen rendering check")


def _check_physics() -> str:
    import mujoco
    import numpy as np

    xml = "<mujoco><worldbody><body pos='0 0 1'><freejoint/><geom size='0.1'/></body></worldbody></mujoco>"
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    for _ in range(120):
        mujoco.mj_step(model, data)
    z = float(data.qpos[2])
    if not np.isfinite(z) or z >= 1.0:
        raise RuntimeError(f"free fall check failed: z={z}")
    return f"mujoco {mujoco.__version__}: 1 s of free fall, ball at z={z:.3f} m"


def _check_torch() -> str:
    import torch

    x = torch.randn(256, 256)
    t0 = time.perf_counter()
    y = x @ x
    dt = time.perf_counter() - t0
    cuda = "cuda available" if torch.cuda.is_available() else "no cuda"
    return (
        f"torch {torch.__version__}: 256x256 matmul in {dt * 1e3:.2f} ms, norm {float(y.norm()):.1f}, {cuda}"
    )


def _check_render() -> str:
    import mujoco

    xml = (
        "<mujoco><visual><headlight ambient='.5 .5 .5'/></visual><worldbody>"
        "<light pos='0 0 3' dir='0 0 -1'/><geom type='plane' size='2 2 .1' rgba='.8 .8 .8 1'/>"
        "<geom type='sphere' size='.3' pos='0 0 .3' rgba='1 0 0 1'/></worldbody></mujoco>"
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0.0, 0.0, 0.3)
    cam.distance, cam.elevation = 2.0, -30.0
    with mujoco.Renderer(model, 64, 64) as renderer:
        renderer.update_scene(data, cam)
        img = renderer.render()
    red = float((img[..., 0].astype(int) - img[..., 1]).clip(0).mean())
    if img.mean() < 5 or red < 5:
        raise RuntimeError(f"offscreen image is blank (mean {img.mean():.1f}); set MUJOCO_GL=osmesa or egl")
    return (
        f"offscreen render {img.shape[1]}x{img.shape[0]} ok (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r})"
    )


def _check_modules() -> str:
    names = ["grpc", "google.protobuf", "ray", "redis", "fastapi", "trimesh", "gymnasium", "imageio_ffmpeg"]
    versions = []
    for name in names:
        mod = importlib.import_module(name)
        versions.append(f"{name} {getattr(mod, '__version__', '?')}")
    return ", ".join(versions)


def _check_redis() -> str:
    path = shutil.which("redis-server")
    if path is None:
        raise RuntimeError(
            "redis-server not on PATH (needed for cluster mode and tests; apt-get install redis-server)"
        )
    return f"redis-server at {path}"


def run(args: argparse.Namespace) -> int:
    """Runs each check, prints one line per check; returns 0 when all pass, 1 otherwise."""
    checks: list[tuple[str, Callable[[], str]]] = [
        ("physics", _check_physics),
        ("torch", _check_torch),
        ("modules", _check_modules),
        ("redis", _check_redis),
    ]
    if not args.no_render:
        checks.append(("render", _check_render))
    failed = 0
    for name, check in checks:
        try:
            print(f"  ok    {name:8s} {check()}")
        except Exception as exc:
            failed += 1
            print(f"  FAIL  {name:8s} {type(exc).__name__}: {exc}")
    print("doctor: all checks passed" if not failed else f"doctor: {failed} check(s) failed")
    return 0 if not failed else 1
