"""The learner checkpoint file: its format, atomic writes, reading, run-folder naming and release export.

Below the learner (torch and the config only), so the evaluation, the CLI and the learner's own
`learner.checkpoint` (which builds a `Learner` from a payload) share one reader and one writer.

A checkpoint is one torch file: {'format', 'config_yaml' (the resolved config), 'learner' (Learner.state_dict)}.
It is written to a temp file in the same folder, fsynced, renamed over the target and the folder fsynced,
so a crash leaves either the old or the new file, never a torn one; it is read with
`torch.load(weights_only=True)`, so nothing is unpickled.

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

from physhsi.config import Config
from physhsi.config.loader import build
from physhsi.errors import ConfigError, DataError

FORMAT = "physhsi-learner-checkpoint-v1"
POLICY_PREFIX = "policy."  # the policy's keys in 'learner.nets' (Networks.state_dict of its `policy` module)
_NAME = re.compile(r"^ckpt_(\d{8})\.pt$")
_TEMP = re.compile(
    r"^\.ckpt_\d{8}\.pt\.tmp-(\d+)$"
)  # `write_payload`'s temp name; the number is the writer's pid


def policy_tensors(payload: dict[str, Any], source: str | Path = "checkpoint") -> dict[str, torch.Tensor]:
    """Returns the policy's tensors in a checkpoint payload, keyed as in `Networks.state_dict()`
    (`policy.net.0.weight`, `policy.obs_norm.mean`, ...). Raises DataError naming `source` and the field
    when 'learner.nets' is missing, holds no `policy.` tensor, or one of them is not a tensor."""
    learner = payload.get("learner")
    nets = learner.get("nets") if isinstance(learner, dict) else None
    if not isinstance(nets, dict):
        raise DataError(f"{source}: checkpoint field 'learner.nets' is missing")
    policy = {k: v for k, v in nets.items() if k.startswith(POLICY_PREFIX)}
    if not policy:
        raise DataError(f"{source}: checkpoint field 'learner.nets' holds no policy tensors")
    for key, value in policy.items():
        if not isinstance(value, torch.Tensor):
            raise DataError(f"{source}: checkpoint field 'learner.nets.{key}' is not a tensor")
    return policy


def export_release(source: str | Path, target: str | Path) -> Path:
    """Writes the policy-only release checkpoint of the full checkpoint `source` to `target`; returns it."""
    payload = read_checkpoint(source)
    policy = {k: v.clone() for k, v in policy_tensors(payload, source).items()}
    slim = {"nets": policy, "version": int(payload["learner"].get("version", 0)), "release": True}
    return write_payload({"format": FORMAT, "config_yaml": payload["config_yaml"], "learner": slim}, target)


def write_payload(payload: dict[str, Any], path: str | Path) -> Path:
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
        raise DataError(f"{source}: corrupt or truncated checkpoint ({_load_reason(exc)})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise DataError(f"{source}: not a physhsi learner checkpoint (field 'format')")
    for key in ("config_yaml", "learner"):
        if key not in payload:
            raise DataError(f"{source}: checkpoint is missing field '{key}'")
    return payload


def _load_reason(exc: Exception) -> str:
    """Returns one short line for a torch.load failure (torch's own text spans lines of loading advice)."""
    text = str(exc)
    if "weights only" in text.lower() or "weights_only" in text:
        return f"{type(exc).__name__}: holds objects other than tensors and plain values"
    first = " ".join(text.splitlines()[0].split()) if text.strip() else "no details"
    return f"{type(exc).__name__}: {first[:160]}"


def checkpoint_config(payload: dict[str, Any], source: str | Path = "checkpoint") -> Config:
    """Returns the resolved Config stored in a checkpoint payload; ConfigError names `source` if invalid."""
    try:
        data = yaml.safe_load(payload["config_yaml"]) or {}
        return build(Config, data)
    except (yaml.YAMLError, ConfigError) as exc:
        raise ConfigError(f"{source}: field 'config_yaml': {exc}") from None


def checkpoint_path(run_dir: str | Path, update: int) -> Path:
    """Returns the canonical checkpoint path `run_dir/checkpoints/ckpt_<update:08d>.pt`."""
    return Path(run_dir) / "checkpoints" / f"ckpt_{update:08d}.pt"


def list_checkpoints(run_dir: str | Path) -> list[Path]:
    """Returns the canonical checkpoints under `run_dir`, oldest first (by update number)."""
    folder = Path(run_dir) / "checkpoints"
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if _NAME.match(p.name))


def remove_orphan_temps(run_dir: str | Path) -> list[Path]:
    """Deletes checkpoint temp files left by writers that died mid-write; returns the deleted paths.

    A temp file whose writer (the pid in its name) still runs is kept: it may be mid-write right now.
    """
    folder = Path(run_dir) / "checkpoints"
    if not folder.is_dir():
        return []
    removed = []
    for path in folder.iterdir():
        match = _TEMP.match(path.name)
        if match and not _pid_alive(int(match.group(1))):
            path.unlink(missing_ok=True)
            removed.append(path)
    return removed


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return False  # this process is only starting: nothing of it is being written yet
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, belongs to someone else
    return True


def prune_checkpoints(run_dir: str | Path, keep: int) -> list[Path]:
    """Deletes all but the newest `keep` canonical checkpoints; returns the deleted paths."""
    paths = list_checkpoints(run_dir)
    doomed = paths[: max(len(paths) - max(keep, 1), 0)]
    for p in doomed:
        p.unlink()
    return doomed
