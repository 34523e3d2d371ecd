"""Training curves of a run directory as one PNG: rewards, discriminator, throughput, episodes and PPO.

Columns an older run's metrics.csv lacks (or never filled) leave their panel saying "no data yet".
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from physhsi import metric_keys as mk
from physhsi.errors import DataError
from physhsi.run.metrics_log import read_metrics

# (title, metrics.csv columns, y label), drawn row-major on a grid of PANEL_COLUMNS columns.
PANELS: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("rewards (mean per step)", (mk.TASK_REWARD, mk.STYLE_REWARD), ""),
    ("discriminator accuracy", (mk.DISC_DEMO_ACC, mk.DISC_AGENT_ACC), ""),
    ("discriminator mean logit", (mk.DISC_DEMO_LOGIT, mk.DISC_AGENT_LOGIT), "logit"),
    ("throughput", (mk.SAMPLES_PER_S,), "samples/s"),
    ("episode outcomes", (mk.SUCCESS_RATE, mk.FALL_RATE, mk.EVAL_SUCCESS), "fraction of episodes"),
    ("episode length", (mk.EPISODE_LENGTH,), "control steps"),
    ("episode length (s)", (mk.EPISODE_LENGTH_S,), "s"),
    ("PPO step", (mk.APPROX_KL, mk.CLIP_FRACTION), ""),
    ("value function", (mk.EXPLAINED_VARIANCE,), "explained variance"),
    ("learning rate", (mk.LEARNING_RATE,), ""),
    ("action std", (mk.ACTION_STD,), "normalized action units"),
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
