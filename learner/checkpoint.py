"""Atomic, exactly-resumable learner checkpoints loaded with `torch.load(weights_only=True)`.

A checkpoint is one torch file: {'format', 'config_yaml' (the resolved config), 'learner' (Learner.state_dict)}.
It is written to a temp file in the same folder, fsynced, renamed over the target and the folder fsynced,
so a crash leaves either the old or the new file, never a torn one.

A *release* checkpoint (`export_release`) has the same format with only the policy inside 'learner'
({'nets': the `policy.*` tensors, 'version', 'release': True}): weights and observation normalizer plus the
config, no optimizer, value, discriminator or buffers. `physhsi eval` / `render` read both kinds; only a
full checkpoint can be resumed.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import torch
import yaml

from learner.learner import DemoSampler, Learner
from physhsi.config import Config, dump_config
from physhsi.config.loader import build, without_secrets
from physhsi.errors import ConfigError, DataError

FORMAT = "physhsi-learner-checkpoint-v1"
_NAME = re.compile(r"^ckpt_(\d{8})\.pt$")


def save_checkpoint(learner: Learner, path: str | Path) -> Path:
    """Writes `learner`'s full state and resolved config to `path` atomically; returns the path."""
    config_yaml = dump_config(without_secrets(learner.cfg))  # a checkpoint may be shared; the token may not
    return _write({"format": FORMAT, "config_yaml": config_yaml, "learner": learner.state_dict()}, path)


def export_release(source: str | Path, target: str | Path) -> Path:
    """Writes the policy-only release checkpoint of the full checkpoint `source` to `target`; returns it."""
    payload = read_checkpoint(source)
    learner = payload["learner"]
    nets = learner.get("nets") if isinstance(learner, dict) else None
    if not isinstance(nets, dict) or not any(k.startswith("policy.") for k in nets):
        raise DataError(f"{source}: checkpoint field 'learner.nets' holds no policy tensors")
    policy = {k: v.clone() for k, v in nets.items() if k.startswith("policy.")}
    slim = {"nets": policy, "version": int(learner.get("version", 0)), "release": True}
    return _write({"format": FORMAT, "config_yaml": payload["config_yaml"], "learner": slim}, target)


def _write(payload: dict[str, Any], path: str | Path) -> Path:
    """Writes a checkpoint payload to `path` atomically (temp file, fsync, rename, fsync the folder)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as fh:
            torch.save(payload, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()
    dir_fd = os.open(target.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)  # make the rename itself durable
    finally:
        os.close(dir_fd)
    return target


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """Returns the checkpoint payload (CPU tensors); raises DataError naming the file if it is unreadable."""
    source = Path(path)
    if not source.is_file():
        raise DataError(f"{source}: checkpoint file not found")
    try:
        payload = torch.load(source, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises RuntimeError, EOFError, UnpicklingError... for torn files
        raise DataError(f"{source}: corrupt or truncated checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise DataError(f"{source}: not a physhsi learner checkpoint (field 'format')")
    for key in ("config_yaml", "learner"):
        if key not in payload:
            raise DataError(f"{source}: checkpoint is missing field '{key}'")
    return payload


def checkpoint_config(payload: dict[str, Any], source: str | Path = "checkpoint") -> Config:
    """Returns the resolved Config stored in a checkpoint payload; ConfigError names `source` if invalid."""
    try:
        data = yaml.safe_load(payload["config_yaml"]) or {}
        return build(Config, data)
    except (yaml.YAMLError, ConfigError) as exc:
        raise ConfigError(f"{source}: field 'config_yaml': {exc}") from None


def load_learner(
    path: str | Path, demo_sampler: DemoSampler, device: str = "cpu", cfg: Config | None = None
) -> Learner:
    """Returns a Learner restored from the checkpoint at `path` (config from the file unless `cfg`)."""
    payload = read_checkpoint(path)
    if payload["learner"].get("release"):
        raise DataError(f"{path}: a release checkpoint holds only the policy; resume needs a full one")
    config = cfg if cfg is not None else checkpoint_config(payload, path)
    dims = payload["learner"].get("dims", {})
    try:
        learner = Learner(
            config, int(dims["obs"]), int(dims["amp"]), demo_sampler, device, action_dim=int(dims["action"])
        )
        learner.load_state_dict(payload["learner"])
    except (KeyError, TypeError) as exc:
        raise DataError(f"{path}: checkpoint field 'learner' is incomplete ({exc})") from None
    except DataError as exc:
        raise DataError(f"{path}: {exc}") from None
    return learner


def checkpoint_path(run_dir: str | Path, update: int) -> Path:
    """Returns the canonical checkpoint path `run_dir/checkpoints/ckpt_<update:08d>.pt`."""
    return Path(run_dir) / "checkpoints" / f"ckpt_{update:08d}.pt"


def list_checkpoints(run_dir: str | Path) -> list[Path]:
    """Returns the canonical checkpoints under `run_dir`, oldest first (by update number)."""
    folder = Path(run_dir) / "checkpoints"
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if _NAME.match(p.name))


def prune_checkpoints(run_dir: str | Path, keep: int) -> list[Path]:
    """Deletes all but the newest `keep` canonical checkpoints; returns the deleted paths."""
    paths = list_checkpoints(run_dir)
    doomed = paths[: max(len(paths) - max(keep, 1), 0)]
    for p in doomed:
        p.unlink()
    return doomed
