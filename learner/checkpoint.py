"""Resumable learner checkpoints: a `Learner`'s state saved to, and rebuilt from, a checkpoint file.

The file itself (format, atomic write, weights-only read, run-folder names, release export) is
`physhsi.run.checkpoint_file`'s. Resume is exact except for the AMP demo pool, which is not saved (it is the
bulk of the file and is redrawn from the motion library on load, `Learner.load_state_dict`). `--resume` skips
a torn newest file (`load_newest_learner`) and start/resume deletes temp files of writers that died
(`physhsi.run.checkpoint_file.remove_orphan_temps`).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from learner.learner import DemoSampler, Learner
from physhsi.config import Config, dump_config
from physhsi.config.loader import without_secrets
from physhsi.errors import DataError
from physhsi.run.checkpoint_file import (
    FORMAT,
    checkpoint_config,
    list_checkpoints,
    read_checkpoint,
    write_payload,
)

log = logging.getLogger(__name__)


def save_checkpoint(learner: Learner, path: str | Path) -> Path:
    """Writes `learner`'s full state and resolved config to `path` atomically; returns the path."""
    config_yaml = dump_config(without_secrets(learner.cfg))  # a checkpoint may be shared; the token may not
    return write_payload(
        {"format": FORMAT, "config_yaml": config_yaml, "learner": learner.state_dict()}, path
    )


def load_learner(
    path: str | Path, demo_sampler: DemoSampler, device: str = "cpu", cfg: Config | None = None
) -> Learner:
    """Returns a Learner restored from the checkpoint at `path` (config from the file unless `cfg`)."""
    return _learner_from(read_checkpoint(path), path, demo_sampler, device, cfg)


def _learner_from(
    payload: dict[str, Any], path: str | Path, demo_sampler: DemoSampler, device: str, cfg: Config | None
) -> Learner:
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


def load_newest_learner(
    run_dir: str | Path, demo_sampler: DemoSampler, device: str = "cpu", cfg: Config | None = None
) -> tuple[Learner, Path] | None:
    """Returns (Learner, path) from the newest readable checkpoint in `run_dir`, None when there is none.

    An unreadable newest file (torn by a crash or a full disk) is renamed to `<name>.corrupt` and the next
    older one is tried; each fallback is logged as one warning line. A readable checkpoint that does not
    fit `cfg` raises DataError as is (every checkpoint would fail alike; none is renamed). Raises
    DataError when checkpoints exist but none is readable.
    """
    found = list_checkpoints(run_dir)
    for i, path in enumerate(reversed(found)):
        try:
            payload = read_checkpoint(path)
        except DataError as exc:
            bad = path.with_name(path.name + ".corrupt")
            path.replace(bad)
            older = found[-i - 2].name if i + 1 < len(found) else None
            log.warning("%s; renamed it to %s, %s", exc, bad.name,
                        f"resuming from {older}" if older else "no older checkpoint left")  # fmt: skip
            continue
        return _learner_from(payload, path, demo_sampler, device, cfg), path
    if found:
        raise DataError(f"{Path(run_dir) / 'checkpoints'}: no readable checkpoint to resume from")
    return None
