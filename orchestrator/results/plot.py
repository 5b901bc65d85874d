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


def plot_loglog(series: dict[str, tuple[list[float], list[float]]], path: str | Path, xlabel: str, ylabel: str,
                title: str = "") -> Path:
    """One log-log line per named series (x, y), points marked; non-positive values are left out."""
    figure = Figure(figsize=(6, 4.5), layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.subplots()
    for name, (x, y) in list(series.items())[:MAX_PANELS]:
        kept = [(a, b) for a, b in zip(x, y, strict=True) if a > 0 and b > 0]
        if kept:
            ax.loglog(*zip(*kept, strict=True), marker="o", linewidth=1, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    if ax.lines:
        ax.legend(fontsize=8)
    figure.suptitle(title, fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    return path
