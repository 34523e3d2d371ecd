"""Training curves of a run directory as one PNG (rewards, discriminator accuracy, samples/s, success)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from physhsi.errors import DataError
from physhsi.run.metrics_log import read_metrics

PANELS: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("rewards (mean per step)", ("task_reward", "style_reward"), ""),
    ("discriminator accuracy", ("disc_acc_demo", "disc_acc_agent"), ""),
    ("throughput", ("samples_per_s",), "samples/s"),
    ("success", ("success_rate", "eval_success"), "rate"),
)


def _has_data(values: list[float]) -> bool:
    return any(not math.isnan(v) for v in values)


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
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    for ax, (title, names, ylabel) in zip(axes.flat, PANELS, strict=True):
        plotted = False
        for name in names:
            ys = data.get(name, [])
            if _has_data(ys):
                y = np.asarray(ys)
                keep = ~np.isnan(y)
                ax.plot(x[keep], y[keep], label=name, marker="." if keep.sum() < 30 else None)
                plotted = True
        ax.set_title(title)
        ax.set_xlabel(x_name.replace("_", " "))
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if plotted:
            ax.legend(loc="best", fontsize=8)
        else:
            ax.text(0.5, 0.5, "no data yet", ha="center", va="center", transform=ax.transAxes, color="gray")
    fig.suptitle(f"physhsi run: {Path(run_dir).resolve().name}")
    target = Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target, dpi=100)
    plt.close(fig)
    return target
