"""Matplotlib (Agg) helpers shared by the figures: a styled figure, PNG bytes, unit scaling."""
from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")

from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure as MplFigure  # noqa: E402

from .units import column_label, column_unit, display_unit  # noqa: E402

UM = 1e6
STYLE = {
    "font.size": 8.5, "axes.titlesize": 9, "axes.labelsize": 8.5, "legend.fontsize": 7,
    "xtick.direction": "in", "ytick.direction": "in", "xtick.top": True, "ytick.right": True,
    "axes.grid": False, "lines.markersize": 4, "legend.frameon": False,
}


def new_figure(ncols: int = 1, nrows: int = 1, width: float = 6.4, height: float = 3.4):
    """A figure and its axes (a flat list); draw inside `styled()` for the report's look."""
    fig = MplFigure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, [ax for row in axes for ax in row]


def styled():
    """A context in which figures get the report's style."""
    return matplotlib.rc_context(STYLE)


def png(fig) -> bytes:
    """The figure as PNG bytes (no metadata, so no URL inside)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=160, metadata={"Software": None})
    return buf.getvalue()


def scale(column: str) -> tuple[float, str]:
    """(factor, axis label) for a CSV column named with an SI unit suffix, in the tables' display units."""
    return display_unit(column_unit(column)[1])[1], column_label(column)
