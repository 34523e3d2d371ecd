"""Fan an evaluation out over Ray actors: each actor (1 CPU, 1 torch thread) runs a contiguous share of the
trials through `physhsi.evaluation.runner` and returns plain numbers.

Only plain data crosses the process boundary: the spec as a dict, the config as YAML text, the policy as
named numpy arrays, and per trial (success, time s, precision m). Trial seeds depend on the trial index
only (`runner.trial_seed`), so every worker count draws the same trials.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
import ray

from physhsi.config import Config
from physhsi.config.loader import build, dump_config
from physhsi.evaluation import runner
from physhsi.evaluation.metrics import TrialResult
from physhsi.models import PolicyState


class EvalWorkerImpl:
    """Plain-Python body of the Ray evaluation actor (undecorated so it is usable without Ray)."""

    def __init__(self, cfg_yaml: str, policy_arrays: dict[str, np.ndarray]) -> None:
        import torch
        import yaml

        torch.set_num_threads(1)  # one CPU per actor: intra-op threads would only contend
        self.cfg = build(Config, yaml.safe_load(cfg_yaml) or {})
        self.state = PolicyState.from_arrays(policy_arrays)

    def run(self, spec: dict[str, Any], trial_ids: list[int]) -> list[tuple[bool | float, ...]]:
        """Runs `trial_ids` of `spec`; returns the TrialResult fields (success, time_s, precision_m, fell,
        survival_s, start_distance_m, closest_distance_m) per trial, as a plain tuple."""
        results = runner.evaluate(runner.EvalSpec(**spec), self.cfg, self.state, trial_ids)
        return [dataclasses.astuple(r) for r in results]


EvalWorker: Any = ray.remote(num_cpus=1)(EvalWorkerImpl)  # Any: ray's ActorClass typing is partial


def split_trials(trials: int, workers: int) -> list[list[int]]:
    """Returns `workers` contiguous, nearly equal chunks of range(trials) (empty chunks dropped)."""
    bounds = np.linspace(0, trials, max(1, workers) + 1).round().astype(int)
    return [list(range(int(a), int(b))) for a, b in itertools.pairwise(bounds) if b > a]


def _start_ray(workers: int, address: str | None) -> bool:
    """Connects to `address` or starts a local Ray with `workers` CPUs; returns True if this call started it."""
    if ray.is_initialized():
        return False
    if address:
        ray.init(address=address, log_to_driver=False)
    else:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    return True


def evaluate_parallel(
    spec: runner.EvalSpec,
    cfg: Config,
    state: PolicyState,
    workers: int,
    address: str | None = None,
) -> list[TrialResult]:
    """Returns the TrialResults of all `spec.trials` trials (in trial order), run on `workers` Ray actors.

    `workers` 0 runs in this process. A local Ray started here is shut down before returning.
    """
    if workers <= 0:
        return runner.evaluate(spec, cfg, state)
    chunks = split_trials(spec.trials, workers)
    started = _start_ray(len(chunks), address)
    try:
        cfg_yaml, arrays = dump_config(cfg), state.to_arrays()
        actors = [EvalWorker.remote(cfg_yaml, arrays) for _ in chunks]
        refs = [a.run.remote(dataclasses.asdict(spec), ids) for a, ids in zip(actors, chunks, strict=True)]
        rows: Sequence[tuple[Any, ...]] = [r for part in ray.get(refs) for r in part]
        for actor in actors:
            ray.kill(actor)
    finally:
        if started:
            ray.shutdown()
    return [TrialResult(*row) for row in rows]  # rows are dataclasses.astuple(TrialResult)
