"""The twr figures' frame: a matplotlib figure on an Agg canvas (no pyplot state, the backend of a caller left
alone) and its PNG file. matplotlib is imported when a figure is made, not with the package."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def new_figure(width_in: float, height_in: float) -> Figure:
    """An empty figure ``width_in`` x ``height_in`` inches on an Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Figure, path: str | Path, dpi: int, margins: dict | None = None) -> Path:
    """Lay ``fig`` out tight and write it to ``path`` as a ``dpi`` PNG; return the path. Log axes get fewer ticks
    (y over more than two decades: at most five labelled decades, no minor ticks; x: minor ticks at 2 and 5 only):
    matplotlib builds every tick of every stacked panel for the layout and again for the drawing, which made the
    FRF figure take seconds. ``margins``: ``Figure.subplots_adjust`` arguments instead of the tight layout."""
    from matplotlib.ticker import LogLocator, NullLocator

    for ax in fig.axes:
        lo, hi = ax.get_ylim()
        if ax.get_yscale() == "log" and lo > 0 and hi / lo > 100.0:  # a narrower range keeps its minor labels
            ax.yaxis.set_major_locator(LogLocator(numticks=5))
            ax.yaxis.set_minor_locator(NullLocator())
        if ax.get_xscale() == "log":
            ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
    p = Path(path)
    if margins is None:
        fig.tight_layout()
    else:  # a tall stack of panels: fixed margins spare the layout pass, which draws every tick once more
        fig.subplots_adjust(**margins)
    fig.savefig(p, dpi=dpi)
    return p


def stack_margins(fig: Figure, title: bool = True) -> dict:
    """Fixed ``subplots_adjust`` margins for a tall stack of panels sharing the x axis (``save_png(margins=...)``):
    0.35 in above for a title (0.15 in without), 0.55 in below for the x axis, whatever the figure's height."""
    h = fig.get_figheight()  # [in]
    return {"left": 0.1, "right": 0.98, "top": 1.0 - (0.35 if title else 0.15) / h, "bottom": 0.55 / h,
            "hspace": 0.12}
