"""Training curves of a run directory as one PNG: rewards, discriminator, throughput, episodes and PPO.

Columns an older run's metrics.csv lacks (or never filled) leave their panel saying "no data yet".
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from physhsi import metric_keys
from physhsi.errors import DataError
from physhsi.run.metrics_log import read_metrics

# (title, metrics.csv columns, y label), drawn row-major on a grid of PANEL_COLUMNS columns.
PANELS: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("rewards (mean per step)", (metric_keys.TASK_REWARD, metric_keys.STYLE_REWARD), ""),
    ("discriminator accuracy", (metric_keys.DISC_DEMO_ACC, metric_keys.DISC_AGENT_ACC), ""),
    ("discriminator mean logit", (metric_keys.DISC_DEMO_LOGIT, metric_keys.DISC_AGENT_LOGIT), "logit"),
    ("throughput", (metric_keys.SAMPLES_PER_S,), "samples/s"),
    (
        "episode outcomes",
        (metric_keys.SUCCESS_RATE, metric_keys.FALL_RATE, metric_keys.EVAL_SUCCESS),
        "fraction of episodes",
    ),
    ("episode length", (metric_keys.EPISODE_LENGTH,), "control steps"),
    ("episode length (s)", (metric_keys.EPISODE_LENGTH_S,), "s"),
    ("PPO step", (metric_keys.APPROX_KL, metric_keys.CLIP_FRACTION), ""),
    ("value function", (metric_keys.EXPLAINED_VARIANCE,), "explained variance"),
    ("learning rate", (metric_keys.LEARNING_RATE,), ""),
    ("action std", (metric_keys.ACTION_STD,), "normalized action units"),
)
PANEL_COLUMNS = 3


def _has_data(values: list[float]) -> bool:
    return any(not math.isnan(v) for v in values)


def _draw_panel(ax: Any, x: np.ndarray, data: dict[str, list[float]], names: tuple[str, ...]) -> bool:
    """Plots the columns `names` of `data` against `x` [R] on `ax` (NaN cells skipped); returns True if any.

    A panel without any value (columns absent or empty) shows "no data yet" instead.
    """
    plotted = False
    for name in names:
        ys = data.get(name, [])
        if _has_data(ys):
            y = np.asarray(ys)
            keep = ~np.isnan(y)
            ax.plot(x[keep], y[keep], label=name, marker="." if keep.sum() < 30 else None)
            plotted = True
    ax.grid(alpha=0.3)
    if plotted:
        ax.legend(loc="best", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no data yet", ha="center", va="center", transform=ax.transAxes, color="gray")
    return plotted


def plot_run(run_dir: str | Path, out: str | Path) -> Path:
    """Renders the training curves of `run_dir` against samples trained into the PNG `out`; returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = read_metrics(run_dir)
    x_name = "samples_trained" if _has_data(data.get("samples_trained", [])) else "wall_s"
    if x_name not in data or not data[x_name]:
        raise DataError(f"{run_dir}: metrics.csv has no rows to plot")
    x = np.asarray(data[x_name])
    rows = -(-len(PANELS) // PANEL_COLUMNS)
    fig, axes = plt.subplots(
        rows, PANEL_COLUMNS, figsize=(5.2 * PANEL_COLUMNS, 3.4 * rows), constrained_layout=True, squeeze=False
    )
    for ax in axes.flat[len(PANELS) :]:
        ax.set_visible(False)
    for ax, (title, names, ylabel) in zip(axes.flat, PANELS, strict=False):
        _draw_panel(ax, x, data, names)
        ax.set_title(title)
        ax.set_xlabel(x_name.replace("_", " "))
        ax.set_ylabel(ylabel)
    fig.suptitle(f"physhsi run: {Path(run_dir).resolve().name}")
    target = Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target, dpi=100)
    plt.close(fig)
    return target
