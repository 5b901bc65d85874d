"""A PNG of every recorded variable against time (matplotlib's Agg canvas: no display needed)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .result import Result

MAX_PANELS = 12  # beyond this the panels get too thin to read; the CSV has everything


def plot_result(result: Result, path: str | Path, title: str = "") -> Path:
    """One panel per recorded variable (the first MAX_PANELS), shared time axis."""
    names = result.columns[1:MAX_PANELS + 1]
    figure = Figure(figsize=(8, 1.2 + 1.4 * max(1, len(names))), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(max(1, len(names)), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names, strict=False):
        ax.plot(result.time, result[name], linewidth=0.8)
        ax.set_ylabel(name, fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    if result.stopped is not None:
        title = f"{title}\n(stopped early: {result.stopped})"
    figure.suptitle(title, fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    return path
