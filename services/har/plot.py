"""A picture of a model set: each gesture's expected curves with one-sigma bands."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .model import ModelSet
from .preprocess import FEATURES

__all__ = ["plot_models"]

COLOURS = ("tab:red", "tab:green", "tab:blue")


def plot_models(models: ModelSet, path: str | Path) -> None:
    """Draws one row per gesture (gravity left, body right), x, y, z as red, green, blue, the
    expected value as a line and one standard deviation as a band; writes a PNG to ``path``.
    Needs matplotlib."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    rows = len(models.models)
    figure, axes = pyplot.subplots(
        rows, 2, figsize=(10, 2.2 * rows + 0.6), squeeze=False, sharex="row"
    )
    for row, model in enumerate(models.models):
        sigma = np.sqrt(np.diagonal(model.covariance, axis1=1, axis2=2))
        for side, (title, columns) in enumerate((("gravity", range(3)), ("body", range(3, 6)))):
            axis = axes[row, side]
            for colour, column in zip(COLOURS, columns, strict=True):
                mean = model.mean[:, column]
                axis.plot(model.times, mean, color=colour, label=FEATURES[column][1])
                axis.fill_between(
                    model.times,
                    mean - sigma[:, column],
                    mean + sigma[:, column],
                    color=colour,
                    alpha=0.2,
                    linewidth=0,
                )
            axis.set_title(f"{model.label}: {title}", fontsize=10)
            axis.set_ylabel("m/s²")
            axis.grid(alpha=0.3)
        axes[row, 0].legend(loc="upper right", fontsize=8, ncols=3)
    for axis in axes[-1]:
        axis.set_xlabel("time [s]")
    source = models.metadata.get("source", "")
    figure.suptitle(f"HAR models at {models.rate_hz:g} Hz" + (f" ({source})" if source else ""))
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    pyplot.close(figure)
